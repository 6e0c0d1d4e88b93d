"""The machine-readable stamp of the test pattern: frame number and capture time in pixels.

Two rows of 64 black/white blocks carry (frame number, t_capture_ns) and a CRC, so
end-to-end latency can be read off any received frame. The blocks are 10 px at 640 wide
and only black or white, so JPEG's chroma subsampling and ringing at quality 50 do not flip
them; the CRC tells a damaged stamp from a good one. It is part of the wire contract
because the video service draws it and the probe reads it, and neither imports the other.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

BITS_PER_ROW = 64
ROWS = 2
MIN_BLOCK = 4  # px; smaller blocks do not survive JPEG
MIN_SIZE = (BITS_PER_ROW * MIN_BLOCK, 4 * ROWS * MIN_BLOCK)
_PACK = struct.Struct(">IQ")  # frame number, t_capture_ns


def stamp_layout(width: int, height: int) -> tuple[int, int, int]:
    """(block size px, x of the first block, y of the first row) for an image of this size."""
    bs = max(MIN_BLOCK, min(width // BITS_PER_ROW, height // (4 * ROWS)))
    return bs, (width - BITS_PER_ROW * bs) // 2, bs // 2


def _bits(frame_no: int, t_ns: int) -> np.ndarray:
    body = _PACK.pack(frame_no & 0xFFFFFFFF, t_ns & 0xFFFFFFFFFFFFFFFF)
    word = body + struct.pack(">I", zlib.crc32(body))
    return np.unpackbits(np.frombuffer(word, dtype=np.uint8))


def draw_pattern_stamp(image: np.ndarray, frame_no: int, t_ns: int) -> None:
    """Write the machine-readable stamp into `image` (BGR, in place)."""
    h, w = image.shape[:2]
    bs, x0, y0 = stamp_layout(w, h)
    pad = max(2, bs // 2)
    # A grey quiet zone, so the blocks never merge with the moving bars behind them.
    image[max(0, y0 - pad) : y0 + ROWS * bs + pad, max(0, x0 - pad) : x0 + BITS_PER_ROW * bs + pad] = 128
    cells = _bits(frame_no, t_ns).reshape(ROWS, BITS_PER_ROW).astype(np.uint8) * 255
    blocks = np.kron(cells, np.ones((bs, bs), dtype=np.uint8))
    image[y0 : y0 + ROWS * bs, x0 : x0 + BITS_PER_ROW * bs] = blocks[:, :, None]


def decode_pattern_stamp(image: np.ndarray) -> tuple[int, int] | None:
    """(frame_no, t_capture_ns) from a pattern frame, or None if there is no intact stamp."""
    if image is None or image.ndim not in (2, 3):
        return None
    h, w = image.shape[:2]
    bs, x0, y0 = stamp_layout(w, h)
    if x0 < 0 or y0 + ROWS * bs > h:
        return None
    gray = image if image.ndim == 2 else image.mean(axis=2)
    area = gray[y0 : y0 + ROWS * bs, x0 : x0 + BITS_PER_ROW * bs].astype(np.float32)
    # Mean of each block's inner half: block edges are where JPEG rings.
    q = max(1, bs // 4)
    cells = area.reshape(ROWS, bs, BITS_PER_ROW, bs)[:, q : bs - q, :, q : bs - q].mean(axis=(1, 3))
    word = np.packbits((cells > 127.5).astype(np.uint8).ravel()).tobytes()
    body, crc = word[: _PACK.size], struct.unpack(">I", word[_PACK.size :])[0]
    if zlib.crc32(body) != crc:
        return None
    frame_no, t_ns = _PACK.unpack(body)
    return frame_no, t_ns
