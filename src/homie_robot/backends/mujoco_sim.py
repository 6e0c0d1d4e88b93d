"""The simulated G1: MuJoCo Menagerie model, PD in MuJoCo's position actuators.

The model's position actuators already compute kp (target - q) - kd dq at every physics
step, so the PD runs at the physics rate (500 Hz) without a Python loop per step; the
control loop only rewrites their gains and targets. The optional elastic band holds the
pelvis up the way unitree_mujoco's harness does, so the legs can hold a pose while no
walking policy runs.

`RobotBinding` is one robot inside a compiled model, found by name with its prefix: the
single-robot `MujocoBackend` holds one, a shared world (`shared_world.py`) one per robot.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from homie_sim.assets import load_model
from homie_common.profiles import RobotProfile
from homie_sim.scene import Placement, yaw_quat
from homie_robot.backends import BackendReading


@dataclass
class HarnessConfig:
    stiffness: float = 4000.0  # N/m toward the anchor
    damping: float = 400.0  # N s/m
    rot_stiffness: float = 400.0  # N m/rad toward upright
    rot_damping: float = 40.0  # N m s/rad


class RobotBinding:
    """Addresses of one robot's joints, actuators and sensors in `model`, and what it does with them."""

    def __init__(self, model: mujoco.MjModel, profile: RobotProfile, prefix: str = "",
                 placement: Placement = Placement(0.0, 0.0, 0.0)) -> None:
        self.profile, self.prefix, self.placement = profile, prefix, placement
        m = model

        def jid(name: str) -> int:
            i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, prefix + name)
            if i < 0:
                raise ValueError(f"model has no joint {prefix + name!r} from profile {profile.name}")
            return i

        joint_ids = [jid(n) for n in profile.joint_names]
        self.qadr = np.array([m.jnt_qposadr[j] for j in joint_ids])
        self.vadr = np.array([m.jnt_dofadr[j] for j in joint_ids])
        act_of_joint = {int(m.actuator_trnid[a, 0]): a for a in range(m.nu)}
        try:
            self.act = np.array([act_of_joint[j] for j in joint_ids])
        except KeyError as exc:
            raise ValueError(f"joint {m.joint(int(exc.args[0])).name} has no actuator") from None
        # The Menagerie's position actuators clip their target to the joint's range; the G1's
        # motors take any target (HOMIE's deploy sends default + 0.25 a as it is) and the joint
        # stop holds the limb while the PD pushes on, up to the torque limit. A walking policy
        # that leans on that (trained so, in legged_gym and in homie-train-loco) fell about 3x
        # as often with the clip: 4 200 in eval-loco, 92 -> 97 % (seed 1), 89 -> 96 % (seed 7).
        m.actuator_ctrllimited[self.act] = 0
        self.pelvis = m.body(prefix + profile.pelvis_body).id
        site = m.site(prefix + profile.imu_site).id
        gyros = [
            s for s in range(m.nsensor) if m.sensor_type[s] == mujoco.mjtSensor.mjSENS_GYRO and m.sensor_objid[s] == site
        ]
        if not gyros:
            raise ValueError(f"model has no gyro on site {prefix + profile.imu_site}")
        self.gyro_adr = int(m.sensor_adr[gyros[0]])
        self.feet = np.array([m.body(prefix + b).id for b in profile.foot_bodies], dtype=np.intp)
        j = int(m.body_jntadr[self.pelvis])
        free = j >= 0 and m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
        self.free_qadr = int(m.jnt_qposadr[j]) if free else None
        self.free_vadr = int(m.jnt_dofadr[j]) if free else None
        self.home_quat = np.array(yaw_quat(placement.yaw))
        self.anchor = np.array([placement.x, placement.y, profile.standing_pelvis_height])
        # A stand-up (`stand_up`): physics steps left of the harness holding the robot where it
        # was stood up, whether or not the always-on harness is in use.
        self.lift_steps = 0
        self.lifted = False  # the harness's force of a stand-up is in xfrc_applied
        self.lift_anchor, self.lift_quat = self.anchor.copy(), self.home_quat.copy()

    def place(self, data: mujoco.MjData) -> None:
        """Default pose, standing just above the floor at the placement, at rest."""
        data.qpos[self.qadr] = self.profile.default_pose
        data.qvel[self.vadr] = 0.0
        if self.free_qadr is not None:
            a, v, p = self.free_qadr, self.free_vadr, self.placement
            data.qpos[a:a + 3] = (p.x, p.y, self.profile.standing_pelvis_height + 0.03)
            data.qpos[a + 3:a + 7] = self.home_quat
            data.qvel[v:v + 6] = 0.0

    def stand_up(self, data: mujoco.MjData, lift_steps: int, where: str = "here") -> None:
        """Back on its feet in the default pose, at rest, held by the harness for `lift_steps`
        physics steps: where it lay, facing where it faced ("here"), or at its placement."""
        a = self.free_qadr
        if a is None or where == "placement":
            self.place(data)
            self.lift_anchor, self.lift_quat = self.anchor.copy(), self.home_quat.copy()
        else:
            w, x, y, z = data.qpos[a + 3:a + 7]
            heading = float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
            self.lift_anchor = np.array([data.qpos[a], data.qpos[a + 1], self.profile.standing_pelvis_height])
            self.lift_quat = np.array(yaw_quat(heading))
            data.qpos[self.qadr] = self.profile.default_pose
            data.qvel[self.vadr] = 0.0
            data.qpos[a:a + 3] = self.lift_anchor + (0.0, 0.0, 0.03)
            data.qpos[a + 3:a + 7] = self.lift_quat
            data.qvel[self.free_vadr:self.free_vadr + 6] = 0.0
        self.lift_steps = lift_steps

    def set_ctrl(self, data: mujoco.MjData, idx: np.ndarray, q_target: np.ndarray) -> None:
        """New PD targets for some joints, gains unchanged: what a substep hook writes."""
        data.ctrl[self.act[idx]] = q_target

    def set_targets(self, model: mujoco.MjModel, data: mujoco.MjData, q_target: np.ndarray, kp: np.ndarray,
                    kd: np.ndarray) -> None:
        a = self.act
        model.actuator_gainprm[a, 0] = kp
        model.actuator_biasprm[a, 1] = -kp
        model.actuator_biasprm[a, 2] = -kd
        data.ctrl[a] = q_target

    def apply_harness(self, data: mujoco.MjData, c: HarnessConfig, always: bool = True) -> None:
        """The harness's force and torque for the next physics step: always (`always`), or
        while a stand-up still holds the robot; the step after that ends, none."""
        a, v, b = self.free_qadr, self.free_vadr, self.pelvis
        if a is None:
            return
        lifting = self.lift_steps > 0
        if lifting:
            self.lift_steps -= 1
        elif not always:
            if self.lifted:  # the stand-up is over: its force goes, nothing else's
                data.xfrc_applied[b] = 0.0
            self.lifted = False
            return
        self.lifted = lifting
        anchor, upright = (self.lift_anchor, self.lift_quat) if lifting else (self.anchor, self.home_quat)
        rel, inv = np.zeros(4), np.zeros(4)
        mujoco.mju_negQuat(inv, upright)
        mujoco.mju_mulQuat(rel, inv, data.qpos[a + 3:a + 7])
        err = np.zeros(3)
        mujoco.mju_quat2Vel(err, rel, 1.0)  # rotation vector away from standing upright at the placement
        rot = data.xmat[b].reshape(3, 3)
        force = c.stiffness * (anchor - data.xpos[b]) - c.damping * data.qvel[v:v + 3]
        torque_local = -c.rot_stiffness * err - c.rot_damping * data.qvel[v + 3:v + 6]  # free joint: body frame
        data.xfrc_applied[b, 0:3] = force
        data.xfrc_applied[b, 3:6] = rot @ torque_local

    def read(self, data: mujoco.MjData) -> BackendReading:
        d, a = data, self.free_qadr
        quat = d.qpos[a + 3:a + 7].copy() if a is not None else np.array([1.0, 0, 0, 0])
        pelvis_z = float(d.xpos[self.pelvis][2])
        feet_z = float(d.xpos[self.feet, 2].mean()) if self.feet.size else 0.0
        return BackendReading(
            q=d.qpos[self.qadr].copy(),
            dq=d.qvel[self.vadr].copy(),
            imu_quat=quat,
            imu_gyro=d.sensordata[self.gyro_adr:self.gyro_adr + 3].copy(),
            base_height=pelvis_z,
            sim_time=float(d.time),
            pelvis_above_feet=pelvis_z - feet_z,
            base_lin_vel=d.qvel[self.free_vadr:self.free_vadr + 3].copy() if a is not None else None,
        )


