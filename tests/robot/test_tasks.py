"""The π_auto task scenes: seeded layouts over the paper's ranges, and success judged from the true state."""

import mujoco
import numpy as np
import pytest

from homie_robot.backends.shared_world import SharedWorld
from homie_sim.tasks import CAN, PICK_PLACE, SQUAT_PICK, TABLE_TOP, TASKS, free_qpos_adr, layout, place_props, Pose2D


def world(g1, task, seed=0, harness=True):
    return SharedWorld(g1, task.scene, ["g1a"], harness=harness, task=task, seed=seed)


def test_layouts_are_seeded_and_span_the_papers_ranges():
    assert layout(PICK_PLACE, 4) == layout(PICK_PLACE, 4) and layout(PICK_PLACE, 4) != layout(PICK_PLACE, 5)
    cans = [layout(PICK_PLACE, s)["can"] for s in range(400)]
    xs, ys, yaws = (np.array([getattr(c, k) for c in cans]) for k in ("x", "y", "yaw"))
    assert np.ptp(xs) > 0.19 and np.ptp(ys) > 0.28  # 20 x 30 cm
    assert np.degrees(yaws).min() < -28 and np.degrees(yaws).max() > 28 and np.abs(np.degrees(yaws)).max() <= 30
    trays = [layout(PICK_PLACE, s)["tray"] for s in range(400)]
    assert np.ptp([t.x for t in trays]) > 0.1 and np.ptp([t.y for t in trays]) > 0.1  # the tray moves too
    for c, t in zip(cans, trays):  # never overlapping: the can's half diagonal is 0.035 m, the tray's 0.127 m
        assert np.hypot(c.x - t.x, c.y - t.y) > 0.035 + 0.127


@pytest.mark.parametrize("name", sorted(TASKS))
def test_a_reset_lays_the_scene_out_and_it_stays_put(g1, name):
    task = TASKS[name]
    w = world(g1, task, seed=7)
    want = layout(task, 7)
    for body, p in want.items():
        assert np.allclose(w.data.body(body).xpos, (p.x, p.y, p.z), atol=1e-9)
    for _ in range(50):  # 1 s: props resting on their supports, nothing sinks or slides
        w.step_all(0.02)
    for body, p in want.items():
        assert np.allclose(w.data.body(body).xpos, (p.x, p.y, p.z), atol=0.01), body
    s = w.task_status()
    assert (s.name, s.seed, s.episode, s.success) == (name, 7, 0, False)
    w.reset(None)  # the next episode takes the next seed
    assert (w.task_status().seed, w.task_status().episode) == (8, 1)
    assert np.allclose(w.data.body(task.object).xpos[:2], [layout(task, 8)[task.object].x, layout(task, 8)[task.object].y])
    w.reset(42)
    assert (w.task_status().seed, w.task_status().episode) == (42, 2)


def settle(w, seconds):
    for _ in range(int(seconds / 0.02)):
        w.step_all(0.02)
    return w.task_status()


def test_pick_place_succeeds_once_the_can_rests_in_the_tray_for_a_second(g1):
    w = world(g1, PICK_PLACE)
    tray = w.data.body("tray").xpos.copy()
    s = settle(w, 0.5)
    assert not s.success and "not in the tray" in s.detail
    place_props(w.model, w.data, {"can": Pose2D(tray[0], tray[1], TABLE_TOP + 0.012 + CAN[2], 0.0)})
    mujoco.mj_forward(w.model, w.data)
    s = settle(w, 0.6)
    assert not s.success and s.holding_s > 0.3 and s.detail == "can resting in the tray"
    s = settle(w, 0.6)
    assert s.success and s.detail == "done"


def test_a_can_thrown_past_the_tray_or_still_moving_is_no_success(g1):
    w = world(g1, PICK_PLACE)
    tray = w.data.body("tray").xpos.copy()
    place_props(w.model, w.data, {"can": Pose2D(tray[0], tray[1], TABLE_TOP + 0.012 + CAN[2] + 0.3, 0.0)})
    a, v = free_qpos_adr(w.model, "can")
    w.data.qvel[v:v + 3] = (0.0, -1.5, 0.0)  # it flies over the tray's wall toward the table's edge
    mujoco.mj_forward(w.model, w.data)
    s = settle(w, 0.1)
    assert not s.success
    s = settle(w, 2.0)
    assert not s.success and "not in the tray" in s.detail


def test_squat_pick_needs_the_can_up_in_the_hand_and_the_robot_standing(g1):
    w = world(g1, SQUAT_PICK)
    s = settle(w, 0.2)
    assert not s.success and "0.20 needed" in s.detail
    can = w.data.body("can").xpos.copy()
    place_props(w.model, w.data, {"can": Pose2D(can[0] + 0.3, can[1], can[2] + 0.4, 0.0)})  # up, but flying: no hand
    mujoco.mj_forward(w.model, w.data)
    w.data.qvel[free_qpos_adr(w.model, "can")[1] + 2] = 3.0
    s = settle(w, 0.04)
    assert not s.success and s.detail == "can up but not in the hand"
