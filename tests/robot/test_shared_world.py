"""Two robots in one MuJoCo world: the scene, each robot's own backend, real contact, stepping."""

from __future__ import annotations

import math
import threading

import mujoco
import numpy as np
import pytest

from homie_sim.scene import HANDOVER, build_spec, get_scene
from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.backends.shared_world import SharedWorld, WorldClosed
from tests.timing import scaled

DT = 0.02
ROBOTS = ["g1a", "g1b"]


@pytest.fixture()
def world(g1):
    w = SharedWorld(g1, HANDOVER, ROBOTS, stall_timeout_s=scaled(2.0))  # a busy machine may stall a thread that long
    yield w
    w.close()


def heading(quat: np.ndarray) -> float:
    w, x, y, z = quat
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def arms_forward(g1, pitch: float, robot_q: np.ndarray | None = None) -> np.ndarray:
    q = (robot_q if robot_q is not None else g1.default_pose).copy()
    names = g1.joint_names
    for side in ("left", "right"):
        q[names.index(f"{side}_shoulder_pitch_joint")] = pitch
        q[names.index(f"{side}_elbow_joint")] = 0.0
    return q


def contacts_between(w: SharedWorld, a: str, b: str) -> int:
    """Contacts whose two geoms belong to `a` and `b` (robot ids or prop names)."""
    m, d = w.model, w.data

    def owner(geom: int) -> str:
        name = m.body(int(m.geom_bodyid[geom])).name
        return name.split("/")[0] if "/" in name else (m.geom(geom).name or name)

    return sum({owner(d.contact[i].geom1), owner(d.contact[i].geom2)} == {a, b} for i in range(d.ncon))


def test_scene_holds_every_joint_of_both_robots_and_a_free_apple(g1):
    alone = MujocoBackend(g1).model
    m = build_spec(g1, HANDOVER, ROBOTS).compile()
    assert m.nq == 2 * alone.nq + 7  # two robots and the apple's free joint
    for r in ROBOTS:
        for name in g1.joint_names:
            assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{r}/{name}") >= 0, f"{r}/{name}"
    assert m.body("apple").dofnum == 6


def test_bad_scene_requests_are_clear_errors(g1):
    with pytest.raises(ValueError, match="unknown scene 'kitchen'"):
        get_scene("kitchen")
    with pytest.raises(ValueError, match="holds 2 robots"):
        build_spec(g1, HANDOVER, ["g1a"])
    with pytest.raises(ValueError, match="must differ"):
        build_spec(g1, HANDOVER, ["g1a", "g1a"])
    w = SharedWorld(g1, HANDOVER, ROBOTS)
    with pytest.raises(ValueError, match="not in this world"):
        w.view("g1c")
    w.close()


def test_both_stand_in_their_harness_where_placed_facing_each_other(world):
    for _ in range(50):
        world.step_all(DT)
    for robot, place in zip(ROBOTS, HANDOVER.placements):
        r = world.read(robot)
        pelvis = world.data.xpos[world.bindings[robot].pelvis]
        assert np.hypot(pelvis[0] - place.x, pelvis[1] - place.y) < 0.02, robot
        # the harness holds each robot at its own heading: g1b keeps facing g1a (yaw pi)
        assert abs(math.remainder(heading(r.imu_quat) - place.yaw, 2 * math.pi)) < 0.02, robot
        assert abs(r.base_height - world.profile.standing_pelvis_height) < 0.05, robot


def test_each_view_drives_only_its_own_robot(world, g1):
    a, b = world.view("g1a"), world.view("g1b")
    reach = arms_forward(g1, -0.8)
    for _ in range(50):
        a.set_targets(reach, g1.kp, g1.kd)
        b.set_targets(g1.default_pose, g1.kp, g1.kd)
        world.step_all(DT)
    arm = g1.arm_idx
    assert np.abs(a.read().q[arm] - reach[arm]).max() < 0.05
    assert np.abs(b.read().q[arm] - g1.default_pose[arm]).max() < 0.05


def test_the_robots_touch_when_both_reach_and_not_when_one_does(world, g1):
    """Hands meet midway only if both reach: the contact is real physics between two robots."""
    reach = arms_forward(g1, -1.2)
    touching = []
    for _ in range(50):
        world.set_targets("g1a", reach, g1.kp, g1.kd)
        world.step_all(DT)
        touching.append(contacts_between(world, "g1a", "g1b"))
    assert max(touching) == 0
    touching.clear()
    for _ in range(50):
        world.set_targets("g1a", reach, g1.kp, g1.kd)
        world.set_targets("g1b", reach, g1.kp, g1.kd)
        world.step_all(DT)
        touching.append(contacts_between(world, "g1a", "g1b"))
    assert max(touching) > 0


def test_the_apple_rests_on_the_pedestal_and_a_hand_moves_it(world, g1):
    apple = world.data.body("apple")
    for _ in range(25):
        world.step_all(DT)
    rest = apple.xpos.copy()
    assert abs(rest[2] - 0.781) < 0.005  # on the pedestal, not through it
    # g1a's right hand comes down on the apple from above: waypoints found by inverse kinematics
    # (arm joints in packet order), each reached over 0.7 s as the slew limiter would
    names = g1.joint_names
    arm = [names.index(f"right_{j}_joint") for j in
           ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")]
    waypoints = [[-0.66, -0.97, -0.15, -0.16, 0.17, 1.55, 0.26], [-0.57, -0.63, -0.1, 0.42, 0.02, 0.85, 0.06],
                 [-0.79, -0.49, -0.99, 1.61, -0.95, -0.13, -0.1]]
    q = g1.default_pose.copy()
    for goal in map(np.array, waypoints):
        start = q[arm].copy()
        for k in range(50):
            q[arm] = start + min(1.0, (k + 1) / 35) * (goal - start)
            world.set_targets("g1a", q, g1.kp, g1.kd)
            world.step_all(DT)
    assert np.linalg.norm(apple.xpos - rest) > 0.01, "the apple never felt the hand"


def test_views_stepping_from_their_own_threads_advance_the_world_together(world, g1):
    views = [world.view(r) for r in ROBOTS]

    def loop(v):
        for _ in range(20):
            v.set_targets(g1.default_pose, g1.kp, g1.kd)
            v.step(DT)

    threads = [threading.Thread(target=loop, args=(v,), daemon=True) for v in views]  # daemon: a hang cannot block exit
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=scaled(30))
    assert not any(t.is_alive() for t in threads)
    assert world.advances == 20  # once per period, not once per robot
    assert views[0].read().sim_time == pytest.approx(20 * DT)
    assert views[1].read().sim_time == views[0].read().sim_time


def test_a_robot_that_stops_stepping_stalls_no_one_forever(g1):
    w = SharedWorld(g1, HANDOVER, ROBOTS, stall_timeout_s=0.2)
    with pytest.raises(RuntimeError, match="not every robot stepped"):
        w.view("g1a").step(DT)
    w.close()


def test_closing_the_world_releases_a_robot_waiting_to_step(world):
    errors: list[BaseException] = []

    def wait_for_step():
        try:
            world.view("g1a").step(DT)
        except BaseException as exc:  # noqa: BLE001 - the test inspects it
            errors.append(exc)

    t = threading.Thread(target=wait_for_step, daemon=True)
    t.start()
    t.join(timeout=0.2)
    assert t.is_alive()  # waiting for g1b
    world.close()
    t.join(timeout=scaled(2))
    assert not t.is_alive() and len(errors) == 1 and isinstance(errors[0], WorldClosed)
