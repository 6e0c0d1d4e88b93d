"""Constants shared by the device tests."""

# The latency timer the driver assumes in tests. Only its timeouts use it (2·4 + 2 ms): a
# silent servo is still found quickly, and a busy 2-core machine has room to schedule the
# Python emulator.
TEST_LATENCY_MS = 4
