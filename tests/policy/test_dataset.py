"""The LeRobotDataset v3 writer: what it writes reads back, and a crash leaves no half episode."""

from __future__ import annotations

import json
import os

import av
import cv2
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from homie_policy.recorder import videofile
from homie_policy.recorder.dataset import DatasetError, DatasetSpec, Episode, LeRobotWriter

SPEC = DatasetSpec(10, "unitree_g1", {"observation.state": ["a", "b"], "action": ["x", "y", "z"]},
                   {"observation.images.head": (48, 64)})


def episode(n, seed, task="pick"):
    rng = np.random.default_rng(seed)
    frames = [np.full((48, 64, 3), (7 * i) % 250, np.uint8) for i in range(n)]
    return Episode(task, {"observation.state": rng.normal(size=(n, 2)), "action": rng.normal(size=(n, 3))},
                   {"observation.images.head": frames})


def test_episodes_read_back_with_continuous_indices_and_exact_stats(tmp_path):
    w = LeRobotWriter(tmp_path, SPEC)
    eps = [episode(12, 0), episode(7, 1, task="place")]
    assert [w.append(e) for e in eps] == [0, 1]
    info = json.loads((tmp_path / "meta/info.json").read_text())
    assert info["total_episodes"] == 2 and info["total_frames"] == 19 and info["total_tasks"] == 2
    assert info["splits"] == {"train": "0:2"} and info["codebase_version"] == "v3.0"
    data = [pq.read_table(tmp_path / f"data/chunk-000/file-00{i}.parquet").to_pydict() for i in range(2)]
    assert data[1]["index"] == list(range(12, 19)) and data[1]["frame_index"] == list(range(7))
    assert data[1]["episode_index"] == [1] * 7 and data[1]["task_index"] == [1] * 7
    np.testing.assert_allclose(np.array(data[0]["action"]), eps[0].vectors["action"], rtol=1e-6)
    np.testing.assert_allclose(data[1]["timestamp"], np.arange(7) / 10, atol=1e-6)
    rows = [pq.read_table(tmp_path / f"meta/episodes/chunk-000/file-00{i}.parquet").to_pylist()[0] for i in range(2)]
    assert (rows[1]["dataset_from_index"], rows[1]["dataset_to_index"], rows[1]["length"]) == (12, 19, 7)
    assert rows[1]["videos/observation.images.head/to_timestamp"] == pytest.approx(0.7)
    tasks = pd.read_parquet(tmp_path / "meta/tasks.parquet")
    assert list(tasks.index) == ["pick", "place"] and list(tasks["task_index"]) == [0, 1]
    stats = json.loads((tmp_path / "meta/stats.json").read_text())
    both = np.concatenate([e.vectors["action"] for e in eps])
    np.testing.assert_allclose(stats["action"]["mean"], both.mean(0), rtol=1e-9)
    np.testing.assert_allclose(stats["action"]["std"], both.std(0), rtol=1e-9)
    assert stats["action"]["count"] == [19] and np.array(stats["observation.images.head"]["mean"]).shape == (3, 1, 1)


@pytest.mark.parametrize("codec", ["h264", "av1"])
def test_video_has_one_frame_per_row_in_the_codec_asked_for(tmp_path, codec):
    w = LeRobotWriter(tmp_path, DatasetSpec(SPEC.fps, SPEC.robot_type, SPEC.vectors, SPEC.cameras, codec))
    w.append(episode(15, 2))
    path = tmp_path / "videos/observation.images.head/chunk-000/file-000.mp4"
    with av.open(str(path)) as container:
        assert container.streams.video[0].codec_context.name in {"h264": ("h264",), "av1": ("libdav1d", "av1")}[codec]
    frames = list(videofile.decode(path))
    assert len(frames) == 15 and frames[0].shape == (48, 64, 3)
    assert abs(float(frames[3].mean()) - 21) < 3  # the 4th frame's grey level came through the codec
    info = json.loads((tmp_path / "meta/info.json").read_text())
    assert info["features"]["observation.images.head"]["info"]["video.codec"] == codec
    if codec == "h264":  # OpenCV's own decoder reads it too
        assert cv2.VideoCapture(str(path)).read()[0]


def test_the_av1_encoder_leaves_no_thread_real_time(tmp_path):
    """SVT-AV1 under root makes its threads SCHED_FIFO; the writer puts them back."""
    frames = [np.full((48, 64, 3), i * 20, np.uint8) for i in range(12)]
    before = videofile._realtime_threads()  # none, unless an earlier test left one

    def watched():
        for i, f in enumerate(frames):
            if i in (1, 6, 11):  # mid-episode, with the encoder's threads running
                watched.during |= videofile._realtime_threads() - before
            yield f

    watched.during = set()
    assert videofile.encode(watched(), tmp_path / "a.mp4", fps=10, name="av1") == 12
    assert watched.during == set()
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


