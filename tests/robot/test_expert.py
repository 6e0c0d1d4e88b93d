"""The task expert in-process: real MuJoCo, the shipped π_loco on the legs, the expert's
frames through the robot service's target shaping (rehearse), as fast as the CPU goes."""

from __future__ import annotations

import numpy as np
import pytest

from homie_robot.backends.shared_world import SharedWorld
from homie_robot.loco.runner import LocoRunner
from homie_robot.loco.shipped import shipped_policy
from homie_robot.rehearse import rehearse
from homie_sim.expert import ExpertPlan, Phase, Variation, _grip_point
from homie_sim.tasks import PICK_PLACE, SQUAT_PICK


def variation(seed: int) -> Variation:
    return Variation.draw(np.random.default_rng([seed, 0xE4]))


def test_each_seed_varies_the_demonstration_and_the_same_seed_repeats_it():
    assert variation(3) == variation(3)
    assert len({variation(s) for s in range(5)}) == 5


@pytest.mark.parametrize("track_s", [0.1, None])
def test_a_tracked_phase_follows_the_body_that_moves_under_the_arm(g1, track_s):
    """Kinematics only: the pelvis sinks 4 cm and slides 2 cm sideways just after the phase
    started (the squat still settling). Solved once, at the start, the arm puts the hand beside
    its goal by about that much; solved again every 0.1 s, on it."""
    world = SharedWorld(g1, SQUAT_PICK.scene, ["g1a"], harness=False, task=SQUAT_PICK, seed=1000)
    start = world.data.qpos.copy()
    moved = start.copy()
    moved[1] += 0.02
    moved[2] -= 0.04
    now = {"q": start}
    goal = start[:3] + (0.30, -0.20, 0.05)  # ahead of the right shoulder, reached standing, palm down
    plan = ExpertPlan(SQUAT_PICK, g1, lambda: now["q"], variation(0), model=world.model, track_s=track_s)
    plan.phases = (Phase("reach", 1.0, lambda e, q: goal, aim=True, track=True, tolerance=0.05),)
    plan._ends = np.array([1.0 / plan.v.speed])
    for k in range(int(plan.duration * 50)):
        if k == 5:
            now["q"] = moved
        plan.read(k / 50)
    assert plan.failed is None
    q = moved.copy()
    q[plan._arm_qadr()] = plan.arms
    miss = float(np.linalg.norm(_grip_point(plan, q) - goal))
    if track_s is None:
        assert miss > 0.03
    else:
        assert miss < 0.01


def test_squat_pick_turns_the_torso_left_from_where_it_was_and_pick_place_does_not(g1):
    """Kinematics only: the waist command of the plan's frames, standing still."""
    world = SharedWorld(g1, SQUAT_PICK.scene, ["g1a"], harness=False, task=SQUAT_PICK, seed=1000)
    still = world.data.qpos.copy()
    v = variation(4)
    assert 0.2 <= v.waist_yaw <= 0.3
    turned = ExpertPlan(SQUAT_PICK, g1, lambda: still, v, model=world.model)
    yaw = [turned.read(k / 50).waist_yaw for k in range(0, 150, 5)]
    assert yaw[0] == 0.0 and all(b >= a for a, b in zip(yaw, yaw[1:])) and yaw[-1] == pytest.approx(v.waist_yaw)
    assert turned.read(5.0).waist_yaw == pytest.approx(v.waist_yaw)
    from homie_drive.frame import TeleopFrame

    took = ExpertPlan(SQUAT_PICK, g1, lambda: still, v, model=world.model,
                      takeover=TeleopFrame(loco=np.array([0, 0, 0, 0.6]), waist_yaw=-0.1))
    assert took.read(0.0).waist_yaw == pytest.approx(-0.1)  # no jump from what the robot was commanded
    assert took.read(3.0).waist_yaw == pytest.approx(v.waist_yaw)
    table = SharedWorld(g1, PICK_PLACE.scene, ["g1a"], harness=False, task=PICK_PLACE, seed=1000)
    flat = ExpertPlan(PICK_PLACE, g1, lambda: table.data.qpos.copy(), v, model=table.model)
    assert {flat.read(k / 10).waist_yaw for k in range(30)} == {0.0}


@pytest.fixture(scope="module")
def legs(g1):
    return LocoRunner.from_checkpoint(shipped_policy(), g1)


