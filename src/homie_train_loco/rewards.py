"""Reward terms (the paper's table), each a function of one batched step, unscaled.

`total` weights them by the config's scales times dt. Terms are pure functions of
`StepData` so tests can probe one term with hand-made states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import RewardConfig

DT = 0.02


@dataclass
class StepData:
    command: np.ndarray  # [N, 4] vx, vy, yaw rate, height
    lin_vel: np.ndarray  # [N, 3] base velocity in the heading (yaw-only) frame
    ang_vel: np.ndarray  # [N, 3] base angular velocity, body frame
    yaw_rate: np.ndarray  # [N] about world z
    gravity: np.ndarray  # [N, 3] projected gravity
    height: np.ndarray  # [N] pelvis above the feet + offset (what the height command means)
    q: np.ndarray  # [N, J] all body joints
    dq: np.ndarray
    dq_prev: np.ndarray
    q_default: np.ndarray  # [J]
    q_lower: np.ndarray  # [J] soft limits
    q_upper: np.ndarray
    knee_idx: np.ndarray  # knees, into J
    knee_range: tuple[np.ndarray, np.ndarray]  # hard limits of the knees
    hip_idx: np.ndarray  # hip roll and yaw
    ankle_idx: np.ndarray  # ankle roll
    torque: np.ndarray  # [N, J] what the motors give (clipped at their effort)
    torque_demand: np.ndarray  # [N, J] what the PD asked for
    effort: np.ndarray  # [J] motor torque limits
    leg_idx: np.ndarray  # the policy's action joints, into J
    q_target: np.ndarray  # [N, J] PD targets
    action_low: np.ndarray  # [A] or [N, A] raw actions whose leg targets reach the joint range's ends
    action_high: np.ndarray
    sole_corners: np.ndarray  # [N, 2, 4, 3] world corners of each sole
    base_lin_vel: np.ndarray  # [N, 3] body frame
    action: np.ndarray  # [N, A]
    action_prev: np.ndarray
    action_prev2: np.ndarray
    foot_pos: np.ndarray  # [N, 2, 3] world
    foot_vel: np.ndarray  # [N, 2, 3] world
    foot_force: np.ndarray  # [N, 2, 3] world
    contact: np.ndarray  # [N, 2] bool
    first_contact: np.ndarray  # [N, 2] bool
    air_time: np.ndarray  # [N, 2] s in the air before this first contact
    feet_lateral: np.ndarray  # [N] |y_left - y_right| in the heading frame
    knees_lateral: np.ndarray  # [N]
    gait_phase: np.ndarray | None = None  # [N] in [0, 1), the observation's gait clock; None: the profile has none


def knee_term(height: np.ndarray, height_cmd: np.ndarray, q_knee: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """|(h - h_cmd)(q̂_knee - 1/2)| summed over knees, q̂ the knee normalised over its range.

    With a negative scale it pulls the knees toward mid-range in proportion to the height
    error: standing too high with straight knees pays for bending them, squatting too low
    with deep knees pays for straightening them.
    """
    q_hat = (q_knee - lo) / (hi - lo)
    return np.abs((height - height_cmd)[:, None] * (q_hat - 0.5)).sum(axis=1)


def gait_contact(phase: np.ndarray | None, contact: np.ndarray, stance: float) -> np.ndarray:
    """Feet (0, 1 or 2) whose contact keeps to the clock: the left foot on the ground in the
    first `stance` of the period and in the air after, the right half a period later."""
    if phase is None:
        return np.zeros(len(contact))
    legs = np.stack([phase, np.mod(phase + 0.5, 1.0)], axis=1)
    return ((legs < stance) == contact).sum(axis=1)


def terms(s: StepData, cfg: RewardConfig) -> dict[str, np.ndarray]:
    sig = cfg.sigma
    cmd = s.command
    moving = np.linalg.norm(cmd[:, :3], axis=1) > 0.05
    dist_pen = lambda d: np.minimum(d - cfg.min_feet_distance, 0.0) + np.minimum(cfg.max_feet_distance - d, 0.0)
    foot_h = s.foot_pos[:, :, 2] - cfg.foot_rest_height
    foot_speed = np.linalg.norm(s.foot_vel[:, :, :2], axis=2)
    f_xy = np.linalg.norm(s.foot_force[:, :, :2], axis=2)
    f_z = np.abs(s.foot_force[:, :, 2])
    speed2 = np.square(s.base_lin_vel).sum(axis=1) + 0.2 * np.square(s.ang_vel).sum(axis=1)
    left, right = s.sole_corners[:, 0, :, :2], s.sole_corners[:, 1, :, :2]
    over_demand = np.maximum(np.abs(s.torque_demand) - s.effort, 0.0)
    out = {
        "track_vx": np.exp(-np.square(cmd[:, 0] - s.lin_vel[:, 0]) / sig),
        "track_vy": np.exp(-np.square(cmd[:, 1] - s.lin_vel[:, 1]) / sig),
        "track_yaw": np.exp(-np.square(cmd[:, 2] - s.yaw_rate) / sig),
        "track_height": np.exp(-4.0 * np.abs(cmd[:, 3] - s.height)),
        "knee": knee_term(s.height, cmd[:, 3], s.q[:, s.knee_idx], *s.knee_range),
        "orientation": np.square(s.gravity[:, :2]).sum(axis=1),
        "lin_vel_z": np.square(s.lin_vel[:, 2]),
        "ang_vel_xy": np.square(s.ang_vel[:, :2]).sum(axis=1),
        "action_rate": np.square(s.action - s.action_prev).sum(axis=1),
        "smoothness": np.square(s.action - 2 * s.action_prev + s.action_prev2).sum(axis=1),
        "dof_acc": np.square((s.dq - s.dq_prev) / DT).sum(axis=1),
        "dof_pos_limits": (np.maximum(s.q_lower - s.q, 0) + np.maximum(s.q - s.q_upper, 0)).sum(axis=1),
        "hip_deviation": np.square(s.q[:, s.hip_idx] - s.q_default[s.hip_idx]).sum(axis=1),
        "ankle_deviation": np.square(s.q[:, s.ankle_idx] - s.q_default[s.ankle_idx]).sum(axis=1),
        "torques": np.square(s.torque).sum(axis=1),
        "dof_vel": np.square(s.dq).sum(axis=1),
        "feet_air_time": ((s.air_time - 0.5) * s.first_contact).sum(axis=1) * moving,
        "no_fly": (s.contact.sum(axis=1) == 1) * moving,
        "feet_clearance": (np.square(cfg.clearance_target - foot_h) * foot_speed * ~s.contact).sum(axis=1) * moving,
        "feet_distance": dist_pen(s.feet_lateral),
        "knee_distance": dist_pen(s.knees_lateral),
        "feet_slip": (foot_speed * s.contact).sum(axis=1),
        "stumble": (f_xy > 3.0 * np.abs(s.foot_force[:, :, 2])).any(axis=1) & s.contact.any(axis=1),
        "stand_still": (~s.contact).sum(axis=1) * ~moving,
        "feet_ground_parallel": np.var(s.sole_corners[..., 2], axis=2).sum(axis=1),  # soles flat
        "feet_parallel": np.var(np.linalg.norm(left - right, axis=2), axis=1),  # soles side by side
        "joint_power": (np.abs(s.torque) * np.abs(s.dq)).sum(axis=1) / np.maximum(speed2, cfg.power_speed_floor),
        "torque_limits": over_demand[:, s.leg_idx].sum(axis=1) if cfg.torque_limits_legs_only else over_demand.sum(axis=1),
        "joint_tracking": np.square(s.q - s.q_target).sum(axis=1),
        "feet_contact_force": np.maximum(f_z - cfg.max_contact_force, 0.0).sum(axis=1),
        "contact_momentum": np.abs(s.foot_vel[:, :, 2] * f_z).sum(axis=1),
        "action_vanish": (np.maximum(s.action - s.action_high, 0.0) + np.maximum(s.action_low - s.action, 0.0)).sum(axis=1),
        "gait_contact": gait_contact(s.gait_phase, s.contact, cfg.gait_stance) * moving,
    }
    if not cfg.knee_enabled:
        out.pop("knee")
    return {k: v.astype(np.float64) for k, v in out.items()}


def total(t: dict[str, np.ndarray], cfg: RewardConfig) -> np.ndarray:
    r = sum(cfg.scales[k] * DT * v for k, v in t.items())
    return np.maximum(r, 0.0) if cfg.only_positive else r


def with_termination(reward: np.ndarray, fell: np.ndarray, cfg: RewardConfig) -> np.ndarray:
    """The step's reward plus `cfg.termination` where the robot fell.

    Why after the clip: with only positive steps, a fall costs the episode only the rewards
    it no longer earns (about 5 at our return rate and γ 0.99); a penalty makes it cost more
    than that, which the clip would otherwise swallow.
    """
    return reward + cfg.termination * fell.astype(reward.dtype)
