"""Typed training configuration, loaded from TOML so a run is described by one file.

Every table in the file maps to one dataclass below; unknown keys are errors (a typo
must not silently fall back to a default and change the experiment).
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

from homie_cli.named import resolve_named


@dataclass
class SimConfig:
    model: str = "feetonly"  # the Playground feet-only-collision G1 (fast contacts)
    timestep: float = 0.005
    decimation: int = 4  # physics steps per 50 Hz policy step
    threads: int = 2  # mujoco.rollout threads; 0: every core (cpu_threads)
    # Newton over a sparse constraint Jacobian: the same solution as dense (MuJoCo's pick for
    # nv < 60), 12 % faster here (bench/bench_train_loco.py). CG and PGS go unstable at 3 iterations.
    jacobian: str = "sparse"  # "sparse", "dense" or "auto"
    robot_profile: str = "g1"  # homie_common profile: joint names, limits, upper-body gains
    policy_profile: str = "homie_g1"  # observation layout, scales, leg gains, default pose
    # Not in the paper (collisions.py): the Dex3-1 hands' mass at the wrists, and the
    # self-collisions of the Menagerie G1 that eval-loco scores on. Off: the feet-only model.
    dex3_hands: bool = False
    self_collisions: bool = False


@dataclass
class EnvConfig:
    num_envs: int = 512
    episode_s: float = 20.0
    command_every_s: float = 4.0
    fall_gravity_xy: float = 0.8
    init_joint_scale: tuple[float, float] = (0.8, 1.2)
    init_joint_offset: float = 0.1
    init_base_vel: float = 0.5
    # Command mix (docs/training.md): a third squat at zero velocity, a sixth stand, half walk.
    squat_fraction: float = 1 / 3
    stand_fraction: float = 1 / 6
    vx: tuple[float, float] = (-0.8, 1.2)
    vy: tuple[float, float] = (-0.5, 0.5)
    yaw: tuple[float, float] = (-0.8, 0.8)
    height: tuple[float, float] = (0.24, 0.74)
    walk_height: float = 0.74
    # Not in the paper (docs/research-log.md, "dead zones"): of the walking commands, this share moves
    # along one axis only (vx, vy or yaw, drawn evenly; the other two zero), so turning in place,
    # stepping sideways and a crawl are asked for on their own and not only inside a combined walk.
    single_axis_fraction: float = 0.0
    # Share of walking commands at a squat height drawn from walk_heights instead of walk_height.
    squat_walk_fraction: float = 0.0
    walk_heights: tuple[float, float] = (0.5, 0.74)
    # Share of episodes that start as a squat, crouched at the commanded height (crouch.py);
    # 0 in the paper's recipe. Their base velocity is scaled by crouch_base_vel.
    crouch_start_fraction: float = 0.0
    crouch_base_vel: float = 0.2
    crouch_joint_offset: float = 0.05  # rad, uniform noise on the crouch's pitch joints


@dataclass
class CurriculumConfig:
    enabled: bool = True  # off: the full upper-body range from the first step (the ablation)
    every_s: float = 1.0
    step: float = 0.05
    threshold: float = 0.8  # fraction of the x-velocity tracking reward's maximum
    initial_ratio: float = 0.0


@dataclass
class RewardConfig:
    knee_enabled: bool = True  # r_knee, the squat-knee term
    only_positive: bool = True  # clip each step's total at 0 so that dying early never pays
    # Reward on the step an episode falls, added after that clip (so it can be negative); 0, as
    # in the paper's table. Not a time-out: those are bootstrapped, not ended.
    termination: float = 0.0
    # Not in the paper: torque_limits over the legs only. Over all joints (the paper's sum) it is
    # almost all the arms' (iteration 4 450 at ratio 1: 17 N m of over-demand per step on the
    # arms, 0.04 on the legs; 74 on the arms with the self-collisions), which the curriculum
    # drives and the policy cannot change: at -0.1 it was the largest term of the reward.
    torque_limits_legs_only: bool = False
    sigma: float = 0.25
    scales: dict[str, float] = field(
        default_factory=lambda: {
            "track_vx": 1.5, "track_vy": 1.0, "track_yaw": 2.0, "track_height": 2.0, "knee": -0.75,
            "orientation": -1.5, "lin_vel_z": -0.5, "ang_vel_xy": -0.025, "action_rate": -0.01,
            "smoothness": -0.05, "dof_acc": -2.5e-7, "dof_pos_limits": -2.0, "hip_deviation": -0.2,
            "ankle_deviation": -0.5, "torques": -2.5e-6, "dof_vel": -1e-4, "feet_air_time": 0.05,
            "no_fly": 0.75, "feet_clearance": -0.25, "feet_distance": 0.5, "knee_distance": 1.0,
            "feet_slip": -0.25, "stumble": -1.5, "stand_still": -0.15,
            "feet_ground_parallel": -2.0, "feet_parallel": -3.0, "joint_power": -2e-5, "torque_limits": -0.1,
            "joint_tracking": -0.1, "feet_contact_force": -2.5e-4, "action_vanish": -1.0,
            # the paper's table lists +2.5e-4 for |v_z F_z|, which would pay for stamping: a penalty here
            "contact_momentum": -2.5e-4,
            # not in the paper: feet whose contact keeps to the observation's gait clock while a
            # motion is asked for (a profile with gait_period_s; none in the paper's)
            "gait_contact": 0.0,
        }
    )
    # Left out of the paper's table: "dof vel limit" (our G1 profile has no joint speed limits).
    max_contact_force: float = 500.0  # N, about 1.5 body weights (the paper gives no F_th)
    power_speed_floor: float = 0.1  # joint power's denominator |v|^2 + 0.2|w|^2 never below this
    soft_dof_limit: float = 0.975
    clearance_target: float = 0.14
    min_feet_distance: float = 0.2
    max_feet_distance: float = 0.35
    foot_rest_height: float = 0.036  # ankle-roll origin above the floor when the sole is flat
    gait_stance: float = 0.55  # share of the gait clock's period each foot should stand (gait_contact)


@dataclass
class RandomizationConfig:
    enabled: bool = True
    pool: int = 64  # randomized models shared by the envs; each reset draws one
    friction: tuple[float, float] = (0.1, 2.0)
    # Per-link restitution, the paper's U(0, 1); the foot-floor contact gets half (PhysX averages
    # with the ground's 0) as the damping ratio of MuJoCo's soft contact (sim.damping_ratio).
    # Off by default: PhysX bounces only impacts above 0.5 m/s (legged_gym's threshold), MuJoCo's
    # damping acts at every speed. With (0, 1) our iteration-430 policy fell 84 times where it
    # fell 20-29 without (128 envs x 10 s); HOMIE's own checkpoint 8 and 8.
    restitution: tuple[float, float] = (0.0, 0.0)
    torque_offset: float = 0.05  # N m, per joint, constant per model: "actuation offset"
    kp_scale: tuple[float, float] = (0.9, 1.1)
    kd_scale: tuple[float, float] = (0.9, 1.1)
    mass_scale: tuple[float, float] = (0.8, 1.2)
    torso_com: float = 0.1
    torso_payload: tuple[float, float] = (0.0, 0.0)
    hand_payload: tuple[float, float] = (-0.1, 0.6)  # the paper's -0.1..0.3, widened: Dex3 hands add 0.5 kg
    push_every_s: float = 4.0
    push_vel: float = 0.5
    # observation noise, in the observation's scaled units (docs/training.md)
    noise_ang_vel: float = 0.25
    noise_gravity: float = 0.05
    noise_dof_pos: float = 0.02
    noise_dof_vel: float = 0.1


@dataclass
class SymmetryConfig:
    enabled: bool = True  # mirrored transitions in the batch plus the two symmetry losses
    actor_coef: float = 1.0
    critic_coef: float = 1.0


@dataclass
class PPOConfig:
    steps_per_iter: int = 24
    epochs: int = 5
    minibatches: int = 4
    lr: float = 1e-3
    desired_kl: float = 0.01
    clip: float = 0.2
    entropy_coef: float = 0.01
    value_coef: float = 1.0
    gamma: float = 0.99
    lam: float = 0.95
    max_grad_norm: float = 1.0
    init_std: float = 1.0
    estimator_coef: float = 1.0  # weight of the velocity regression in the estimator's loss
    device: str = "auto"  # "auto": cuda when available, else cpu
    torch_threads: int = 2  # 0: every core (cpu_threads)


@dataclass
class NetConfig:
    actor: tuple[int, ...] = (512, 256, 256)
    critic: tuple[int, ...] = (512, 256, 256)
    estimator: tuple[int, ...] = (256, 256)
    latent: int = 32
    target: tuple[int, ...] = (256, 256)  # HIM's target network: next frame -> latent
    prototypes: int = 64


@dataclass
class EstimatorConfig:
    """HIM's estimator training: its own Adam, velocity regression plus the swapped-assignment loss."""

    contrastive: bool = True  # off: the latent learns through the actor instead (our first runs)
    lr: float = 1e-3
    max_grad_norm: float = 10.0
    temperature: float = 3.0
    sinkhorn_eps: float = 0.05
    sinkhorn_iters: int = 3


