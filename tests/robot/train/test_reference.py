"""The squat reference: its table, its rate limit, and the same leg targets in the runner and the env."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest
from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.loco.profile import _parse, load_policy_profile
from homie_robot.loco.reference import POLICY_DT, SquatReference
from homie_robot.loco.runner import LocoRunner
from homie_train_loco.config import TrainConfig
from homie_train_loco.crouch import reference_offsets
from homie_train_loco.env import VecEnv
from homie_train_loco.sim import body_joints


PROFILE = "homie_g1_squat"


@pytest.fixture(scope="module")
def ref() -> SquatReference:
    return load_policy_profile(PROFILE).squat_reference


def make_env(fraction: float = 0.0, height: float = 0.3, n: int = 8) -> VecEnv:
    cfg = TrainConfig()
    cfg.sim.policy_profile = PROFILE
    cfg.env.num_envs = n
    cfg.randomization.enabled = False
    cfg.env.squat_fraction, cfg.env.stand_fraction, cfg.env.height = 1.0, 0.0, (height, height)
    cfg.env.crouch_start_fraction = fraction
    return VecEnv(cfg, np.random.default_rng(5))


def test_the_profiles_table_is_what_the_crouch_kinematics_give(ref):
    env = make_env(n=1)
    want = reference_offsets(env.crouch, body_joints(env.robot), env.policy.actions, ref.heights, ref.top)
    assert ref.offsets == pytest.approx(want, abs=1e-3)  # the profile prints three decimals
    env.close()


def test_offsets_are_zero_at_the_walking_height_and_fold_the_knees_below_it(ref):
    p = load_policy_profile(PROFILE)
    knee = [p.actions.index(n) for n in ("left_knee_joint", "right_knee_joint")]
    hip = [p.actions.index(n) for n in ("left_hip_pitch_joint", "right_hip_pitch_joint")]
    at = ref.offset(np.array([0.9, ref.top, 0.5, 0.28, 0.1]))
    assert np.all(at[0] == 0) and np.all(at[1] == 0)  # above the table: as at its top
    assert np.all(at[2, knee] > 1.0) and np.all(at[2, hip] < -0.8)
    assert np.all(at[3] == pytest.approx(ref.offsets[-1])) and np.all(at[4] == at[3])  # clipped below
    mid = ref.offset(np.array([(ref.heights[2] + ref.heights[3]) / 2]))[0]
    assert mid == pytest.approx((ref.offsets[2] + ref.offsets[3]) / 2)


def test_the_reference_height_follows_the_command_at_its_rate(ref):
    h = np.array([ref.top, ref.top, 0.5])
    cmd = np.array([0.3, 0.74, 0.74])
    nxt = ref.follow(h, cmd)
    assert nxt == pytest.approx([ref.top - ref.rate * POLICY_DT, ref.top, 0.5 + ref.rate * POLICY_DT])
    for _ in range(100):
        h = ref.follow(h, cmd)
    assert h == pytest.approx([0.3, 0.74, 0.74])
    low = np.array([0.3])  # a command below the table: the reference stops at its lowest row
    for _ in range(100):
        low = ref.follow(low, np.array([0.05]))
    assert low[0] == pytest.approx(ref.heights[-1])


BASE = load_policy_profile("homie_g1")


def profile_text(table: str) -> str:
    text = resources.files("homie_robot.loco").joinpath("profiles/homie_g1.toml").read_text()
    return text + "\n[squat_reference]\n" + table


ZERO, ONE = "[" + ", ".join(["0.0"] * 12) + "]", "[" + ", ".join(["1.0"] * 12) + "]"


@pytest.mark.parametrize("table, message", [
    (f"rate = 1.0\nheights = [0.5, 0.74]\noffsets = [{ZERO}, {ONE}]", "must decrease"),
    (f"rate = 1.0\nheights = [0.74]\noffsets = [{ZERO}]", "at least 2"),
    (f"rate = 1.0\nheights = [0.74, 0.5]\noffsets = [{ZERO}]", "2 rows of 12"),
    ("rate = 1.0\nheights = [0.74, 0.5]\noffsets = [[0.0, 0.0], [1.0, 1.0]]", "2 rows of 12"),
    (f"rate = 1.0\nheights = [0.74, 0.5]\noffsets = [{ONE}, {ONE}]", "must be 0"),
    (f"rate = 0.0\nheights = [0.74, 0.5]\noffsets = [{ZERO}, {ONE}]", "rate must be > 0"),
    (f"heights = [0.74, 0.5]\noffsets = [{ZERO}, {ONE}]", "missing 'rate'"),
])
def test_a_bad_table_is_refused_with_what_is_wrong(table, message):
    with pytest.raises(ValueError, match=message):
        _parse(profile_text(table), "test.toml")


def test_a_good_table_parses_and_the_papers_profile_has_none():
    p = _parse(profile_text(f"rate = 0.5\nheights = [0.74, 0.5]\noffsets = [{ZERO}, {ONE}]"), "test.toml")
    assert p.squat_reference.rate == 0.5 and p.squat_reference.offsets.shape == (2, 12)
    assert BASE.squat_reference is None


class ZeroPolicy:
    """A policy that outputs no action: the leg targets are then the default plus the reference."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(12, dtype=np.float32)


