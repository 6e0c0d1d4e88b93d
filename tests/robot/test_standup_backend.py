"""A simulated robot that fell is stood up where it lay and held by the harness for the
stand-up only; forces that others put on the pelvis (eval-loco's pushes) are left alone."""

from __future__ import annotations

import numpy as np
import pytest

from homie_common.state import gravity_xy
from homie_common.profiles import load_profile
from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.rtf import RealTimeFactor


def limp(b: MujocoBackend, seconds: float) -> None:
    pr = b.profile
    for _ in range(int(seconds / 0.02)):
        b.set_targets(pr.default_pose, np.zeros_like(pr.kp), pr.kd)  # damping: kp 0
        b.step(0.02)


def test_a_fallen_robot_stands_up_where_it_lay_and_the_harness_lets_go():
    b = MujocoBackend(load_profile("g1"), harness=False)
    pelvis = b.robot.pelvis
    b.data.qvel[b.robot.free_vadr] = 1.0  # a shove forward, then limp
    limp(b, 3.0)
    lay = b.read()
    assert gravity_xy(lay.imu_quat) > 0.8 and lay.base_height < 0.4
    x, y = b.data.qpos[b.robot.free_qadr:b.robot.free_qadr + 2].copy()
    b.stand_up(1.0)
    r = b.read()
    assert gravity_xy(r.imu_quat) < 0.01 and r.base_height > 0.75
    assert np.allclose(b.data.qpos[b.robot.free_qadr:b.robot.free_qadr + 2], (x, y))
    pr = b.profile
    for _ in range(25):  # 0.5 s: held
        b.set_targets(pr.default_pose, pr.kp, pr.kd)
        b.step(0.02)
    assert b.robot.lift_steps > 0 and np.abs(b.data.xfrc_applied[pelvis]).sum() > 0
    for _ in range(30):  # past 1 s: let go
        b.set_targets(pr.default_pose, pr.kp, pr.kd)
        b.step(0.02)
    assert b.robot.lift_steps == 0 and not b.data.xfrc_applied[pelvis].any()
    b.data.xfrc_applied[pelvis, 0] = 60.0  # a push from outside survives the step
    b.step(0.02)
    assert b.data.xfrc_applied[pelvis, 0] == 60.0


def test_real_time_factor():
    f = RealTimeFactor(window_s=2.0)
    assert f.update(0.0, 0.0) is None  # not a window's worth yet
    for i in range(1, 41):
        rtf = f.update(i * 0.1, i * 0.05)  # the simulation at half speed
    assert rtf == pytest.approx(0.5)
    # a scene reset puts the simulated time back to 0: a new window, never a negative factor
    assert f.update(4.1, 0.0) is None and f.update(4.5, 0.4) is None
    assert f.update(5.1, 1.0) == pytest.approx(1.0)
