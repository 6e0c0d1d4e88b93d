"""The paper's π_loco evaluation in MuJoCo: episodes of commands and moving arms, scored.

Each episode is 20 s. Commands are resampled every 4 s as in training (a third squat at
zero velocity, a sixth stand, half walk); the upper body (waist yaw and both arms) gets a
new target from the curriculum sampler (ratio 1 = the full range) every second and moves
there linearly. An episode ends early when |g_xy| > 0.8 (the training termination).
Errors are mean absolute errors over the steps the robot was alive: forward velocity in
the heading frame, yaw rate, and height as the policy defines it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from homie_common.profiles import RobotProfile
from homie_robot.backends import BackendReading
from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.controller import gravity_xy
from homie_robot.loco.runner import LocoRunner

DT = 0.02


@dataclass
class EvalConfig:
    episode_s: float = 20.0
    command_every_s: float = 4.0
    arms_every_s: float = 1.0
    curriculum_ratio: float = 1.0
    fall_gravity_xy: float = 0.8


class CommandSampler:
    """C_t = [vx, vy, yaw_rate, height] with the training mix (docs/locomotion.md)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def __call__(self) -> np.ndarray:
        u = self.rng.random()
        if u < 1 / 3:
            return np.array([0.0, 0.0, 0.0, self.rng.uniform(0.24, 0.74)])
        if u < 1 / 2:
            return np.array([0.0, 0.0, 0.0, 0.74])
        r = self.rng
        return np.array([r.uniform(-0.8, 1.2), r.uniform(-0.5, 0.5), r.uniform(-0.8, 0.8), 0.74])


def curriculum_fraction(u: np.ndarray, ratio: float) -> np.ndarray:
    """ρ = -ln(1 - u + u e^-λ) / λ with λ = 20 (1 - 0.99 r): the inverse CDF of a truncated
    exponential on [0, 1]; small ratios keep ρ near 0, ratio 1 makes it nearly uniform."""
    lam = 20.0 * (1.0 - 0.99 * ratio)
    return -np.log(1.0 - u + u * math.exp(-lam)) / lam


class UpperBodySampler:
    """Targets for waist yaw and the arms: default + ρ (limit - default), ρ *= U(0, 1), random side."""

    def __init__(self, profile: RobotProfile, rng: np.random.Generator, ratio: float) -> None:
        self.idx = np.concatenate([[profile.waist_yaw_idx], profile.arm_idx])
        self.default = profile.default_pose[self.idx]
        self.lower, self.upper = profile.lower[self.idx], profile.upper[self.idx]
        self.rng, self.ratio = rng, ratio

    def __call__(self) -> np.ndarray:
        n = len(self.idx)
        rho = curriculum_fraction(self.rng.random(n), self.ratio) * self.rng.random(n)
        limit = np.where(self.rng.random(n) < 0.5, self.lower, self.upper)
        return self.default + rho * (limit - self.default)


@dataclass
class EpisodeResult:
    survived: bool
    living_time_s: float
    vx_error: float
    yaw_error: float
    height_error: float
    trace: dict = field(default_factory=dict, repr=False)

    def summary(self) -> dict:
        d = asdict(self)
        d.pop("trace")
        return d


def heading_velocity(r: BackendReading) -> tuple[float, float]:
    """Forward speed in the heading (yaw-only) frame, and yaw rate about world z."""
    w, x, y, z = r.imu_quat
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    v = r.base_lin_vel
    vx = math.cos(yaw) * v[0] + math.sin(yaw) * v[1]
    # ω_world = R ω_body; its z component is the third row of R times the gyro.
    r_row_z = np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])
    return vx, float(r_row_z @ r.imu_gyro)


