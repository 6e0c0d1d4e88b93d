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