def test_an_unknown_codec_is_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match="unknown video codec 'mpeg4' \\(known: h264, av1\\)"):
        LeRobotWriter(tmp_path, DatasetSpec(SPEC.fps, SPEC.robot_type, SPEC.vectors, SPEC.cameras, "mpeg4"))


def test_jpeg_frames_of_another_size_are_decoded_and_resized_when_written(tmp_path):
    w = LeRobotWriter(tmp_path, SPEC)
    ep = episode(6, 7)
    big = np.full((96, 128, 3), 200, np.uint8)
    ep.images["observation.images.head"] = [cv2.imencode(".jpg", big)[1].tobytes()] * 6
    w.append(ep)
    cap = cv2.VideoCapture(str(tmp_path / "videos/observation.images.head/chunk-000/file-000.mp4"))
    ok, frame = cap.read()
    assert ok and frame.shape == (48, 64, 3) and abs(float(frame.mean()) - 200) < 4
    stats = json.loads((tmp_path / "meta/stats.json").read_text())["observation.images.head"]
    assert stats["count"] == [6] and abs(stats["mean"][0][0][0] - 200 / 255) < 0.02
    bad = episode(3, 8)
    bad.images["observation.images.head"] = [b"not a jpeg"] * 3
    with pytest.raises(ValueError, match="does not decode"):
        w.append(bad)
    assert len(LeRobotWriter(tmp_path, SPEC).episodes) == 1  # the failed one left nothing behind


def test_reopening_extends_and_removes_what_a_crash_left_half_written(tmp_path):
    w = LeRobotWriter(tmp_path, SPEC)
    w.append(episode(5, 3))
    # A crash after episode 1's frames and video were renamed, before its row was:
    (tmp_path / "data/chunk-000/file-001.parquet").write_bytes(b"half an episode")
    (tmp_path / "videos/observation.images.head/chunk-000/file-001.mp4").write_bytes(b"x")
    (tmp_path / "meta/episodes/chunk-000/.file-001.parquet.tmp").write_bytes(b"y")
    again = LeRobotWriter(tmp_path, SPEC)
    assert sorted(again.removed_orphans) == ["data/chunk-000/file-001.parquet",
                                             "meta/episodes/chunk-000/.file-001.parquet.tmp",
                                             "videos/observation.images.head/chunk-000/file-001.mp4"]
    assert again.append(episode(4, 4)) == 1
    assert json.loads((tmp_path / "meta/info.json").read_text())["total_frames"] == 9
    assert pq.read_table(tmp_path / "data/chunk-000/file-001.parquet").num_rows == 4


def test_a_different_recording_is_refused(tmp_path):
    LeRobotWriter(tmp_path, SPEC).append(episode(3, 5))
    other = DatasetSpec(10, "unitree_g1", {"observation.state": ["a"], "action": ["x", "y", "z"]},
                        {"observation.images.head": (48, 64)})
    with pytest.raises(DatasetError, match="features differ"):
        LeRobotWriter(tmp_path, other)
    with pytest.raises(DatasetError, match="fps"):
        LeRobotWriter(tmp_path, DatasetSpec(30, SPEC.robot_type, SPEC.vectors, SPEC.cameras))


def test_bad_episodes_are_refused_before_anything_is_written(tmp_path):
    w = LeRobotWriter(tmp_path, SPEC)
    bad = episode(4, 6)
    bad.vectors["action"] = bad.vectors["action"][:, :2]
    with pytest.raises(ValueError, match="action"):
        w.append(bad)
    assert not (tmp_path / "data").exists() and w.episodes == []


def test_the_collector_reads_the_verdicts_the_recorder_stored_seed_zero_included(tmp_path):
    from homie_policy.collect import stored_verdicts

    w = LeRobotWriter(tmp_path, SPEC)
    for seed, ok in ((0, True), (1, False), (2, None)):  # None: no task judged it
        e = episode(5, seed)
        e.success, e.seed = ok, seed
        w.append(e)
    assert stored_verdicts(tmp_path) == {0: True, 1: False}
    assert stored_verdicts(tmp_path, since=1) == {1: False}