# Called before every physics step of a control period but the first: (joint indices, PD
# targets) to write now, or None. The control loop applies arm and hand targets at the
# physics rate (500 Hz) with it, not only once per 50 Hz tick.
SubstepHook = Callable[[], "tuple[np.ndarray, np.ndarray] | None"]


def set_physics_rate(model: mujoco.MjModel, physics_hz: float | None) -> None:
    """Step the model `physics_hz` times a second (None: as its file says)."""
    if physics_hz is not None:
        if not physics_hz > 0:
            raise ValueError(f"physics rate must be positive, got {physics_hz}")
        model.opt.timestep = 1.0 / physics_hz


def substeps(model: mujoco.MjModel, dt: float) -> int:
    return max(1, int(round(dt / model.opt.timestep)))


def advance(model: mujoco.MjModel, data: mujoco.MjData, robots: list[RobotBinding], dt: float,
            harness: HarnessConfig, always: bool, hooks: list[SubstepHook | None] | None = None) -> None:
    """`dt` of physics, each robot's harness re-applied before every step: always (`always`),
    else only while a stand-up holds that robot; each robot's hook (if any) between steps."""
    for i in range(substeps(model, dt)):
        if i and hooks:
            for r, hook in zip(robots, hooks):
                new = hook() if hook is not None else None
                if new is not None:
                    r.set_ctrl(data, *new)
        for r in robots:
            if always or r.lift_steps or r.lifted:
                r.apply_harness(data, harness, always)
        mujoco.mj_step(model, data)


