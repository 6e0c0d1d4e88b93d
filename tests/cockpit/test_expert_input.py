"""The expert cockpit input never holds the sender up while its plan thinks."""

from __future__ import annotations

import threading
import time

import numpy as np

from homie_cockpit.inputs.expert import ExpertInput
from homie_drive.frame import TeleopFrame


class SlowPlan:
    """Frames whose arms say the time asked; at 1 s of episode time one call takes 2 s (a
    phase's inverse kinematics took over 100 ms on a busy machine); over at 4 s."""

    failed = None

    def __init__(self) -> None:
        self.slow_done = threading.Event()

    def read(self, t: float) -> TeleopFrame | None:
        if t >= 4.0:
            return None
        if t >= 1.0 and not self.slow_done.is_set():
            time.sleep(2.0)
            self.slow_done.set()
        return TeleopFrame(arms=np.full(14, t))


def test_a_slow_phase_start_does_not_stall_the_sender(g1):
    expert = ExpertInput("pick-place", g1)
    expert.plan = SlowPlan()
    try:
        t0 = time.monotonic()
        worst, frames = 0.0, []
        while (t := time.monotonic() - t0) < 6.0:
            asked = time.monotonic()
            frame = expert.read(t)
            worst = max(worst, time.monotonic() - asked)
            if frame is None:
                break
            frames.append(frame)
            time.sleep(0.01)
        assert expert.plan.slow_done.is_set() and frames  # the slow call happened, and the episode ended
        assert worst < 1.0, worst  # the sender was never held up for the plan's 2 s
        assert frame is None and 3.9 < t < 6.0  # it still ends when the plan does
    finally:
        expert.close()


def test_the_expert_takes_over_only_when_asked_and_names_its_one_mode(g1):
    import pytest

    from homie_drive.frame import InputError

    assert ExpertInput("squat-pick", g1).takeover is False
    assert ExpertInput("squat-pick:takeover", g1).takeover is True
    with pytest.raises(InputError, match="only mode is 'takeover'"):
        ExpertInput("squat-pick:later", g1)
    with pytest.raises(InputError, match="unknown task"):
        ExpertInput("juggle:takeover", g1)


def test_a_takeover_starts_from_the_arms_waist_and_command_the_robot_applies(g1):
    from types import SimpleNamespace

    expert = ExpertInput("squat-pick:takeover", g1)
    q = np.linspace(-0.5, 0.5, len(g1.joint_names))
    expert._robot_state = SimpleNamespace(q_target=q.tolist(), loco=[0.1, 0.0, 0.2, 0.6])
    took = expert._applied()
    assert np.allclose(took.arms, q[g1.arm_idx]) and took.waist_yaw == q[g1.waist_yaw_idx]
    assert np.allclose(took.loco, [0.1, 0.0, 0.2, 0.6])


class ShortPlan:
    """Frames whose arms say the time asked, over at 1 s."""

    failed = None

    def read(self, t: float) -> TeleopFrame | None:
        return TeleopFrame(arms=np.full(14, t)) if t < 1.0 else None


def scene(expert: ExpertInput, success: bool, holding_s: float) -> None:
    """What the robot's sim state last said of the task episode."""
    from homie_common.state import SimTask

    expert._latest = (time.monotonic(), None, SimTask("squat-pick", 1000, 1, success, holding_s, ""))


def test_the_expert_holds_its_last_pose_while_the_scene_has_yet_to_judge_a_hold(g1):
    """A simulator behind real time: the plan's hold is over and the can has been up 1.2 s of
    the 2 s the scene asks. The expert holds on until the verdict, a few seconds at most."""
    from homie_cockpit.inputs.expert import VERDICT_WAIT_S

    expert = ExpertInput("squat-pick", g1)
    expert.plan = ShortPlan()
    assert expert._follow(0.9).arms[0] == 0.9
    scene(expert, success=False, holding_s=1.2)
    assert expert._follow(1.5).arms[0] == 0.9  # the last pose, held
    assert expert._follow(2.0).arms[0] == 0.9
    scene(expert, success=True, holding_s=2.0)
    assert expert._follow(2.1) is None and expert._done  # judged: the episode is over

    ended = ExpertInput("squat-pick", g1)  # nothing held up: it ends with its plan
    ended.plan = ShortPlan()
    ended._follow(0.9)
    scene(ended, success=False, holding_s=0.0)
    assert ended._follow(1.0) is None

    late = ExpertInput("squat-pick", g1)  # a hold that never gets there: given up after the wait
    late.plan = ShortPlan()
    late._follow(0.9)
    scene(late, success=False, holding_s=1.0)
    assert late._follow(1.0) is not None and late._follow(1.0 + VERDICT_WAIT_S - 0.1) is not None
    assert late._follow(1.0 + VERDICT_WAIT_S) is None
