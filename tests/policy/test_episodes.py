"""Episodes start with driving and end once driving has stopped for a while."""

import numpy as np
import pytest

from homie_policy.recorder.episodes import SegmentConfig, Segmenter, TaskEpisodes


def frame(v):
    return {"action": np.array([v], np.float32)}, {}


def test_episode_spans_the_driving_and_ends_after_the_pause():
    seg = Segmenter(SegmentConfig(end_after_s=0.5, min_frames=3), "t")
    out = [seg.tick(0.1 * i, True, frame(i)) for i in range(10)]
    assert out == [None] * 10
    assert seg.tick(1.0, False, None) is None and seg.tick(1.4, False, None) is None
    ep = seg.tick(1.5, False, None)
    assert ep is not None and ep.length == 10 and ep.vectors["action"][:, 0].tolist() == list(range(10))


def test_a_short_hiccup_keeps_the_episode_and_a_short_one_is_dropped():
    seg = Segmenter(SegmentConfig(end_after_s=0.2, min_frames=3), "t", period_s=0.1)
    seg.tick(0.0, True, frame(0))
    assert seg.tick(0.1, True, None) is None  # one tick without a camera frame...
    seg.tick(0.14, True, frame(1))  # ...and the next complete one within 1.5 periods: no cut
    assert seg.tick(0.3, False, None) is None
    assert seg.tick(0.5, False, None) is None and seg.dropped_short == 1 and seg.cut_at_gaps == 0  # 2 frames < 3


def test_a_stretch_with_dropped_ticks_keeps_its_true_duration_and_timestamps():
    """A 9 s drive at 10 Hz whose camera was stale for ticks 30-34 and 60: stored as three
    episodes whose frames sit where they were taken, never closed up over the gaps."""
    fps, seg = 10, Segmenter(SegmentConfig(min_frames=3), "t", period_s=0.1)
    stale = set(range(30, 35)) | {60}
    eps = [seg.tick(i / fps, True, None if i in stale else frame(i)) for i in range(90)]
    eps = [e for e in eps if e is not None] + [seg.flush()]
    assert [e.length for e in eps] == [30, 25, 29] and seg.cut_at_gaps == 2
    for e in eps:
        stamped = np.arange(e.length) / fps  # the dataset's timestamps: frame_index / fps
        assert np.allclose(e.times - e.times[0], stamped)  # each frame stored at its true time
        assert np.allclose(e.vectors["action"][:, 0] / fps, e.times)
    assert sum(e.length for e in eps) / fps == 8.4  # what was stored: 9 s less the 0.6 s with no image
    assert [e.continues for e in eps] == [False, True, True]  # one drive: the later pieces go on from the first
    assert [e.drive_clock_s for e in eps] == pytest.approx([0.0, 3.5, 6.1])  # each piece's first frame in the drive
    seg.tick(9.0, False, None), seg.tick(9.6, False, None)  # the drive ends...
    for i in range(3):
        seg.tick(10 + i / fps, True, frame(i))
    assert seg.flush().continues is False  # ...and the next one is an episode of its own


def test_a_late_tick_cuts_like_a_stale_one():
    seg = Segmenter(SegmentConfig(min_frames=2), "t", period_s=0.1)
    times = [0.0, 0.1, 0.2, 0.45, 0.55]  # the loop overran by 0.15 s before the 4th frame
    eps = [seg.tick(t, True, frame(i)) for i, t in enumerate(times)]
    first = next(e for e in eps if e is not None)
    assert first.length == 3 and seg.flush().length == 2 and seg.cut_at_gaps == 1


def test_long_sessions_split_at_max_frames_and_flush_keeps_the_last_part():
    seg = Segmenter(SegmentConfig(min_frames=2, max_frames=4), "t")
    eps = [seg.tick(0.1 * i, True, frame(i)) for i in range(10)]
    done = [e for e in eps if e is not None]
    assert [e.length for e in done] == [4, 4]
    last = seg.flush()
    assert last is not None and last.vectors["action"][:, 0].tolist() == [8, 9]
    assert [e.continues for e in done + [last]] == [False, True, True]


def play(ticks):
    """(time, driving, task episode, frame complete) ticks -> [(frames, task episode)] of the closed episodes."""
    seg, owners, closed = Segmenter(SegmentConfig(end_after_s=0.3, min_frames=2), "t", period_s=0.1), TaskEpisodes(), []
    for t, driving, task, complete in ticks:
        owner = owners.before_tick(complete, task)
        ep = seg.tick(t, driving, frame(t) if complete else None)
        if ep is not None:
            closed.append((ep.length, owner))
    return closed


def test_an_episode_keeps_the_verdict_of_the_task_episode_its_frames_saw():
    ticks = [(0.1 * i, True, 7, True) for i in range(5)]  # task episode 7 driven
    ticks += [(0.5, False, 7, False), (0.6, False, 8, False)]  # let go; the next demonstration resets to 8 at once
    ticks += [(0.8 + 0.1 * i, False, 8, False) for i in range(3)]  # the recorder closes episode 7's recording late
    ticks += [(1.2 + 0.1 * i, True, 8, True) for i in range(4)] + [(1.6 + 0.1 * i, False, 8, False) for i in range(5)]
    assert play(ticks) == [(5, 7), (4, 8)]


def test_a_cut_at_a_missing_frame_gives_both_parts_their_task_episode():
    ticks = [(0.1 * i, True, 3, True) for i in range(4)] + [(0.4, True, 3, False), (0.5, True, 3, False)]
    ticks += [(0.6 + 0.1 * i, True, 3, True) for i in range(3)] + [(0.9 + 0.1 * i, False, 4, False) for i in range(5)]
    assert play(ticks) == [(4, 3), (3, 3)]

