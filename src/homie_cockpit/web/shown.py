"""When the operator actually saw each frame: the last stage of glass to glass.

The server tells the page which frame the next binary message is; the page answers with
the wall-clock time it painted it (`performance.timeOrigin + performance.now()`, the
first animation frame after the image decoded). Both clocks are this machine's when the
browser runs on the cockpit PC, the usual case; from another machine the figures carry
that machine's clock offset.
"""

from __future__ import annotations

import threading
from collections import OrderedDict, deque

import numpy as np

PENDING = 64  # frames pushed and not yet reported: ~2 s at 30 fps


class ShownLog:
    def __init__(self, window: int = 300) -> None:
        self._pushed: OrderedDict[int, tuple[int, int, int]] = OrderedDict()
        self._rows: deque[tuple[float, float, float, float]] = deque(maxlen=window)
        self.bad_reports = 0
        self.total = 0  # frames the page reported shown, ever: a rate over any span
        self.pushed_total = 0  # frames sent to the page, ever
        self._lock = threading.Lock()

    def pushed(self, seq: int, t_capture_ns: int, t_received_ns: int, t_pushed_ns: int) -> None:
        with self._lock:
            self.pushed_total += 1
            self._pushed[seq] = (t_capture_ns, t_received_ns, t_pushed_ns)
            while len(self._pushed) > PENDING:
                self._pushed.popitem(last=False)

    def shown(self, seq: object, t_shown_ms: object) -> bool:
        """A report from the page; False (and counted) when it names no pushed frame."""
        if not isinstance(seq, int) or not isinstance(t_shown_ms, (int, float)) or isinstance(t_shown_ms, bool):
            with self._lock:
                self.bad_reports += 1
            return False
        with self._lock:
            stamps = self._pushed.pop(seq, None)
            if stamps is None:
                self.bad_reports += 1
                return False
            t_shown = t_shown_ms * 1e6
            self.total += 1
            capture, received, pushed = stamps
            self._rows.append(((t_shown - capture) / 1e6, (t_shown - received) / 1e6, (t_shown - pushed) / 1e6,
                               float(t_shown_ms)))
        return True

    def summary(self) -> dict:
        """Percentiles (ms) of capture -> shown, received -> shown, pushed -> shown, and the rate the
        page painted those frames at, by its own clock (`fps`, over the window; `last_shown_ms` and
        `total` give it over any longer span)."""
        with self._lock:
            rows = np.array(self._rows, dtype=float).reshape(-1, 4)
        if rows.shape[0] == 0:
            return {"n": 0, "total": self.total, "pushed": self.pushed_total}
        p = np.percentile(rows[:, :3], [50, 95], axis=0)
        names = ("glass_to_shown", "received_to_shown", "pushed_to_shown")
        span_ms = rows[-1, 3] - rows[0, 3]
        fps = round(1000.0 * (rows.shape[0] - 1) / span_ms, 2) if span_ms > 0 else None
        return {"n": int(rows.shape[0]), "total": self.total, "pushed": self.pushed_total, "fps": fps,
                "last_shown_ms": float(rows[-1, 3]),
                **{f"{name}_ms": {"p50": round(float(p[0, i]), 1), "p95": round(float(p[1, i]), 1)}
                   for i, name in enumerate(names)}}
