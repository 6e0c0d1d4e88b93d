"""Episodes start with driving and end once driving has stopped for a while."""

import numpy as np

from homie_policy.recorder.episodes import SegmentConfig, Segmenter


def frame(v):
    return {"action": np.array([v], np.float32)}, {}


def test_episode_spans_the_driving_and_ends_after_the_pause():
    seg = Segmenter(SegmentConfig(end_after_s=0.5, min_frames=3), "t")
    out = [seg.tick(0.1 * i, True, frame(i)) for i in range(10)]
    assert out == [None] * 10
    assert seg.tick(1.0, False, None) is None and seg.tick(1.4, False, None) is None
    ep = seg.tick(1.5, False, None)
    assert ep is not None and ep.length == 10 and ep.vectors["action"][:, 0].tolist() == list(range(10))


def test_incomplete_frames_while_driving_keep_it_open_and_a_short_one_is_dropped():
    seg = Segmenter(SegmentConfig(end_after_s=0.2, min_frames=3), "t")
    seg.tick(0.0, True, frame(0))
    for t in (0.1, 0.2, 0.3, 0.4):
        assert seg.tick(t, True, None) is None  # the camera hiccupped: still the same episode
    seg.tick(0.5, True, frame(1))
    assert seg.tick(0.6, False, None) is None
    assert seg.tick(0.8, False, None) is None and seg.dropped_short == 1  # 2 frames < 3


def test_long_sessions_split_at_max_frames_and_flush_keeps_the_last_part():
    seg = Segmenter(SegmentConfig(min_frames=2, max_frames=4), "t")
    eps = [seg.tick(0.1 * i, True, frame(i)) for i in range(10)]
    done = [e for e in eps if e is not None]
    assert [e.length for e in done] == [4, 4]
    last = seg.flush()
    assert last is not None and last.vectors["action"][:, 0].tolist() == [8, 9]
