"""The π_loco runner without anyone's weights: observation layout, profiles, TorchScript."""

import numpy as np
import pytest
import torch

from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.loco.evaluate import curriculum_fraction
from homie_robot.loco.observation import ObservationBuilder, projected_gravity
from homie_robot.loco.profile import load_policy_profile, profile_for_checkpoint
from homie_robot.loco.runner import LocoRunner


def test_homie_profile_layout():
    p = load_policy_profile("homie_g1")
    assert p.frame_size == 76 and p.obs_size == 456 and len(p.joints) == 27 and len(p.actions) == 12
    assert "waist_roll_joint" not in p.joints and p.held == {"waist_roll_joint": 0.0, "waist_pitch_joint": 0.0}


def test_history_is_oldest_first_and_zero_at_reset(g1):
    p = load_policy_profile("homie_g1")
    b = ObservationBuilder(p, g1.joint_names)
    q, dq = g1.default_pose.copy(), np.zeros(len(g1.joints))
    up = np.array([1.0, 0, 0, 0])
    first = b.build(np.array([0.5, 0, 0, 0.74]), np.zeros(3), up, q, dq).copy()
    assert np.all(first[0, : 5 * 76] == 0)  # five empty frames, then the newest
    np.testing.assert_allclose(first[0, 5 * 76 : 5 * 76 + 4], [1.0, 0, 0, 0.74], rtol=1e-6)  # vx * 2
    np.testing.assert_allclose(first[0, 5 * 76 + 7 : 5 * 76 + 10], [0, 0, -1])  # gravity, upright
    second = b.build(np.array([0.0, 0, 0.4, 0.74]), np.zeros(3), up, q, dq)
    np.testing.assert_allclose(second[0, 4 * 76 : 5 * 76], first[0, 5 * 76 :])  # shifted one frame older
    assert second[0, 5 * 76 + 2] == pytest.approx(0.2)  # yaw * 0.5
    b.reset()
    assert not b.history.any()


def test_joints_mapped_by_name_not_index(g1):
    p = load_policy_profile("homie_g1")
    b = ObservationBuilder(p, g1.joint_names)
    q = np.zeros(len(g1.joints))
    q[g1.joint_names.index("left_elbow_joint")] = 0.7
    obs = b.build(np.zeros(4), np.zeros(3), np.array([1.0, 0, 0, 0]), q, np.zeros_like(q))
    pos = obs[0, 5 * 76 + 10 : 5 * 76 + 37]
    assert pos[p.joints.index("left_elbow_joint")] == pytest.approx(0.7)


def test_missing_joint_is_a_clear_error(g1):
    p = load_policy_profile("homie_g1")
    with pytest.raises(ValueError, match="lacks: left_knee_joint"):
        ObservationBuilder(p, [n for n in g1.joint_names if n != "left_knee_joint"])


def test_gravity_projection():
    np.testing.assert_allclose(projected_gravity(np.array([1.0, 0, 0, 0])), [0, 0, -1])
    a = 0.3  # pitched forward by 0.3 rad about y: gravity tilts toward +x in the body
    g = projected_gravity(np.array([np.cos(a / 2), 0, np.sin(a / 2), 0]))
    np.testing.assert_allclose(g, [np.sin(a), 0, -np.cos(a)], atol=1e-12)


class Zero(torch.nn.Module):
    def forward(self, x):
        return torch.zeros(x.shape[0], 12) + 0.0 * x[:, :12]


def test_torchscript_checkpoint_with_profile_beside_it(g1, tmp_path):
    ckpt = tmp_path / "zero.pt"
    torch.jit.script(Zero()).save(str(ckpt))
    (tmp_path / "zero.toml").write_text(
        load_policy_profile_text().replace('name = "homie_g1"', 'name = "zero"')
    )
    assert profile_for_checkpoint(ckpt, None).name == "zero"
    runner = LocoRunner.from_checkpoint(ckpt, g1)
    r = MujocoBackend(g1, harness=True).read()
    legs = runner.step(r, np.array([0, 0, 0, 0.74]))
    names = [g1.joint_names[i] for i in legs.idx]
    assert names[:12] == list(runner.profile.actions) and names[12:] == ["waist_roll_joint", "waist_pitch_joint"]
    np.testing.assert_allclose(legs.q[:12], runner.profile.defaults(runner.profile.actions))  # zero action: default


def load_policy_profile_text():
    from importlib import resources

    return resources.files("homie_robot.loco").joinpath("profiles/homie_g1.toml").read_text()


@pytest.mark.parametrize("bad, message", [("missing.onnx", "no such file"), ("x.bin", "unknown format")])
def test_bad_checkpoint_paths(g1, tmp_path, bad, message):
    path = tmp_path / bad
    if bad.endswith(".bin"):
        path.write_bytes(b"\0")
    with pytest.raises(ValueError, match=message):
        LocoRunner.from_checkpoint(path, g1)


def test_curriculum_fraction_stays_in_unit_interval_and_widens_with_ratio():
    u = np.random.default_rng(0).random(20000)
    low, full = curriculum_fraction(u, 0.0), curriculum_fraction(u, 1.0)
    assert 0 <= low.min() and low.max() <= 1 and 0 <= full.min() and full.max() <= 1
    assert low.mean() < 0.06 and 0.45 < full.mean() < 0.55


class NaNAfter:
    """A policy that goes bad: 0.1 for its first two steps, then NaN."""

    def __init__(self):
        self.calls = 0

    def __call__(self, obs):
        self.calls += 1
        return np.full(12, 0.1 if self.calls <= 2 else np.nan, dtype=np.float32)


def test_a_policy_that_outputs_nan_holds_its_last_finite_action_and_is_counted(g1):
    from homie_robot.controller import Controller
    from homie_robot.intake import CommandIntake
    from homie_robot.lease import LeaseArbiter
    from homie_robot.supervisor import SafetyConfig

    runner = LocoRunner(NaNAfter(), load_policy_profile("homie_g1"), g1)
    backend = MujocoBackend(g1, harness=True)
    lease = LeaseArbiter()
    ctl = Controller(g1, backend, CommandIntake(g1, lease), lease, SafetyConfig(), 50.0, 3.0, 10.0, runner)
    for i in range(20):
        ctl.tick(i * 20_000_000)
        assert np.isfinite(backend.data.ctrl).all()  # nothing non-finite reached MuJoCo's controls
    assert runner.bad_outputs == 18  # every step after the second
    np.testing.assert_allclose(runner.last_raw, 0.1)  # the last finite action, held
    assert ctl.nonfinite_targets == 0  # the runner caught it before the controller had to


def test_the_controller_replaces_any_nonfinite_target_by_the_measured_pose(g1):
    from homie_robot.controller import Controller
    from homie_robot.intake import CommandIntake
    from homie_robot.lease import LeaseArbiter
    from homie_robot.supervisor import SafetyConfig

    class Broken:
        def step(self, r, command):
            legs = LocoRunner(lambda obs: np.zeros(12, np.float32), load_policy_profile("homie_g1"), g1).step(r, command)
            legs.q[0] = np.inf
            return legs

    backend = MujocoBackend(g1, harness=True)
    lease = LeaseArbiter()
    ctl = Controller(g1, backend, CommandIntake(g1, lease), lease, SafetyConfig(), 50.0, 3.0, 10.0, Broken())
    ctl.tick(0)
    assert ctl.nonfinite_targets == 1 and np.isfinite(backend.data.ctrl).all()
