"""The π_loco runner without anyone's weights: observation layout, profiles, checkpoint formats."""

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
    with pytest.raises(ValueError, match="is TorchScript, which is a program"):
        LocoRunner.from_checkpoint(ckpt, g1)  # code, not data: only when asked for
    runner = LocoRunner.from_checkpoint(ckpt, g1, allow_code=True)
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


class Wide(torch.nn.Module):
    def forward(self, x):
        return torch.zeros(x.shape[0], 7)


def him_arrays(obs=456, frame=76, latent=32, n_act=12) -> dict:
    rng = np.random.default_rng(1)
    shapes = {"estimator.net.0": (64, obs), "estimator.net.2": (3 + latent, 64),
              "actor.0": (64, frame + 3 + latent), "actor.2": (n_act, 64)}
    out = {}
    for name, shape in shapes.items():
        out[f"{name}.weight"] = rng.standard_normal(shape).astype(np.float32) * 0.1
        out[f"{name}.bias"] = rng.standard_normal(shape[0]).astype(np.float32) * 0.1
    return out


def write_bad(path, kind):
    if kind == "garbage":
        path.write_bytes(b"\x00junk, not a model" * 10)
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "wrong width":
        np.savez(path, **him_arrays(obs=100))
    elif kind == "wrong actions":
        np.savez(path, **him_arrays(n_act=7))
    elif kind == "no actor":
        np.savez(path, **{k: v for k, v in him_arrays().items() if k.startswith("estimator")})
    elif kind == "pickled":
        np.save(path.with_suffix(""), np.array([{"a": 1}], dtype=object), allow_pickle=True)
        path.with_suffix(".npy").rename(path)
    elif kind == "wide":
        torch.jit.script(Wide()).save(str(path))


@pytest.mark.parametrize("name, kind, message", [
    ("p.npz", "garbage", "not a weights file"),
    ("p.npz", "empty", "not a weights file"),
    ("p.npz", "pickled", "not a weights file"),
    ("p.npz", "wrong width", "the estimator reads 100 values, the profile builds 456"),
    ("p.npz", "wrong actions", "the actor gives 7 actions, the profile drives 12"),
    ("p.npz", "no actor", "no layers actor"),
    ("p.onnx", "garbage", "not a loadable ONNX model"),
    ("p.onnx", "empty", "not a loadable ONNX model"),
    ("p.pt", "garbage", "not a TorchScript module"),
    ("p.pt", "wide", r"gives \(7,\) actions, profile homie_g1 drives 12"),
])
def test_a_checkpoint_that_is_not_what_it_says_is_one_error_when_it_loads(g1, tmp_path, name, kind, message):
    if name.endswith(".onnx"):
        pytest.importorskip("onnxruntime", reason="ONNX checkpoints need onnxruntime, which is not installed: pip install -e '.[onnx]'")
    path = tmp_path / name
    write_bad(path, kind)
    with pytest.raises(ValueError, match=message):
        LocoRunner.from_checkpoint(path, g1, allow_code=True)


def test_a_weights_checkpoint_runs_the_profiles_network(g1, tmp_path):
    path = tmp_path / "w.npz"
    np.savez(path, **him_arrays())
    runner = LocoRunner.from_checkpoint(path, g1)
    legs = runner.step(MujocoBackend(g1, harness=True).read(), np.array([0.3, 0, 0, 0.74]))
    assert legs.q.shape == (14,) and np.isfinite(legs.q).all() and runner.bad_outputs == 0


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