def play(g1, legs, seed: int, task=PICK_PLACE):
    world = SharedWorld(g1, task.scene, ["g1a"], harness=False, task=task, seed=seed)
    legs.reset()
    plan = ExpertPlan(task, g1, lambda: world.data.qpos.copy(), variation(seed), model=world.model)
    seen = rehearse(world, {"g1a": plan}, plan.duration + 0.5, legs={"g1a": legs}, track=("can",))
    return world.task_status(), plan, seen


def test_the_expert_puts_the_can_in_the_tray(g1, legs):
    """Seeds where it succeeded when measured (1000, 1001, 1003); one may go otherwise on
    another CPU's arithmetic, two must not."""
    results = [play(g1, legs, s) for s in (1000, 1001, 1003)]
    ok = [status.success for status, _, _ in results]
    assert sum(ok) >= 2, [(status.detail, plan.failed) for status, plan, _ in results]
    status, plan, seen = next(r for r in results if r[0].success)
    assert plan.failed is None and plan.phase == "wait"
    lifted = max(p[2] for p in seen.bodies["can"]) - seen.bodies["can"][0][2]
    assert lifted > 0.05  # carried over the tray's wall, not pushed along the table


def test_the_expert_squats_picks_the_can_off_the_stool_and_stands_up_with_it(g1, legs):
    """Seeds where it succeeded when measured (1000, 1001, 1002); two of three must."""
    results = [play(g1, legs, s, SQUAT_PICK) for s in (1000, 1001, 1002)]
    assert sum(status.success for status, _, _ in results) >= 2, [(st.detail, plan.failed) for st, plan, _ in results]
    status, plan, seen = next(r for r in results if r[0].success)
    assert plan.failed is None and plan.phase == "hold"
    can_z = [p[2] for p in seen.bodies["can"]]
    assert max(can_z) - can_z[0] > 0.2


class TakenOver:
    """A driver that goes astray, then the expert taking the robot over at `at` s from what
    the driver commanded last (a DAgger round, in-process)."""

    def __init__(self, g1, world, first, at: float, task) -> None:
        self.g1, self.world, self.first, self.at, self.task = g1, world, first, at, task
        self.last = self.taken = None  # the last command before the takeover, the expert's first after it
        self.plan = None

    def read(self, t: float):
        if t < self.at:
            self.last = self.first.read(t)
            return self.last
        if self.plan is None:
            self.plan = ExpertPlan(self.task, self.g1, lambda: self.world.data.qpos.copy(), variation(7),
                                   model=self.world.model, takeover=self.last)
            self.taken = self.plan.read(t - self.at)
            return self.taken
        return self.plan.read(t - self.at)


def test_an_expert_taking_over_plans_from_what_was_commanded_and_finishes_the_task(g1, legs):
    """The first driver raises the hand and squats, then stops driving as a policy that lost its
    way would; the expert takes over from its last command (no settling, no jump to the rest pose
    or to standing) and picks the can from there."""
    seed = 1001
    world = SharedWorld(g1, SQUAT_PICK.scene, ["g1a"], harness=False, task=SQUAT_PICK, seed=seed)
    legs.reset()
    astray = ExpertPlan(SQUAT_PICK, g1, lambda: world.data.qpos.copy(), variation(seed), model=world.model)
    astray.phases = tuple(p for p in astray.phases if p.name in ("settle", "hand up", "squat"))
    astray._ends = np.cumsum([p.duration / astray.v.speed for p in astray.phases])
    at = astray.duration - 0.1
    driver = TakenOver(g1, world, astray, at, SQUAT_PICK)
    seen = rehearse(world, {"g1a": driver}, at + 18.0, legs={"g1a": legs}, track=("can",))
    plan, before, after = driver.plan, driver.last, driver.taken
    assert plan is not None and "settle" not in [p.name for p in plan.phases]
    assert before.loco[3] < 0.5  # it was squatting
    np.testing.assert_allclose(after.arms, before.arms, atol=1e-3)  # from the last command, not the rest pose
    assert after.loco[3] == pytest.approx(before.loco[3], abs=1e-3)
    status = world.task_status()
    can_z = [p[2] for p in seen.bodies["can"]]
    assert status.success, (status.detail, plan.failed)
    assert max(can_z) - can_z[0] > 0.2