@dataclass
class RunConfig:
    seed: int = 1
    iterations: int = 2000
    out_dir: str = "runs/g1"
    checkpoint_every: int = 20
    keep_every: int = 200  # also keep a numbered copy every this many iterations
    eval_episodes: int = 0  # >0: eval-loco this many episodes at each checkpoint for "best"
    progress: bool = True


@dataclass
class TrainConfig:
    sim: SimConfig = field(default_factory=SimConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    rewards: RewardConfig = field(default_factory=RewardConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    symmetry: SymmetryConfig = field(default_factory=SymmetryConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    net: NetConfig = field(default_factory=NetConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    run: RunConfig = field(default_factory=RunConfig)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def cpu_threads(n: int) -> int:
    """A thread count from the config: n itself, or every core of this machine for 0."""
    return n if n > 0 else (os.cpu_count() or 1)


def _build(cls: type, raw: dict[str, Any], where: str) -> Any:
    known = {f.name: f for f in fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in raw.items():
        if key not in known:
            raise ValueError(f"{where}: unknown key {key!r} (known: {', '.join(known)})")
        default = getattr(cls(), key)
        if is_dataclass(default):
            kwargs[key] = _build(type(default), value, f"{where}.{key}")
        elif key == "scales" and isinstance(default, dict):
            unknown = set(value) - set(default)
            if unknown:
                raise ValueError(f"{where}.scales: unknown reward terms {sorted(unknown)}")
            kwargs[key] = {**default, **{k: float(v) for k, v in value.items()}}
        elif isinstance(default, tuple):
            kwargs[key] = tuple(value)
        elif isinstance(default, float):
            kwargs[key] = float(value)
        else:
            kwargs[key] = value
    return cls(**kwargs)


CONFIGS_DIR = Path(__file__).with_name("configs")


def resolve_config(path: str | Path) -> Path:
    """`path` if it names a file, else the shipped config of that name (`g1`, `g1_cmd`, `g1_track`, `g1_paper`, `tiny`)."""
    return resolve_named(path, CONFIGS_DIR, ".toml", "config")


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def _load_raw(path: Path, seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The file's tables over those of the config it `extends` (a file or a shipped name), so a
    fine-tune states only what it changes."""
    if path in seen:
        raise ValueError(f"{path.name}: extends itself through {' -> '.join(p.name for p in seen)}")
    raw = tomllib.loads(path.read_text())
    base = raw.pop("extends", None)
    if base is None:
        return raw
    base_path = Path(base) if Path(base).is_absolute() else path.parent / base
    return _merge(_load_raw(resolve_config(base_path if base_path.is_file() else base), (*seen, path)), raw)


def load_config(path: str | Path) -> TrainConfig:
    path = resolve_config(path)
    return _build(TrainConfig, _load_raw(path), path.name)


def from_dict(raw: dict[str, Any]) -> TrainConfig:
    return _build(TrainConfig, raw, "config")
