"""The pattern source's stamp survives JPEG and is refused when damaged."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest

from homie_video.sources import SourceError
from homie_common.stamp import decode_pattern_stamp, draw_pattern_stamp
from homie_video.sources.pattern import PatternSource
from tests.video.helpers import jpeg


def roundtrip(image: np.ndarray, quality: int) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(jpeg(image, quality), np.uint8), cv2.IMREAD_COLOR)


@pytest.mark.parametrize("size", [(640, 480), (320, 240), (1280, 720), (256, 64)])
@pytest.mark.parametrize("quality", [50, 80, 95])
def test_stamp_survives_jpeg(size, quality):
    src = PatternSource(*size)
    src.open()
    for n in range(20):
        frame = src.read()
        assert frame.image.shape == (size[1], size[0], 3) and frame.image.dtype == np.uint8
        assert decode_pattern_stamp(roundtrip(frame.image, quality)) == (n, frame.t_capture_ns)


def test_stamp_carries_full_width_values():
    img = np.full((480, 640, 3), 90, np.uint8)
    t_ns = 0xFEDC_BA98_7654_3210
    draw_pattern_stamp(img, 0xFFFF_FFFF, t_ns)
    assert decode_pattern_stamp(roundtrip(img, 50)) == (0xFFFF_FFFF, t_ns)


def test_capture_time_is_now_and_the_image_moves():
    src = PatternSource(640, 480)
    before = time.time_ns()
    a = src.read()
    b = src.read()
    assert before <= a.t_capture_ns <= b.t_capture_ns <= time.time_ns()
    below_stamp = slice(100, 480)
    assert np.abs(a.image[below_stamp].astype(int) - b.image[below_stamp]).mean() > 1.0


def test_damaged_or_missing_stamp_is_none():
    src = PatternSource(640, 480)
    img = src.read().image
    assert decode_pattern_stamp(img) is not None
    damaged = img.copy()
    damaged[5:15, 300:310] = 255 - damaged[5:15, 300:310]  # flip one block
    assert decode_pattern_stamp(damaged) is None
    rng = np.random.default_rng(0)
    assert decode_pattern_stamp(rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)) is None
    assert decode_pattern_stamp(np.zeros((480, 640, 3), np.uint8)) is None
    assert decode_pattern_stamp(np.zeros((20, 100, 3), np.uint8)) is None  # too small to hold one


def test_too_small_for_the_stamp_is_a_clear_error():
    with pytest.raises(SourceError, match="at least 256x32"):
        PatternSource(200, 100)