def test_an_intervention_trains_on_the_clock_of_the_policy_it_took_over_from(tmp_path):
    """A DAgger round's episode stores the policy's clock at its first frame; training reads its
    frames' times as that clock going on, an ordinary episode's from 0."""
    from homie_policy.auto.data import load_demos

    w = LeRobotWriter(tmp_path, SPEC)
    own, taken = episode(4, 0), episode(3, 1)
    taken.intervention, taken.policy_clock_s = True, 7.25
    w.append(own), w.append(taken)
    rows = [pq.read_table(tmp_path / f"meta/episodes/chunk-000/file-00{i}.parquet").to_pylist()[0] for i in range(2)]
    assert [(r["homie/intervention"], r["homie/policy_clock_s"]) for r in rows] == [(0, -1.0), (1, 7.25)]
    demos = load_demos(tmp_path, (32, 24))
    np.testing.assert_allclose(demos.time, [0.0, 0.1, 0.2, 0.3, 7.25, 7.35, 7.45], atol=1e-5)


def test_the_piece_of_a_drive_cut_at_a_gap_trains_on_the_drives_clock(tmp_path):
    """The recorder cut a drive at a camera gap: the piece after it begins 2.5 s into the drive,
    and a clocked policy reads its frames at 2.5 s on, not from 0."""
    from homie_policy.auto.data import load_demos

    w = LeRobotWriter(tmp_path, SPEC)
    first, rest = episode(2, 0), episode(3, 1)
    rest.drive_clock_s = 2.5
    w.append(first), w.append(rest)
    rows = [pq.read_table(tmp_path / f"meta/episodes/chunk-000/file-00{i}.parquet").to_pylist()[0] for i in range(2)]
    assert [r["homie/drive_clock_s"] for r in rows] == [0.0, 2.5]
    np.testing.assert_allclose(load_demos(tmp_path, (32, 24)).time, [0.0, 0.1, 2.5, 2.6, 2.7], atol=1e-5)


def test_a_folder_recorded_before_the_newer_columns_gets_them_when_a_dagger_round_extends_it(tmp_path):
    """Extending demonstrations recorded before homie/intervention, homie/policy_clock_s and
    homie/drive_clock_s existed:
    the old rows get them ("not one"), in the same place as a new row's, so every row has one schema
    and the round's interventions keep the policy's clock."""
    from homie_policy.auto.data import load_demos

    w = LeRobotWriter(tmp_path, SPEC)
    w.append(episode(4, 0)), w.append(episode(2, 1))
    for i in range(2):  # as a recorder of before those columns wrote them
        path = tmp_path / f"meta/episodes/chunk-000/file-00{i}.parquet"
        t = pq.read_table(path)
        pq.write_table(t.drop_columns(["homie/intervention", "homie/policy_clock_s", "homie/drive_clock_s"]), path)
    again = LeRobotWriter(tmp_path, SPEC)
    assert again.upgraded == [0, 1]
    taken = episode(3, 2)
    taken.intervention, taken.policy_clock_s = True, 5.5
    assert again.append(taken) == 2
    schemas = [pq.read_schema(tmp_path / f"meta/episodes/chunk-000/file-00{i}.parquet") for i in range(3)]
    assert all(s.equals(schemas[2]) for s in schemas)
    rows = [pq.read_table(tmp_path / f"meta/episodes/chunk-000/file-00{i}.parquet").to_pylist()[0] for i in range(3)]
    assert [(r["homie/intervention"], r["homie/policy_clock_s"]) for r in rows] == [(0, -1.0), (0, -1.0), (1, 5.5)]
    np.testing.assert_allclose(load_demos(tmp_path, (32, 24)).time[-3:], [5.5, 5.6, 5.7], atol=1e-5)
    assert LeRobotWriter(tmp_path, SPEC).upgraded == []  # once is enough


def test_an_intervention_without_the_policys_clock_is_left_out_of_a_clocked_policys_training(tmp_path):
    from homie_policy.auto.data import load_demos

    w = LeRobotWriter(tmp_path, SPEC)
    unseen, clocked = episode(3, 0), episode(2, 1)
    unseen.intervention = True  # the recorder never saw the policy start: policy_clock_s -1
    clocked.intervention, clocked.policy_clock_s = True, 4.0
    w.append(episode(4, 2)), w.append(unseen), w.append(clocked)
    assert list(np.unique(load_demos(tmp_path, (32, 24), clocked=True).episode)) == [0, 2]
    np.testing.assert_allclose(load_demos(tmp_path, (32, 24), clocked=True).time[-2:], [4.0, 4.1], atol=1e-5)
    assert list(np.unique(load_demos(tmp_path, (32, 24)).episode)) == [0, 1, 2]  # a policy without a clock needs none