class MujocoBackend:
    """One G1 alone on the floor (the profile's scene file)."""

    def __init__(self, profile: RobotProfile, *, harness: bool = True, harness_cfg: HarnessConfig | None = None,
                 physics_hz: float | None = None) -> None:
        """`physics_hz`: physics steps per second (None: the model's own timestep)."""
        self.profile = profile
        self.model = load_model(profile)
        set_physics_rate(self.model, physics_hz)
        self.data = mujoco.MjData(self.model)
        self.robot = RobotBinding(self.model, profile)
        self.harness = harness
        self.harness_cfg = harness_cfg or HarnessConfig()
        self.sim_world = None  # the profile's own scene: renderers need no other description
        self.reset()

    def reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.robot.place(self.data)
        self.set_targets(self.profile.default_pose, self.profile.kp, self.profile.kd)
        mujoco.mj_forward(self.model, self.data)

    def set_targets(self, q_target: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> None:
        self.robot.set_targets(self.model, self.data, q_target, kp, kd)

    def substeps(self, dt: float) -> int:
        return substeps(self.model, dt)

    def step(self, dt: float, between: SubstepHook | None = None) -> None:
        advance(self.model, self.data, [self.robot], dt, self.harness_cfg, self.harness, [between])

    def stand_up(self, lift_s: float) -> None:
        """Up on its feet where it lay (at its placement when the harness is always on), the
        harness holding it for `lift_s` of simulated time, then whatever holds it now."""
        self.robot.stand_up(self.data, int(round(lift_s / self.model.opt.timestep)),
                            "placement" if self.harness else "here")
        mujoco.mj_forward(self.model, self.data)

    def read(self) -> BackendReading:
        return self.robot.read(self.data)

    def qpos(self) -> np.ndarray:
        """The full MuJoCo state vector, for renderers in other processes."""
        return self.data.qpos.copy()

    def close(self) -> None:
        pass
