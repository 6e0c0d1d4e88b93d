"""Play cockpit scripts straight into a simulated shared world: no Zenoh, no services.

A script author (or a test) wants to know whether a handover script really moves the
apple from one hand to the other before two operators, two cockpits and a robot process
are started. `rehearse` feeds each robot's script through the same target shaping the
robot service applies (joint limits, then the slew limits) into one `SharedWorld` and
steps it at the control rate, as fast as the CPU allows. Without `legs` the locomotion
commands are ignored and the robots stand in the harness, as `homie-robot --sim --policy
none` has them; with a π_loco runner per robot (a task scene, no harness) its legs walk and
squat on the frames' loco commands, as the robot service's controller has them.

Anything with `read(t) -> TeleopFrame | None` can drive: a script, or the task expert.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from homie_drive.frame import TeleopFrame
from homie_robot.backends.shared_world import SharedWorld
from homie_robot.loco.runner import LocoRunner
from homie_robot.config import RobotServiceConfig
from homie_robot.targets import TargetShaper


@dataclass
class Rehearsal:
    """What happened: time stamps, each tracked body's world position and the world's qpos at them."""

    times: list[float] = field(default_factory=list)
    bodies: dict[str, list[np.ndarray]] = field(default_factory=dict)
    qpos: list[np.ndarray] = field(default_factory=list)

    def position(self, body: str, t: float) -> np.ndarray:
        """The body's position at the first recorded time >= t (the last one past the end)."""
        i = min(int(np.searchsorted(self.times, t - 1e-9)), len(self.times) - 1)
        return self.bodies[body][i]


class Reads(Protocol):
    def read(self, t: float) -> TeleopFrame | None: ...


def rehearse(world: SharedWorld, scripts: Mapping[str, Reads], seconds: float, *,
             start_s: Mapping[str, float] | None = None, track: tuple[str, ...] = (),
             control_hz: float = 50.0, record_every_s: float = 0.1,
             cfg: RobotServiceConfig | None = None, legs: Mapping[str, LocoRunner] | None = None) -> Rehearsal:
    """Run `seconds` of the world with each robot following its script.

    `start_s[robot]` delays that robot's script (two operators never start at the same
    instant); a robot without a script holds its default pose. `track` names bodies whose
    world positions are recorded every `record_every_s`.
    """
    unknown = set(scripts) - set(world.robots)
    if unknown:
        raise ValueError(f"scripts for robots not in the world: {', '.join(sorted(unknown))}")
    cfg = cfg or RobotServiceConfig()
    profile = world.profile
    shapers = {r: TargetShaper(profile, cfg.upper_body_max_vel, cfg.hand_max_vel) for r in world.robots}
    start_s, legs = dict(start_s or {}), dict(legs or {})
    loco = {r: np.array([0.0, 0.0, 0.0, profile.loco.default_height]) for r in world.robots}
    dt = 1.0 / control_hz
    body_ids = {name: world.model.body(name).id for name in track}
    out = Rehearsal(bodies={name: [] for name in track})
    ticks, every = round(seconds * control_hz), max(1, round(record_every_s * control_hz))
    for k in range(ticks + 1):
        t = k * dt
        if k % every == 0:
            out.times.append(t)
            out.qpos.append(world.data.qpos.copy())
            for name, i in body_ids.items():
                out.bodies[name].append(world.data.xpos[i].copy())
        if k == ticks:
            break
        for robot, shaper in shapers.items():
            script = scripts.get(robot)
            frame = script.read(max(0.0, t - start_s.get(robot, 0.0))) if script is not None else None
            if frame is not None:
                if frame.arms is not None:
                    shaper.set_desired(profile.arm_idx, frame.arms)
                if frame.hands is not None:
                    shaper.set_desired(profile.hand_idx, frame.hands)
                if frame.waist_yaw is not None:
                    shaper.set_desired(profile.waist_yaw_idx, frame.waist_yaw)
                if frame.loco is not None:
                    loco[robot][:] = frame.loco
            targets, kp, kd = shaper.step(dt), profile.kp, profile.kd
            if robot in legs:
                cmd = legs[robot].step(world.read(robot), loco[robot])
                targets, kp, kd = targets.copy(), kp.copy(), kd.copy()
                targets[cmd.idx], kp[cmd.idx], kd[cmd.idx] = cmd.q, cmd.kp, cmd.kd
            world.set_targets(robot, targets, kp, kd)
        world.step_all(dt)
    return out


def held_by(world: SharedWorld, prop: str, robot: str, side: str, min_height: float = 0.8) -> bool:
    """`prop` is off the floor and touches that robot's hand (fingers, palm) and nothing else."""
    touching = world.touching(prop)
    hand = {n for n in touching if n.startswith(f"{robot}/{side}_hand_") or n == f"{robot}/{side}_wrist_yaw_link"}
    return bool(hand) and hand == touching and world.data.body(prop).xpos[2] > min_height
