"""π_auto's task loop end to end, small: three expert demonstrations collected unattended
(`homie-policy collect`), a short training run, one evaluation episode (`homie-policy
eval`) on a layout the demonstrations never had, and one episode of a DAgger round (the
policy drives, the expert takes over, what it drives is recorded as an intervention). Every
process is the real one; the figures that matter (success rates) come from the full-size
runs in docs/pi-auto.md."""

from __future__ import annotations

import json
import re

import av
import pyarrow.parquet as pq
import pytest

from tests.conftest import free_port
from tests.e2e.procs import Proc, console_script

pytestmark = pytest.mark.e2e


def episode_rows(dataset):
    rows = {}
    for f in sorted((dataset / "meta" / "episodes").glob("chunk-*/file-*.parquet")):
        t = pq.read_table(f).to_pydict()
        for i, ok, seed in zip(t["episode_index"], t["homie/success"], t["homie/seed"]):
            rows[i] = (ok, seed)
    return rows


def intervention_rows(dataset):
    return [row for f in sorted((dataset / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
            for row in pq.read_table(f).to_pylist()]


def test_collect_train_and_evaluate_a_task_scene(tmp_path):
    data, ckpt = tmp_path / "demos", tmp_path / "pi_auto"
    collect = Proc([console_script("homie-policy"), "collect", "--task", "pick-place", "--episodes", "3",
                    "--seed", "1000", "--out", str(data), "--port", str(free_port()),
                    "--json", str(tmp_path / "collect.json")], tmp_path / "collect.log")
    assert collect.wait(timeout=420) == 0, collect.output()
    got = json.loads((tmp_path / "collect.json").read_text())
    # (on a loaded machine a camera frame missing for long enough cuts an episode in two: both parts are kept)
    assert got["episodes"] == 3 and got["saved_episodes"] >= 3, got
    # the recorder stored the simulator's verdict and layout with each episode
    rows = episode_rows(data)
    assert {seed for _, seed in rows.values()} == {1000, 1001, 1002} and len(rows) == got["saved_episodes"]
    by_seed = {e["seed"]: e["success"] for e in got["episodes_detail"]}
    assert {seed: bool(ok) for ok, seed in rows.values()} == by_seed
    successes = sum(by_seed.values())

    trained = Proc([console_script("homie-train-auto"), "--dataset", str(data), "--out", str(ckpt), "--steps", "40",
                    "--batch", "8", "--threads", "1", "--no-progress"], tmp_path / "train.log")
    rc = trained.wait(timeout=300)
    if successes == 0:  # failed demonstrations are left out of training by default
        assert rc == 2 and "3 failed ones left out" in trained.output()
        pytest.fail(f"the expert failed all three demonstrations: {got['episodes_detail']}")
    assert rc == 0, trained.output()
    assert json.loads((ckpt / "train.json").read_text())["episodes"] == successes

    summary_path, plot = tmp_path / "eval.json", tmp_path / "eval.png"
    ev = Proc([console_script("homie-policy"), "eval", "--checkpoint", str(ckpt), "--scene", "pick-place",
               "--episodes", "1", "--seed", "5000", "--limit-s", "15", "--port", str(free_port()),
               "--out", str(tmp_path / "eval"), "--json", str(summary_path), "--plot", str(plot)], tmp_path / "eval.log")
    assert ev.wait(timeout=300) == 0, ev.output()
    s = json.loads(summary_path.read_text())
    assert s["episodes"] == 1 and s["successes"] in (0, 1)
    episode = s["episodes_detail"][0]
    assert episode["seed"] == 5000 and episode["reason"]
    assert "exited" not in episode["reason"] and "never reset" not in episode["reason"], episode
    # the camera frame's age at inference is measured (capture to inference), not assumed
    assert 0 < episode["image_age_ms_p50"] == s["inference"]["image_age_ms_median_episode"] < 500, episode
    if not episode["success"]:  # a 40-step policy mostly fails: its head-camera video is kept
        with av.open(episode["video"]) as v:
            assert sum(1 for _ in v.decode(video=0)) > 50  # about 15 s at the camera's 15 fps
    assert plot.stat().st_size > 10_000

    # a DAgger round: the policy lays out seed 6000 and drives it; 2 s after the robot began to
    # follow it the expert takes over, and only what the expert drove is recorded
    round_data = tmp_path / "round"
    dagger = Proc([console_script("homie-policy"), "collect", "--task", "pick-place", "--episodes", "1",
                   "--seed", "6000", "--policy", str(ckpt), "--takeover", "2-2", "--out", str(round_data),
                   "--port", str(free_port()), "--json", str(tmp_path / "round.json")], tmp_path / "round.log")
    assert dagger.wait(timeout=300) == 0, dagger.output()
    got = json.loads((tmp_path / "round.json").read_text())
    assert got["episodes_detail"][0]["round"] == "took over at 2.0 s", got
    rows = intervention_rows(round_data)
    assert got["saved_episodes"] == len(rows) >= 1, got
    assert all(r["homie/intervention"] == 1 and r["homie/seed"] == 6000 for r in rows), rows
    assert rows[0]["homie/policy_clock_s"] > 1.5, rows  # the policy's clock when the expert's first frame came
    # the expert was started with the policy and waited, ready, for its moment (or was late, and says so)
    assert re.search(r"ready.*taking", (tmp_path / "round.logs" / "cockpit-6000.log").read_text()), "no timed takeover"
