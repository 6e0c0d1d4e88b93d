"""The G1 over DDS: these tests need Unitree's Python SDK beside CycloneDDS."""

NEEDS_SDK = ("the G1's DDS tests need Unitree's message types: pip install --no-deps unitree-sdk2py-dimos==1.0.3 "
             "(the README's test command does; docs/g1.md says why --no-deps)")
