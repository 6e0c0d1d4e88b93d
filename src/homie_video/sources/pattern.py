"""A moving test image that carries its own frame number and capture time.

The stamp is drawn twice: as text for a person (frame number, wall-clock time), and as
two rows of 64 black/white blocks for a machine (`decode_pattern_stamp`), so end-to-end
latency can be read off any received frame. The blocks are 10 px at 640 wide and only
black or white, so JPEG's chroma subsampling and ringing at quality 50 do not flip them;
a CRC tells a damaged stamp from a good one.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from homie_common.stamp import MIN_SIZE, ROWS, draw_pattern_stamp, stamp_layout
from homie_video.sources.base import Frame, SourceError

# Bars in BGR: white, yellow, cyan, green, magenta, red, blue, grey.
_BARS = np.array(
    [
        (235, 235, 235), (16, 235, 235), (235, 235, 16), (16, 235, 16),
        (235, 16, 235), (16, 16, 235), (235, 16, 16), (128, 128, 128),
    ],
    dtype=np.float32,
)


def _background(width: int, height: int) -> np.ndarray:
    """Colour bars twice the image width (so a window can scroll over them), darker toward the bottom."""
    n = len(_BARS)
    x = np.arange(2 * width)
    bar = (x * n // width) % n
    shade = np.linspace(1.0, 0.35, height, dtype=np.float32)[:, None, None]
    return (shade * _BARS[bar][None, :, :]).astype(np.uint8)


class PatternSource:
    """Scrolling colour bars with a moving box, the stamp and a text clock; needs no hardware."""

    name = "pattern"
    continuous = False

    def __init__(self, width: int = 640, height: int = 480, fps: float = 30.0) -> None:
        if width < MIN_SIZE[0] or height < MIN_SIZE[1]:
            need = f"{MIN_SIZE[0]}x{MIN_SIZE[1]}"
            raise SourceError(f"the pattern source needs at least {need} for its stamp, got {width}x{height}")
        self.width, self.height = width, height
        self._speed = max(1, round(width / (4 * fps)))  # px per frame: one screen width in 4 s
        self._bg: np.ndarray | None = None
        self.frame_no = 0

    def open(self) -> None:
        self._bg = _background(self.width, self.height)

    def read(self) -> Frame | None:
        if self._bg is None:
            self.open()
        t_ns = time.time_ns()
        n = self.frame_no
        self.frame_no += 1
        w, h = self.width, self.height
        shift = (n * self._speed) % w
        img = self._bg[:, shift : shift + w].copy()
        # A box that bounces up and down, so motion is visible even where the bars are flat.
        size = max(8, h // 8)
        period = 2 * (h - size)
        y = abs((n * self._speed) % period - (h - size)) if period > 0 else 0
        cv2.rectangle(img, (w - 2 * size, y), (w - size, y + size - 1), (20, 20, 20), thickness=-1)
        draw_pattern_stamp(img, n, t_ns)
        self._draw_text(img, n, t_ns)
        return Frame(img, t_ns)

    def _draw_text(self, img: np.ndarray, n: int, t_ns: int) -> None:
        h, w = img.shape[:2]
        clock = time.strftime("%H:%M:%S", time.localtime(t_ns // 1_000_000_000)) + f".{(t_ns // 1_000_000) % 1000:03d}"
        scale = max(0.4, w / 640)
        thick = max(1, round(2 * scale))
        bs, _, y0 = stamp_layout(w, h)
        y = y0 + ROWS * bs + int(40 * scale)
        for i, text in enumerate((f"frame {n}", clock)):
            org = (int(12 * scale), y + i * int(36 * scale))
            cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), thick + 3, cv2.LINE_AA)
            cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), thick, cv2.LINE_AA)

    def close(self) -> None:
        self._bg = None
