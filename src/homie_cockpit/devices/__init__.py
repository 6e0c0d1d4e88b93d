"""Cockpit hardware: drivers for the operator's devices and byte-exact emulators of them.

Each driver talks to its device through the same bytes a real one would see, so the
emulators here (pseudo-terminals speaking the device's wire protocol) test the real
client libraries, not a Python stand-in that skips the bytes.
"""
