"""State, lease and stats messages survive the wire; hostile bytes give ValueError."""

import msgpack
import numpy as np
import pytest

from homie_common.keys import RobotKeys, check_id, instance_of
from homie_common.state import CommandEcho, RobotState, SimWorld, pack_sim_state, rejections, unpack_sim_state
from homie_common.stats import LatencyLog, summarize


def test_state_round_trip():
    s = RobotState(
        robot="g1a", t_ns=123, mode="teleop", reason="driven", joint_names=["a", "b"],
        q=np.array([0.1, 0.2]), dq=np.array([1.0, -1.0]), q_target=np.array([0.0, 0.5]),
        imu_quat=np.array([1.0, 0, 0, 0]), imu_gyro=np.array([0.1, 0.2, 0.3]), base_height=0.75,
        cmd=CommandEcho(5, 7, 100, 200), lease_holder=7, lease_epoch=3,
        counters={"accepted": 5, "rejected": {"crc": 1}}, latency={"n": 2, "p50_ns": 150_000, "p99_ns": 230_000, "max_ns": 230_000},
        latency_samples_us=np.array([150, 230], dtype=np.int32),
    )
    r = RobotState.from_bytes(s.to_bytes())
    assert r.mode == "teleop" and r.joint_names == ["a", "b"] and r.cmd == CommandEcho(5, 7, 100, 200)
    np.testing.assert_allclose(r.q, [0.1, 0.2], rtol=1e-6)
    np.testing.assert_array_equal(r.latency_samples_us, [150, 230])
    assert r.lease_holder == 7 and r.lease_epoch == 3 and r.counters["rejected"]["crc"] == 1
    assert r.imu_quat.dtype == np.float32


def test_state_without_optional_fields():
    r = RobotState.from_bytes(RobotState(robot="x", t_ns=1, mode="idle").to_bytes())
    assert r.joint_names is None and r.cmd is None and r.latency_samples_us is None


@pytest.mark.parametrize("data", [b"\xc1", msgpack.packb([1]), msgpack.packb({"v": 99})])
def test_state_rejects_non_state(data):
    with pytest.raises(ValueError):
        RobotState.from_bytes(data)


def test_keys():
    k = RobotKeys("g1a")
    assert (k.cmd, k.state, k.lease) == ("homie/g1a/cmd", "homie/g1a/state", "homie/g1a/lease")
    assert k.video("head") == "homie/g1a/video/head"
    assert k.alive("cockpit", "12") == "homie/g1a/alive/cockpit/12" and instance_of(k.alive("cockpit", "12")) == "12"
    for bad in ("G1", "g1/a", "", "g1*"):
        with pytest.raises(ValueError):
            check_id("robot", bad)


def test_latency_log_drains_only_new_samples_and_counts_overwrites():
    log = LatencyLog(capacity=4)
    for v in (1, 2, 3):
        log.add(v)
    np.testing.assert_array_equal(log.drain(), [1, 2, 3])
    assert log.drain().size == 0
    for v in range(10, 16):
        log.add(v)
    np.testing.assert_array_equal(log.drain(), [12, 13, 14, 15])
    assert log.overwritten == 2
    s = summarize(np.arange(1, 101))
    assert s["n"] == 100 and s["max_ns"] == 100 and 50 <= s["p50_ns"] <= 51 and s["p99_ns"] >= 99
    assert summarize(np.array([])) == {"n": 0}


def test_rejections_leave_out_the_repeats_a_cockpit_sends_on_purpose():
    counters = {"rejected": {"crc": 2, "stale_seq": 7, "not_owner": 1}, "repeats": 6}
    assert rejections(counters) == 4
    assert rejections({"rejected": {"crc": 1}}) == 1  # a robot that does not count repeats


def test_sim_state_names_its_shared_world_and_says_nothing_when_alone():
    qpos = np.arange(5.0)
    t, sim_time, q, world = unpack_sim_state(pack_sim_state(7, 0.5, qpos))
    assert (t, sim_time, world) == (7, 0.5, None) and np.array_equal(q, qpos)
    shared = SimWorld("handover", ("g1a", "g1b"))
    assert unpack_sim_state(pack_sim_state(8, 1.0, qpos, shared))[3] == shared
    with pytest.raises(ValueError, match="not a sim state"):
        unpack_sim_state(msgpack.packb({"t_ns": 1, "sim_time": 0.0, "qpos": b"", "scene": "handover"}))  # no robots


def test_a_task_status_rides_with_the_sim_state():
    from homie_common.state import SimTask, unpack_sim_task

    task = SimTask("pick-place", 4, 2, True, 1.25, "done")
    raw = pack_sim_state(9, 2.0, np.zeros(3), None, task)
    assert unpack_sim_task(raw) == task and unpack_sim_state(raw)[0] == 9
    assert unpack_sim_task(pack_sim_state(9, 2.0, np.zeros(3))) is None
    with pytest.raises(ValueError, match="with a task"):
        unpack_sim_task(msgpack.packb({"task": {"name": "x"}}))
