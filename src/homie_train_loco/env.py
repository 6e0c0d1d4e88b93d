"""N G1s stepped together: `mujoco.rollout` runs the physics on all cores, numpy the rest.

One `step` is one 50 Hz policy step: leg targets from the actions, upper-body targets from
the curriculum, `decimation` physics steps with the PD in MuJoCo's position actuators, then
observations, rewards, terminations and resets for the whole batch. All state lives in
arrays (`state_dict`) so a checkpoint resumes the exact same episodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from homie_robot.loco.observation import build_frame, gait_phase, projected_gravity
from homie_robot.loco.profile import PolicyProfile, load_policy_profile
from mujoco import rollout

from homie_common.profiles import RobotProfile, load_profile

from . import rewards as R
from .commands import sample_commands
from .config import TrainConfig, cpu_threads
from .crouch import build_table, lowest_sole_point, pitch_quat, sole_pitch
from .curriculum import UpperBodyCurriculum
from .sim import ModelPool, body_joints, build_model, layout, soles_world


def quat_rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """World vectors v [N, 3] into the frames of unit quaternions q [N, 4] (w, x, y, z)."""
    w, u = q[:, :1], q[:, 1:]
    return v * (2.0 * w * w - 1.0) - np.cross(u, v) * w * 2.0 + u * (u * v).sum(axis=1, keepdims=True) * 2.0


def yaw_of(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


@dataclass
class StepResult:
    obs: np.ndarray  # [N, history * frame] actor input (noisy), after resets
    critic_obs: np.ndarray  # [N, frame + 3] clean frame + body velocity, after resets
    reward: np.ndarray  # [N]
    done: np.ndarray  # [N] bool, episode ended (fall or time-out)
    timeout: np.ndarray  # [N] bool, ended by time
    lin_vel: np.ndarray  # [N, 3] body-frame velocity after the step (estimator target)
    next_frame: np.ndarray  # [N, frame] clean frame after the step, before resets (HIM's target input)
    terms: dict[str, np.ndarray]


STATE_KEYS = ("phys", "model_idx", "hist", "command", "action", "action_prev", "action_prev2", "dq_prev", "t",
              "air_time", "ep_return", "ep_len", "ref_height")


class VecEnv:
    def __init__(self, cfg: TrainConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self.robot: RobotProfile = load_profile(cfg.sim.robot_profile)
        self.policy: PolicyProfile = load_policy_profile(cfg.sim.policy_profile)
        self.model = build_model(cfg.sim)
        self.lay = lay = layout(self.model, self.robot, self.policy)
        p, rb = self.policy, self.robot
        names = body_joints(rb)
        ridx = np.array([rb.joint_names.index(n) for n in names])
        self.q_default = p.defaults(names)
        for i in lay.upper_idx:  # upper body: the robot profile's default
            self.q_default[i] = rb.default_pose[ridx[i]]
        self.lower, self.upper = rb.lower[ridx], rb.upper[ridx]
        mid, half = (self.lower + self.upper) / 2, (self.upper - self.lower) / 2
        soft = cfg.rewards.soft_dof_limit
        self.soft_lower, self.soft_upper = mid - soft * half, mid + soft * half
        self.effort = np.array([rb.joints[i].effort for i in ridx])
        self.kp, self.kd = rb.kp[ridx].copy(), rb.kd[ridx].copy()
        self.kp[lay.leg_idx], self.kd[lay.leg_idx] = p.kp, p.kd
        self.pool = ModelPool(self.model, lay, self.kp, self.kd, cfg.randomization, rng)
        threads = cpu_threads(cfg.sim.threads)
        self.datas = [mujoco.MjData(self.model) for _ in range(threads)]
        self.runner = rollout.Rollout(nthread=threads)
        self.n = n = cfg.env.num_envs
        self.max_steps = int(round(cfg.env.episode_s / R.DT))
        self.cmd_every = int(round(cfg.env.command_every_s / R.DT))
        self.push_every = int(round(cfg.randomization.push_every_s / R.DT))
        self.curriculum = UpperBodyCurriculum(cfg.curriculum, self.q_default[lay.upper_idx], self.lower[lay.upper_idx],
                                              self.upper[lay.upper_idx], n, int(round(cfg.curriculum.every_s / R.DT)))
        self.q0_obs = self.q_default[lay.obs_idx]
        self.leg_default = self.q_default[lay.leg_idx]
        # raw actions whose leg targets stay inside the joints' range (the "action vanish" term)
        self.action_low = (self.lower[lay.leg_idx] - self.leg_default) / self.policy.action_scale
        self.action_high = (self.upper[lay.leg_idx] - self.leg_default) / self.policy.action_scale
        self.knee_idx = np.array([names.index(k) for k in ("left_knee_joint", "right_knee_joint")])
        self.hip_idx = np.array([names.index(k) for k in names if "hip_roll" in k or "hip_yaw" in k])
        self.ankle_idx = np.array([names.index(k) for k in names if "ankle_roll" in k])
        fs = p.frame_size
        nj, na = len(p.joints), len(p.actions)
        noise = np.zeros(fs)
        rc = cfg.randomization
        if rc.enabled:
            noise[4:7], noise[7:10] = rc.noise_ang_vel, rc.noise_gravity
            noise[10:10 + nj], noise[10 + nj:10 + 2 * nj] = rc.noise_dof_pos, rc.noise_dof_vel
        self.noise = noise
        self.frame_size, self.n_act = fs, na
        self.obs_size = p.history * fs
        self.critic_size = fs + 3
        nq, nv = self.model.nq, self.model.nv
        self.nq, self.nv = nq, nv
        self.phys = np.zeros((n, lay.nstate))
        self.model_idx = np.zeros(n, dtype=np.int64)
        self.hist = np.zeros((n, p.history, fs), dtype=np.float32)
        self.command = np.zeros((n, 4))
        self.action = np.zeros((n, na))
        self.action_prev = np.zeros((n, na))
        self.action_prev2 = np.zeros((n, na))
        self.dq_prev = np.zeros((n, len(names)))
        self.t = np.zeros(n, dtype=np.int64)
        self.air_time = np.zeros((n, 2))
        self.ep_return = np.zeros(n)
        self.ep_len = np.zeros(n, dtype=np.int64)
        self.reference = p.squat_reference  # None for the paper's profile: targets are default + scale x action
        self.ref_height = np.full(n, self.reference.top if self.reference else 0.0)
        self._home = np.zeros(lay.nstate)
        d = mujoco.MjData(self.model)
        mujoco.mj_resetData(self.model, d)
        mujoco.mj_getState(self.model, d, self._home, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self.ctrl = np.zeros((n, cfg.sim.decimation, self.model.nu))  # held over the physics steps
        self.warm = np.zeros((n, nv))
        self.finished: list[tuple[float, int]] = []  # (return, length) of episodes that ended
        self.models = [self.pool.models[0]] * n  # each env's randomized model, kept current by reset
        self._out_state = np.zeros((n, cfg.sim.decimation, lay.nstate))
        self._out_sens = np.zeros((n, cfg.sim.decimation, self.model.nsensordata))
        self.crouch = build_table(self.model, lay, names, self.q_default, p.height_offset)
        self._fk = mujoco.MjData(self.model)  # scratch for placing crouched starts
        self.reset(np.arange(n))
        self.last_clean = np.zeros((n, fs), dtype=np.float32)
        self._obs_now()

    # -- state -------------------------------------------------------------------------
    def qpos(self) -> np.ndarray:
        return self.phys[:, self.lay.qpos_adr:self.lay.qpos_adr + self.nq]

    def qvel(self) -> np.ndarray:
        return self.phys[:, self.lay.qvel_adr:self.lay.qvel_adr + self.nv]

    def reset(self, envs: np.ndarray) -> None:
        if envs.size == 0:
            return
        rng, ec, lay = self.rng, self.cfg.env, self.lay
        k = envs.size
        self.model_idx[envs] = rng.integers(len(self.pool), size=k)
        for i in envs:
            self.models[i] = self.pool.models[self.model_idx[i]]
        st = np.tile(self._home, (k, 1))
        qpos = st[:, lay.qpos_adr:lay.qpos_adr + self.nq]
        qvel = st[:, lay.qvel_adr:lay.qvel_adr + self.nv]
        nj = len(self.q_default)
        q = self.q_default * rng.uniform(*ec.init_joint_scale, size=(k, nj)) + rng.uniform(
            -ec.init_joint_offset, ec.init_joint_offset, size=(k, nj))
        qpos[:, lay.joint_qadr] = np.clip(q, self.lower, self.upper)
        qpos[:, 0:3] = (0.0, 0.0, 0.80)
        qpos[:, 3:7] = (1.0, 0.0, 0.0, 0.0)
        qvel[:] = 0.0
        qvel[:, 0:6] = rng.uniform(-ec.init_base_vel, ec.init_base_vel, size=(k, 6))
        command = sample_commands(rng, k, ec)
        # no draws without crouched starts: the paper's runs keep their random sequence
        crouched = self._crouch(qpos, qvel, command) if ec.crouch_start_fraction > 0 else np.zeros(0, dtype=int)
        self.phys[envs] = st
        self.command[envs] = command
        if self.reference:  # everyone starts standing, but a crouched start is already down at its command
            self.ref_height[envs] = self.reference.top
            self.ref_height[envs[crouched]] = np.clip(command[crouched, 3], self.reference.heights[-1],
                                                      self.reference.top)
        self.curriculum.reset(envs, rng)
        for a in (self.hist, self.action, self.action_prev, self.action_prev2, self.dq_prev, self.air_time,
                  self.ep_return):
            a[envs] = 0
        self.t[envs] = 0
        self.ep_len[envs] = 0

    def _crouch(self, qpos: np.ndarray, qvel: np.ndarray, command: np.ndarray) -> np.ndarray:
        """Turn a share of the resets into squats that start crouched at their height (crouch.py).

        A share of all starts, not of squat commands: episodes last 20 s, so crouching only
        the third that start squatting put a crouch in about 3 % of the env steps. Returns
        the crouched rows (indices into the arguments).
        """
        ec, rng = self.cfg.env, self.rng
        pick = np.flatnonzero(rng.random(len(command)) < ec.crouch_start_fraction)
        if pick.size == 0:
            return pick
        command[pick] = 0.0
        command[pick, 3] = rng.uniform(*ec.height, size=pick.size)
        q = self.crouch.pose(command[pick, 3])
        q = q + rng.uniform(-ec.crouch_joint_offset, ec.crouch_joint_offset, size=q.shape)
        j = self.crouch.joints
        qpos[np.ix_(pick, self.lay.joint_qadr[j])] = np.clip(q, self.lower[j], self.upper[j])
        qpos[pick, 3:7] = pitch_quat(sole_pitch(qpos[np.ix_(pick, self.lay.joint_qadr[j])]))
        for i in pick:
            qpos[i, 2] = 0.0
            qpos[i, 2] = 0.005 - lowest_sole_point(self.model, self._fk, self.lay, qpos[i])  # 5 mm of drop
        qvel[pick, 0:6] *= ec.crouch_base_vel
        return pick

    def state_dict(self) -> dict:
        s = {k: getattr(self, k).copy() for k in STATE_KEYS}
        c = self.curriculum
        s.update(cur_start=c.start.copy(), cur_goal=c.goal.copy(), cur_phase=c.phase.copy(),
                 cur_ratio=np.array(c.ratio), last_clean=self.last_clean.copy())
        return s

    def load_state_dict(self, s: dict) -> None:
        for k in STATE_KEYS:
            if k in s:  # states from before a key existed keep its fresh value (ref_height: standing)
                getattr(self, k)[...] = s[k]
        self.models = [self.pool.models[i] for i in self.model_idx]
        c = self.curriculum
        c.start[...], c.goal[...], c.phase[...] = s["cur_start"], s["cur_goal"], s["cur_phase"]
        c.ratio = float(np.asarray(s["cur_ratio"]).reshape(-1)[0])
        self.last_clean[...] = s["last_clean"]

    # -- observations --------------------------------------------------------------------
    def _kinematics(self) -> dict[str, np.ndarray]:
        lay = self.lay
        qpos, qvel = self.qpos(), self.qvel()
        quat = qpos[:, 3:7]
        return {
            "quat": quat,
            "q": qpos[:, lay.joint_qadr],
            "dq": qvel[:, lay.joint_vadr],
            "ang_vel": qvel[:, 3:6].copy(),  # the free joint's angular velocity is in the body frame
            "lin_vel_world": qvel[:, 0:3].copy(),
            "gravity": projected_gravity(quat),
            "body_lin_vel": quat_rotate_inverse(quat, qvel[:, 0:3]),
        }

    def _clean_frame(self, k: dict[str, np.ndarray]) -> np.ndarray:
        lay = self.lay
        return build_frame(self.policy, self.command, k["ang_vel"], k["gravity"], k["q"][:, lay.obs_idx] - self.q0_obs,
                           k["dq"][:, lay.obs_idx], self.action, self.t).astype(np.float32)

    def _obs_now(self) -> tuple[np.ndarray, np.ndarray]:
        """Actor history (noise added) and critic input from the current physics state."""
        k = self._kinematics()
        clean = self._clean_frame(k)
        noisy = clean + (self.noise * self.rng.uniform(-1.0, 1.0, size=clean.shape)).astype(np.float32)
        self.hist[:, :-1] = self.hist[:, 1:]
        self.hist[:, -1] = noisy
        self.last_clean = clean
        critic = np.concatenate([clean, k["body_lin_vel"].astype(np.float32)], axis=1)
        return self.hist.reshape(self.n, -1).copy(), critic

    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        """The current inputs without advancing the history (after a reset or a resume)."""
        k = self._kinematics()
        critic = np.concatenate([self.last_clean, k["body_lin_vel"].astype(np.float32)], axis=1)
        return self.hist.reshape(self.n, -1).copy(), critic

    # -- stepping ------------------------------------------------------------------------
    def step(self, actions: np.ndarray) -> StepResult:
        cfg, lay, rng, p = self.cfg, self.lay, self.rng, self.policy
        a = np.clip(actions.astype(np.float64), -p.action_clip, p.action_clip)
        self.action_prev2[:] = self.action_prev
        self.action_prev[:] = self.action
        self.action[:] = a
        target = np.tile(self.q_default, (self.n, 1))
        target[:, lay.leg_idx] = self.leg_default + p.action_scale * a
        action_low, action_high = self.action_low, self.action_high
        if self.reference:  # the runner does the same (reference.py)
            self.ref_height[:] = self.reference.follow(self.ref_height, self.command[:, 3])
            offset = self.reference.offset(self.ref_height)
            target[:, lay.leg_idx] += offset
            action_low, action_high = action_low - offset / p.action_scale, action_high - offset / p.action_scale
        target[:, lay.upper_idx] = self.curriculum.step(rng)
        self.ctrl[:, :, lay.act] = target[:, None, :]
        q_before, dq_before = self.qpos()[:, lay.joint_qadr].copy(), self.qvel()[:, lay.joint_vadr].copy()
        self.dq_prev[:] = dq_before
        rc = cfg.randomization
        if rc.enabled and rc.push_vel > 0:
            push = np.flatnonzero((self.t > 0) & (self.t % self.push_every == 0))
            if push.size:
                self.qvel()[push, 0:2] += rng.uniform(-rc.push_vel, rc.push_vel, size=(push.size, 2))
        # shapes are fixed and checked once here, so the per-call checks and allocations are skipped
        states, sens = self.runner.rollout(self.models, self.datas, self.phys, self.ctrl, nstep=cfg.sim.decimation,
                                           initial_warmstart=self.warm, state=self._out_state,
                                           sensordata=self._out_sens, skip_checks=True)
        self.phys[:] = states[:, -1]
        sd = sens[:, -1]
        self.t += 1
        self.ep_len += 1
        k = self._kinematics()
        demand = self.kp * (target - q_before) - self.kd * dq_before
        torque = np.clip(demand, -self.effort, self.effort)
        foot_pos = sd[:, lay.sens_feet_pos].reshape(self.n, 2, 3)
        knee_pos = sd[:, lay.sens_knee_pos].reshape(self.n, 2, 3)
        foot_vel = sd[:, lay.sens_feet_vel].reshape(self.n, 2, 3)
        corners = soles_world(sd, lay)
        con = sd[:, lay.sens_contact].reshape(self.n, 2, 4)
        contact = con[:, :, 0] > 0
        first = contact & (self.air_time > 0)
        air_before = self.air_time.copy()
        self.air_time = np.where(contact, 0.0, self.air_time + R.DT)
        yaw = yaw_of(k["quat"])
        c, s = np.cos(yaw), np.sin(yaw)
        v = k["lin_vel_world"]
        heading_vel = np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], v[:, 2]], axis=1)

        def lateral(pair: np.ndarray) -> np.ndarray:
            d = pair[:, 0] - pair[:, 1]
            return np.abs(-s * d[:, 0] + c * d[:, 1])

        height = self.qpos()[:, 2] - foot_pos[:, :, 2].mean(axis=1) + p.height_offset
        sdata = R.StepData(
            command=self.command, lin_vel=heading_vel, ang_vel=k["ang_vel"], yaw_rate=-(k["gravity"] * k["ang_vel"]).sum(1),
            gravity=k["gravity"], height=height, q=k["q"], dq=k["dq"], dq_prev=self.dq_prev, q_default=self.q_default,
            q_lower=self.soft_lower, q_upper=self.soft_upper, knee_idx=self.knee_idx,
            knee_range=(self.lower[self.knee_idx], self.upper[self.knee_idx]), hip_idx=self.hip_idx,
            ankle_idx=self.ankle_idx, torque=torque, torque_demand=demand, effort=self.effort, leg_idx=lay.leg_idx,
            q_target=target, action_low=action_low, action_high=action_high, sole_corners=corners,
            base_lin_vel=k["body_lin_vel"], action=self.action, action_prev=self.action_prev,
            action_prev2=self.action_prev2, foot_pos=foot_pos, foot_vel=foot_vel, foot_force=con[:, :, 1:],
            contact=contact, first_contact=first, air_time=air_before, feet_lateral=lateral(foot_pos),
            knees_lateral=lateral(knee_pos), gait_phase=gait_phase(p, self.t) if p.gait_period_s > 0 else None)
        terms = R.terms(sdata, cfg.rewards)
        reward = R.total(terms, cfg.rewards)
        fell = (np.linalg.norm(k["gravity"][:, :2], axis=1) > cfg.env.fall_gravity_xy) | ~np.isfinite(self.phys).all(1)
        reward = R.with_termination(reward, fell, cfg.rewards)
        timeout = (self.t >= self.max_steps) & ~fell  # a fall on the last step is a fall, not a time-out
        done = fell | timeout
        self.ep_return += reward
        lin_vel = np.nan_to_num(k["body_lin_vel"]).astype(np.float32)
        next_frame = np.nan_to_num(self._clean_frame(k))
        # commands change every few seconds, in the same env, between walking and squatting
        resample = np.flatnonzero(~done & (self.t % self.cmd_every == 0))
        if resample.size:
            self.command[resample] = sample_commands(rng, resample.size, cfg.env)
        ended = np.flatnonzero(done)
        for i in ended:
            self.finished.append((float(self.ep_return[i]), int(self.ep_len[i])))
        self.reset(ended)
        obs, critic = self._obs_now()
        return StepResult(obs, critic, reward.astype(np.float32), done, timeout, lin_vel, next_frame, terms)

    def close(self) -> None:
        self.runner.close()