def run_episode(
    runner: LocoRunner,
    backend: MujocoBackend,
    command_at: Callable[[float], np.ndarray],
    upper_at: Callable[[float], np.ndarray] | None,
    duration_s: float,
    fall_gravity_xy: float = 0.8,
    keep_trace: bool = False,
) -> EpisodeResult:
    """One episode from a fresh reset; `command_at(t)` and `upper_at(t)` give C_t and the upper-body targets."""
    pr = backend.profile
    backend.reset()
    runner.reset()
    q, kp, kd = pr.default_pose.copy(), pr.kp.copy(), pr.kd.copy()
    upper_idx = np.concatenate([[pr.waist_yaw_idx], pr.arm_idx])
    r = backend.read()
    errs = {"vx": [], "yaw": [], "h": []}
    trace = {k: [] for k in ("t", "vx_cmd", "vx", "yaw_cmd", "yaw", "h_cmd", "h")} if keep_trace else {}
    steps = int(round(duration_s / DT))
    alive = 0
    for i in range(steps):
        t = i * DT
        cmd = command_at(t)
        if upper_at is not None:
            q[upper_idx] = upper_at(t)
        legs = runner.step(r, cmd)
        q[legs.idx], kp[legs.idx], kd[legs.idx] = legs.q, legs.kp, legs.kd
        backend.set_targets(q, kp, kd)
        backend.step(DT)
        r = backend.read()
        if gravity_xy(r.imu_quat) > fall_gravity_xy:
            break
        alive = i + 1
        vx, yaw = heading_velocity(r)
        h = runner.height(r)
        errs["vx"].append(abs(vx - cmd[0]))
        errs["yaw"].append(abs(yaw - cmd[2]))
        errs["h"].append(abs(h - cmd[3]))
        if keep_trace:
            for k, v in zip(trace, (t, cmd[0], vx, cmd[2], yaw, cmd[3], h)):
                trace[k].append(float(v))
    mean = lambda v: float(np.mean(v)) if v else float("nan")  # noqa: E731
    return EpisodeResult(alive == steps, alive * DT, mean(errs["vx"]), mean(errs["yaw"]), mean(errs["h"]), trace)


def piecewise(every_s: float, sample: Callable[[], np.ndarray]) -> Callable[[float], np.ndarray]:
    """A value resampled every `every_s` and held."""
    state = {"k": -1, "v": None}

    def at(t: float) -> np.ndarray:
        k = int(t // every_s)
        if k != state["k"]:
            state["k"], state["v"] = k, sample()
        return state["v"]

    return at


def interpolated(every_s: float, sample: Callable[[], np.ndarray], start: np.ndarray) -> Callable[[float], np.ndarray]:
    """A target resampled every `every_s`, reached linearly over that interval (as in training)."""
    state = {"k": 0, "from": start.copy(), "to": start.copy()}

    def at(t: float) -> np.ndarray:
        k = int(t // every_s)
        if k != state["k"]:
            state["k"], state["from"], state["to"] = k, state["to"], sample()
        s = (t - k * every_s) / every_s
        return state["from"] + s * (state["to"] - state["from"])

    return at


def evaluation_episode(runner: LocoRunner, backend: MujocoBackend, cfg: EvalConfig, rng: np.random.Generator,
                       keep_trace: bool = False) -> EpisodeResult:
    pr = backend.profile
    commands = piecewise(cfg.command_every_s, CommandSampler(rng))
    upper = UpperBodySampler(pr, rng, cfg.curriculum_ratio)
    start = pr.default_pose[upper.idx]
    return run_episode(runner, backend, commands, interpolated(cfg.arms_every_s, upper, start), cfg.episode_s,
                       cfg.fall_gravity_xy, keep_trace)


@dataclass
class SquatPoint:
    command: float  # m, the height command held
    reached: float  # m, the policy's height over the hold's last `settle_s`
    knee: float  # rad, mean of both knees at the end of the hold
    survived: bool


def squat_sweep(runner: LocoRunner, backend: MujocoBackend, heights: list[float], hold_s: float = 6.0,
                settle_s: float = 2.0) -> list[SquatPoint]:
    """Hold each height command at zero velocity from a fresh standing start, arms at rest.

    Why: the episode errors mix walking and squatting; this says how low a policy really
    goes, and with how much knee (HOMIE's checkpoint: 0.28 m with the knees at 2.5 rad).
    """
    pr = backend.profile
    knees = [i for i, n in enumerate(pr.joint_names) if n.endswith("knee_joint")]
    window = int(round(settle_s / DT))
    out = []
    for h in heights:
        cmd = np.array([0.0, 0.0, 0.0, h])
        res = run_episode(runner, backend, lambda t: cmd, None, hold_s, keep_trace=True)
        reached = float(np.mean(res.trace["h"][-window:])) if res.trace["h"] else float("nan")
        out.append(SquatPoint(h, reached, float(np.mean(backend.read().q[knees])), res.survived))
    return out
