"""Robot backends behind one seam: the control loop never asks which one it drives.

A backend is registered by name in `BACKENDS`; `homie-robot --sim` picks "sim". A new
backend (the real G1 through its SDK, another simulator) is one module and one row.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from homie_common.profiles import RobotProfile
from homie_robot.g1dds.config import DdsConfig


@dataclass
class BackendReading:
    """Proprioception in the profile's joint order."""

    q: np.ndarray
    dq: np.ndarray
    imu_quat: np.ndarray  # wxyz, pelvis
    imu_gyro: np.ndarray  # rad/s, pelvis frame
    base_height: float  # m, pelvis above the floor
    sim_time: float
    pelvis_above_feet: float = 0.0  # m, pelvis above the mean of the profile's foot bodies
    base_lin_vel: np.ndarray | None = None  # m/s, world frame, where the backend knows it
    watchdog: str = ""  # a backend's own stop: "hold" or "damping" when the robot's state stopped coming


class RobotBackend(Protocol):
    profile: RobotProfile

    def set_targets(self, q_target: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> None:
        """PD targets and gains for every joint, applied at the backend's own PD rate."""

    def step(self, dt: float) -> None:
        """Advance one control period (a simulator integrates; hardware just sends).

        A backend that can take new targets within a period (the simulator, before each
        physics step) also has `substeps(dt)` and takes `step(dt, between)`: `between()`
        returns (joint indices, targets) to write before each step after the first."""

    def read(self) -> BackendReading: ...

    def close(self) -> None: ...


@dataclass
class BackendOptions:
    harness: bool = True  # sim only
    physics_hz: float | None = None  # sim only: physics steps per second (None: the model's own)
    dds: DdsConfig = field(default_factory=DdsConfig)  # the real robot: DDS domain, interface, state watchdog


def _make_sim(profile: RobotProfile, opts: BackendOptions) -> RobotBackend:
    from homie_robot.backends.mujoco_sim import MujocoBackend

    return MujocoBackend(profile, harness=opts.harness, physics_hz=opts.physics_hz)


def _make_unitree(profile: RobotProfile, opts: BackendOptions) -> RobotBackend:
    from homie_robot.backends.unitree_g1 import UnitreeG1Backend
    from homie_robot.g1dds.transport import DdsNode

    return UnitreeG1Backend(profile, DdsNode(opts.dds.domain, opts.dds.interface), opts.dds)


def _make_kinematic(profile: RobotProfile, opts: BackendOptions) -> RobotBackend:
    from homie_robot.backends.kinematic import KinematicBackend

    return KinematicBackend(profile)


BACKENDS: dict[str, Callable[[RobotProfile, BackendOptions], RobotBackend]] = {
    "sim": _make_sim,
    "unitree": _make_unitree,
    "kinematic": _make_kinematic,  # no physics: network scale tests (bench/bench_fleet_scale.py)
}


def make_backend(name: str, profile: RobotProfile, opts: BackendOptions) -> RobotBackend:
    try:
        factory = BACKENDS[name]
    except KeyError:
        raise ValueError(f"unknown robot backend {name!r} (available: {', '.join(BACKENDS)})") from None
    return factory(profile, opts)