def test_the_runner_adds_the_reference_under_the_actions_and_resets_it(g1, ref):
    profile = load_policy_profile(PROFILE)
    runner = LocoRunner(ZeroPolicy(), profile, g1)
    backend = MujocoBackend(g1, harness=True)
    reading = backend.read()
    default = profile.defaults(profile.actions)
    first = runner.step(reading, np.array([0.0, 0.0, 0.0, 0.3]))
    assert first.q[:12] == pytest.approx(default + ref.offset(np.array([ref.top - ref.rate * POLICY_DT]))[0])
    for _ in range(50):
        legs = runner.step(reading, np.array([0.0, 0.0, 0.0, 0.3]))
    assert legs.q[:12] == pytest.approx(default + ref.offset(np.array([0.3]))[0])
    runner.reset()
    assert runner.step(reading, np.array([0.0, 0.0, 0.0, 0.74])).q[:12] == pytest.approx(default)
    plain = LocoRunner(ZeroPolicy(), BASE, g1)  # HOMIE's layout: no reference at any height
    assert plain.step(reading, np.array([0.0, 0.0, 0.0, 0.3])).q[:12] == pytest.approx(BASE.defaults(BASE.actions))


def test_the_env_drives_the_same_targets_as_the_runner(ref):
    env = make_env(fraction=0.0, height=0.3)
    assert np.all(env.ref_height == ref.top)  # standing starts
    lay = env.lay
    for _ in range(3):
        env.step(np.zeros((env.n, env.n_act)))
    h = ref.top - 3 * ref.rate * POLICY_DT
    assert env.ref_height == pytest.approx(np.full(env.n, h))
    legs = env.ctrl[:, 0, lay.act[lay.leg_idx]]
    assert legs == pytest.approx(np.tile(env.leg_default + ref.offset(np.array([h]))[0], (env.n, 1)))
    env.close()


def test_a_crouched_start_begins_with_its_reference_down_at_the_command(ref):
    env = make_env(fraction=1.0, height=0.4)
    assert env.ref_height == pytest.approx(np.full(env.n, 0.4))
    env.close()


def test_a_state_saved_before_the_reference_loads_standing(ref):
    env = make_env(fraction=0.0)
    state = env.state_dict()
    del state["ref_height"]
    env.ref_height[:] = 0.3
    env.load_state_dict(state)
    assert np.all(env.ref_height == 0.3)  # untouched: keeps what it had (fresh envs stand)
    fresh = make_env(fraction=0.0)
    fresh.load_state_dict(state)
    assert np.all(fresh.ref_height == ref.top)
    for e in (env, fresh):
        e.close()


def test_an_exported_checkpoints_profile_keeps_the_reference(ref):
    from homie_train_loco.export import profile_text as exported

    p = _parse(exported(PROFILE, "policy_000123"), "policy_000123.toml")
    assert p.name == "policy_000123"
    assert p.squat_reference.offsets == pytest.approx(ref.offsets) and p.squat_reference.rate == ref.rate
