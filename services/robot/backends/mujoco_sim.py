"""The simulated G1: MuJoCo Menagerie model, PD in MuJoCo's position actuators.

The model's position actuators already compute kp (target - q) - kd dq at every physics
step, so the PD runs at the physics rate (500 Hz) without a Python loop per step; the
control loop only rewrites their gains and targets. The optional elastic band holds the
pelvis up the way unitree_mujoco's harness does, so the legs can hold a pose while no
walking policy runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from homie_common.profiles import RobotProfile
from homie_common.assets import model_path
from homie_robot.backends import BackendReading


@dataclass
class HarnessConfig:
    stiffness: float = 4000.0  # N/m toward the anchor
    damping: float = 400.0  # N s/m
    rot_stiffness: float = 400.0  # N m/rad toward upright
    rot_damping: float = 40.0  # N m s/rad


class MujocoBackend:
    def __init__(self, profile: RobotProfile, *, harness: bool = True, harness_cfg: HarnessConfig | None = None) -> None:
        self.profile = profile
        self.model = mujoco.MjModel.from_xml_path(str(model_path(profile)))
        self.data = mujoco.MjData(self.model)
        m = self.model
        names = profile.joint_names

        def jid(name: str) -> int:
            i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if i < 0:
                raise ValueError(f"model has no joint {name!r} from profile {profile.name}")
            return i

        joint_ids = [jid(n) for n in names]
        self._qadr = np.array([m.jnt_qposadr[j] for j in joint_ids])
        self._vadr = np.array([m.jnt_dofadr[j] for j in joint_ids])
        act_of_joint = {int(m.actuator_trnid[a, 0]): a for a in range(m.nu)}
        try:
            self._act = np.array([act_of_joint[j] for j in joint_ids])
        except KeyError as exc:
            raise ValueError(f"joint {m.joint(int(exc.args[0])).name} has no actuator") from None
        self._pelvis = m.body(profile.pelvis_body).id
        site = m.site(profile.imu_site).id
        gyros = [
            s for s in range(m.nsensor) if m.sensor_type[s] == mujoco.mjtSensor.mjSENS_GYRO and m.sensor_objid[s] == site
        ]
        if not gyros:
            raise ValueError(f"model has no gyro on site {profile.imu_site}")
        self._gyro_adr = int(m.sensor_adr[gyros[0]])
        self._feet = np.array([m.body(b).id for b in profile.foot_bodies], dtype=np.intp)
        self._floating_qadr = int(m.jnt_qposadr[0]) if m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE else None
        self.harness = harness
        self.harness_cfg = harness_cfg or HarnessConfig()
        self.reset()

    def reset(self) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self._qadr] = self.profile.default_pose
        if self._floating_qadr is not None:
            a = self._floating_qadr
            d.qpos[a : a + 3] = (0.0, 0.0, self.profile.standing_pelvis_height + 0.03)
            d.qpos[a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)
        self._anchor = np.array([0.0, 0.0, self.profile.standing_pelvis_height])
        self.set_targets(self.profile.default_pose, self.profile.kp, self.profile.kd)
        mujoco.mj_forward(m, d)

    def set_targets(self, q_target: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> None:
        m, a = self.model, self._act
        m.actuator_gainprm[a, 0] = kp
        m.actuator_biasprm[a, 1] = -kp
        m.actuator_biasprm[a, 2] = -kd
        self.data.ctrl[a] = q_target

    def step(self, dt: float) -> None:
        n = max(1, int(round(dt / self.model.opt.timestep)))
        for _ in range(n):
            if self.harness:
                self._apply_harness()
            mujoco.mj_step(self.model, self.data)

    def _apply_harness(self) -> None:
        d, c, b = self.data, self.harness_cfg, self._pelvis
        pos = d.xpos[b]
        # cvel is [angular, linear] at the subtree CoM; qvel of the free joint is simpler:
        a = self._floating_qadr
        if a is None:
            return
        lin = d.qvel[0:3]
        ang_local = d.qvel[3:6]
        rot = d.xmat[b].reshape(3, 3)
        err = np.zeros(3)
        mujoco.mju_quat2Vel(err, d.qpos[a + 3 : a + 7], 1.0)  # local rotation vector from upright
        force = c.stiffness * (self._anchor - pos) - c.damping * lin
        torque_local = -c.rot_stiffness * err - c.rot_damping * ang_local
        d.xfrc_applied[b, 0:3] = force
        d.xfrc_applied[b, 3:6] = rot @ torque_local

    def read(self) -> BackendReading:
        d = self.data
        a = self._floating_qadr
        quat = d.qpos[a + 3 : a + 7].copy() if a is not None else np.array([1.0, 0, 0, 0])
        pelvis_z = float(d.xpos[self._pelvis][2])
        feet_z = float(d.xpos[self._feet, 2].mean()) if self._feet.size else 0.0
        return BackendReading(
            q=d.qpos[self._qadr].copy(),
            dq=d.qvel[self._vadr].copy(),
            imu_quat=quat,
            imu_gyro=d.sensordata[self._gyro_adr : self._gyro_adr + 3].copy(),
            base_height=pelvis_z,
            sim_time=float(d.time),
            pelvis_above_feet=pelvis_z - feet_z,
            base_lin_vel=d.qvel[0:3].copy() if a is not None else None,
        )

    def qpos(self) -> np.ndarray:
        """The full MuJoCo state vector, for renderers in other processes."""
        return self.data.qpos.copy()

    def close(self) -> None:
        pass
