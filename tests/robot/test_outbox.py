"""The robot's outbox: in order, never holding up the caller, the oldest dropped when full."""

import threading
import time

from homie_robot.outbox import Outbox


class SlowPublisher:
    def __init__(self):
        self.got = []
        self.gate = threading.Event()

    def put(self, payload):
        self.gate.wait(5.0)
        self.got.append(payload)


def test_messages_go_out_in_order_while_the_caller_never_waits():
    pub = SlowPublisher()
    box = Outbox(maxlen=8)
    for i in range(5):
        box.put(pub, bytes([i]))
    # The publisher is stuck until the gate opens: a put that waited for it would have come back
    # only after its 5 s timeout, with the message published. None is yet, so none waited.
    assert pub.got == []
    pub.gate.set()
    box.close()
    assert pub.got == [bytes([i]) for i in range(5)] and box.dropped == 0


def test_a_full_queue_drops_the_oldest_and_counts_them():
    pub = SlowPublisher()
    box = Outbox(maxlen=3)
    box.put(pub, b"first")  # taken by the thread, which then waits in put
    deadline = time.monotonic() + 5.0
    while box._q and time.monotonic() < deadline:
        time.sleep(0.01)
    for name in (b"a", b"b", b"c", b"d", b"e"):
        box.put(pub, name)
    assert box.dropped == 2
    pub.gate.set()
    box.close()
    assert pub.got == [b"first", b"c", b"d", b"e"]


def test_a_put_that_raises_is_counted_and_the_next_still_goes():
    class Flaky:
        def __init__(self):
            self.got = []

        def put(self, payload):
            if payload == b"bad":
                raise RuntimeError("session closing")
            self.got.append(payload)

    pub = Flaky()
    box = Outbox()
    for p in (b"one", b"bad", b"two"):
        box.put(pub, p)
    box.close()
    assert pub.got == [b"one", b"two"] and box.failed == 1
