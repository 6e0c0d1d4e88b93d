"""`homie-robot --sim --dds`: the MuJoCo G1 as a G1 on DDS, for any program that drives one.

It does what the robot's motor side does: every 2 ms of physics it reads the newest
`rt/lowcmd` (and each hand's `rt/dex3/<side>/cmd`), checks the command's CRC, runs each
motor's PD, tau = tau_ff + kp (q_des - q) + kd (dq_des - dq), and publishes `rt/lowstate`
(and each hand's state). A command whose CRC is wrong is counted and ignored; a motor whose
mode byte does not say enabled gets no torque. The ankles are always in pitch/roll form
(the model's own joints), whatever `mode_pr` asks; it is echoed.

No homie service runs here: no Zenoh, no lease, no π_loco. That is the program on the
other end of the wire (`homie-robot --backend unitree`, Unitree's examples, anything).
Until a command has driven it for `hang_s`, the harness holds the pelvis, as a G1 hangs
on its gantry at start-up; the motors meanwhile only damp, as a G1's do in damping mode.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from homie_common.profiles import RobotProfile
from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.g1dds import messages as m
from homie_robot.g1dds.config import DdsConfig
from homie_robot.g1dds.topics import HAND_CMD, HAND_STATE, LOWCMD, LOWSTATE, G1Map
from homie_robot.g1dds.transport import DdsNode

log = logging.getLogger("homie.g1dds")
MOTOR_ENABLED = 1
TRACK_EVERY_S = 0.1


@dataclass
class SimG1Counters:
    steps: int = 0
    commands: int = 0  # rt/lowcmd taken with a good CRC
    bad_crc: int = 0  # rt/lowcmd ignored for a wrong CRC
    bad_samples: int = 0  # samples that were not a G1 message at all
    hand_commands: int = 0
    overruns: int = 0  # physics steps that started more than a step late


class SimG1:
    """One simulated G1 behind the G1's DDS topics."""

    def __init__(self, profile: RobotProfile, node: DdsNode, cfg: DdsConfig, harness_always: bool = False,
                 own_node: bool = True) -> None:
        self.profile, self.cfg = profile, cfg
        self._node = node if own_node else None  # closed with the simulator
        self.sim = MujocoBackend(profile, harness=True)
        self.model, self.data, self.robot = self.sim.model, self.sim.data, self.sim.robot
        self.dt = float(self.model.opt.timestep)
        self.map = G1Map(profile)
        n = len(profile.joints)
        self.q_des, self.dq_des, self.tau_ff = profile.default_pose.copy(), np.zeros(n), np.zeros(n)
        self.kp, self.kd = np.zeros(n), profile.kd.copy()  # before any command: damping only
        self.harness_always = harness_always
        self.driven_s = 0.0  # simulated time under commands; the harness lets go at cfg.hang_s
        self.mode_pr = 0
        self.counters = SimG1Counters()
        self._lowcmd = node.reader(LOWCMD, "LowCmd_")
        self._lowcmd_type, self._hand_cmd_type = node.types["LowCmd_"], node.types["HandCmd_"]
        self._hand_cmd = {s: node.reader(HAND_CMD.format(side=s), "HandCmd_") for s in self.map.hands}
        self._lowstate = node.writer(LOWSTATE, "LowState_")
        self._hand_state = {s: node.writer(HAND_STATE.format(side=s), "HandState_") for s in self.map.hands}
        self._state = m.LOW_STATE.new()
        self._state.set("mode_machine", cfg.mode_machine)
        self._hand_msg = {s: m.HAND_STATE.new() for s in self.map.hands}
        self._acc_adr = _sensor_adr(self.model, mujoco.mjtSensor.mjSENS_ACCELEROMETER, profile.imu_site)
        self.sim.set_targets(self.q_des, self.kp, self.kd)
        self.pelvis_start = self.data.xpos[self.robot.pelvis].copy()
        self.pelvis_low = float("inf")  # lowest pelvis height since the harness let go
        self.trace_states: list[tuple[int, int]] = []  # (tick, monotonic ns written), with cfg.trace
        self.trace_commands: list[tuple[int, float]] = []  # (monotonic ns taken, motor 0's q), with cfg.trace
        self.pelvis_track: list[list[float]] = []  # [sim time, x, y, z] every TRACK_EVERY_S of simulated time

    def summary(self) -> dict:
        """Counters, and where the pelvis went: what a test or a user checks after a run."""
        pelvis = self.data.xpos[self.robot.pelvis]
        return {**dataclasses.asdict(self.counters), "sim_time_s": float(self.data.time), "hanging": self.hanging,
                "pelvis_start": self.pelvis_start.tolist(), "pelvis_end": pelvis.tolist(),
                "pelvis_lowest_free": None if self.pelvis_low == float("inf") else self.pelvis_low,
                "pelvis_track": self.pelvis_track,
                **({"trace_states": self.trace_states, "trace_commands": self.trace_commands} if self.cfg.trace else {})}

    @property
    def hanging(self) -> bool:
        return self.harness_always or self.driven_s < self.cfg.hang_s

    def _take_commands(self) -> None:
        raw = self._lowcmd.take_newest()
        if raw is not None:
            cmd = m.decode(m.LOW_CMD, raw, self._lowcmd_type)
            if cmd is None:
                self.counters.bad_samples += 1
            elif not m.crc_ok(cmd):
                self.counters.bad_crc += 1
            else:
                self.counters.commands += 1
                if self.cfg.trace:
                    self.trace_commands.append((time.monotonic_ns(), float(cmd.get("motor_cmd.q")[0])))
                motors = self.map.body_motor
                self._obey(cmd, self.map.body, motors, cmd.get("motor_cmd.mode")[motors] == MOTOR_ENABLED)
                self.mode_pr = int(cmd.get("mode_pr")[0])
        for side, reader in self._hand_cmd.items():
            raw = reader.take_newest()
            cmd = None if raw is None else m.decode(m.HAND_CMD, raw, self._hand_cmd_type)
            if cmd is None:
                self.counters.bad_samples += raw is not None
                continue
            self.counters.hand_commands += 1
            motors = np.arange(m.HAND_MOTORS)
            self._obey(cmd, self.map.hands[side], motors, (cmd.get("motor_cmd.mode") >> 4) & 0x07 == MOTOR_ENABLED)

    def _obey(self, cmd: m.Message, joints: np.ndarray, motors: np.ndarray, on: np.ndarray) -> None:
        """PD set-points of the enabled motors; a disabled one gets no torque at all."""
        self.q_des[joints] = cmd.get("motor_cmd.q")[motors]
        for name, dest in (("dq", self.dq_des), ("tau", self.tau_ff), ("kp", self.kp), ("kd", self.kd)):
            dest[joints] = np.where(on, cmd.get("motor_cmd." + name)[motors], 0.0)

    def step(self) -> None:
        """One physics step: commands in, PD, physics, state out."""
        self._take_commands()
        r, d = self.robot, self.data
        # The position actuator gives kp (q_des - q) - kd dq; the rest of the PD law, kd dq_des + tau_ff,
        # is applied as a joint force.
        r.set_targets(self.model, d, self.q_des, self.kp, self.kd)
        d.qfrc_applied[r.vadr] = self.kd * self.dq_des + self.tau_ff
        if self.counters.commands and not self.harness_always:
            self.driven_s += self.dt
        if self.hanging:
            r.apply_harness(d, self.sim.harness_cfg)
        elif d.xfrc_applied[r.pelvis].any():
            d.xfrc_applied[r.pelvis] = 0.0
            log.info("the harness lets go: rt/lowcmd has driven the robot for %.1f s", self.cfg.hang_s)
        mujoco.mj_step(self.model, d)
        if not self.hanging:
            self.pelvis_low = min(self.pelvis_low, float(d.xpos[r.pelvis][2]))
        self.counters.steps += 1
        if self.counters.steps % round(TRACK_EVERY_S / self.dt) == 0:
            self.pelvis_track.append([round(float(d.time), 3), *np.round(d.xpos[r.pelvis], 4).tolist()])
        self._publish()

    def _publish(self) -> None:
        r, d, s = self.robot, self.data, self._state
        q, dq, tau = d.qpos[r.qadr], d.qvel[r.vadr], d.actuator_force[r.act] + d.qfrc_applied[r.vadr]
        body, motors = self.map.body, self.map.body_motor
        s.set_at("motor_state.q", motors, q[body])
        s.set_at("motor_state.dq", motors, dq[body])
        s.set_at("motor_state.tau_est", motors, tau[body])
        quat = d.qpos[r.free_qadr + 3:r.free_qadr + 7]
        s.set("imu_state.quaternion", quat)
        s.set("imu_state.gyroscope", d.sensordata[r.gyro_adr:r.gyro_adr + 3])
        s.set("imu_state.accelerometer", d.sensordata[self._acc_adr:self._acc_adr + 3])
        s.set("imu_state.rpy", _rpy(quat))
        s.set("mode_pr", self.mode_pr)
        tick = int(round(d.time * 1000)) & 0xFFFFFFFF
        s.set("tick", tick)
        self._lowstate.write(m.seal(s).tobytes())
        if self.cfg.trace:
            self.trace_states.append((tick, time.monotonic_ns()))
        for side, joints in self.map.hands.items():
            h = self._hand_msg[side]
            h.set("motor_state.q", q[joints])
            h.set("motor_state.dq", dq[joints])
            h.set("motor_state.tau_est", tau[joints])
            self._hand_state[side].write(h.tobytes())

    def run(self, stop, report_s: float = 5.0) -> None:
        """Steps at the physics rate on the wall clock until `stop` is set; a report every `report_s`."""
        period = self.dt
        nxt = time.perf_counter()
        last_report, last_steps = nxt, 0
        while not stop.is_set():
            self.step()
            nxt += period
            now = time.perf_counter()
            if now - nxt > period:  # more than a step late: count it, and do not try to catch up in a burst
                self.counters.overruns += 1
                nxt = now
            elif nxt > now:
                time.sleep(nxt - now)
            if now - last_report >= report_s:
                c = self.counters
                log.info("%.0f steps/s, rt/lowcmd %d taken, %d bad CRC, %d not G1 samples, %d overruns%s",
                         (c.steps - last_steps) / (now - last_report), c.commands, c.bad_crc, c.bad_samples,
                         c.overruns, ", in the harness" if self.hanging else "")
                last_report, last_steps = now, c.steps

    def close(self) -> None:
        self.sim.close()
        if self._node is not None:
            self._node.close()


def _sensor_adr(model: mujoco.MjModel, kind: mujoco.mjtSensor, site_name: str) -> int:
    site = model.site(site_name).id
    for s in range(model.nsensor):
        if model.sensor_type[s] == kind and model.sensor_objid[s] == site:
            return int(model.sensor_adr[s])
    raise ValueError(f"model has no {kind.name} on site {site_name}")


def _rpy(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat
    return np.array([np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
                     np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0)),
                     np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))])
