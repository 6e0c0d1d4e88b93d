"""One control tick: accepted command + mode -> PD targets and gains -> backend.

Zenoh-free, so tests can drive it against the MuJoCo backend directly. The order of a
tick: read the backend, let the lease and the supervisor judge, shape the targets for
the mode, send them, step.
"""

from __future__ import annotations

import time

import numpy as np

from homie_common.packet import Flag
from homie_common.profiles import RobotProfile
from homie_robot.backends import BackendReading, RobotBackend
from homie_robot.intake import AcceptedCommand, CommandIntake
from homie_robot.lease import LeaseArbiter
from homie_robot.loco.runner import LocoRunner
from homie_robot.motion import Blend
from homie_common.state import gravity_xy  # noqa: F401 - also imported from here by eval-loco and the sweep
from homie_common.stats import LatencyLog
from homie_robot.supervisor import SafetyConfig, Supervisor
from homie_robot.targets import TargetShaper

CATCH_UP_MARGIN = 1.5  # packets are taken in turn only while the PD steps this many times as often as they come
FOLLOWING = ("teleop", "auto")  # the modes whose targets follow each packet (engaging ramps toward one)


class Controller:
    def __init__(
        self,
        profile: RobotProfile,
        backend: RobotBackend,
        intake: CommandIntake,
        lease: LeaseArbiter,
        safety: SafetyConfig,
        control_hz: float,
        upper_body_max_vel: float,
        hand_max_vel: float,
        locomotion: LocoRunner | None = None,
        at_physics_rate: bool = True,
        period_wall_s: float | None = None,
        catch_up_s: float = 0.0,
    ) -> None:
        self.profile = profile
        self.backend = backend
        self.intake = intake
        self.lease = lease
        self.safety = safety
        self.dt = 1.0 / control_hz
        self.supervisor = Supervisor(safety)
        self.shaper = TargetShaper(profile, upper_body_max_vel, hand_max_vel)
        self.loco = np.array([0.0, 0.0, 0.0, profile.loco.default_height])
        self.reading: BackendReading = backend.read()
        self._upper = np.concatenate([profile.indices("waist"), profile.arm_idx, profile.hand_idx])
        # The upper body starts where it is and slews to the default pose: on a real robot whose
        # arms hang at start-up, not a jump at full gains.
        self.shaper.current[self._upper] = np.where(np.isfinite(self.reading.q[self._upper]),
                                                    self.reading.q[self._upper], self.shaper.current[self._upper])
        self._zero_kp = np.zeros(len(profile.joints))
        self._motion: Blend | None = None
        self.locomotion = locomotion  # None: the legs hold the default pose (harness on)
        self.nonfinite_targets = 0  # ticks whose targets held a NaN or inf, replaced by the measured q
        # Upper-body targets at the physics rate: a backend that takes targets between its
        # physics steps gets the next packet's arms, hands and waist before each one (`_fresh`),
        # through the same lease check, engage gate and slew limit, so a packet waits one physics
        # step (1 ms at the service's default 1 kHz), not up to a whole 20 ms tick; π_loco's legs
        # stay at the tick.
        self.substeps = backend.substeps(self.dt) if at_physics_rate and hasattr(backend, "substeps") else 1
        self.dt_sub = self.dt / self.substeps
        self.applied_packets = 0  # packets whose targets reached the PD while teleop or auto followed them
        # The driving cockpit's packets between two applied ones (by sequence number) that never
        # did: overtaken by a newer one, refused or lost on the way. 0 is "every packet".
        # Counted from the newest packet as teleop or auto begins.
        self.missed_packets = 0
        self.applied_log = LatencyLog()  # t_applied - t_send (ns) of each, drained once a second into the state
        self._applied: AcceptedCommand | None = None
        # Packets this young are applied in turn, not skipped (intake.next_after), while the PD steps at
        # least CATCH_UP_MARGIN times as often as they come: at equal rates a queue, once formed, drains
        # only when the sender leaves a gap, and every packet would then wait (docs/benchmarks.md).
        self.catch_up_ns = int(catch_up_s * 1e9)
        self._catching_up = False
        # A simulator steps a period's physics in a burst, then the loop sleeps: the steps
        # happen early, and a packet arriving in the sleep waits for the next tick anyway.
        # Paced, each physics step waits for its own moment of wall time (a control period of
        # `period_wall_s` shared out), so the substeps are spread over the period as a motor's
        # PD cycles are. None: as fast as the CPU allows (tests and tools on simulated time).
        self.pace_s = None if period_wall_s is None else period_wall_s / self.substeps
        self.pd_hz = self.substeps / (period_wall_s if period_wall_s is not None else self.dt)  # paced: wall clock
        self._tick_mono = 0.0
        self._substep = 0

    def tick(self, now_ns: int) -> tuple[AcceptedCommand | None, dict]:
        pr, sup, r = self.profile, self.supervisor, self.reading
        latest, counters = self.intake.snapshot()
        holder_cmd = latest if latest is not None and self.lease.allows(latest.packet.source_id, latest.packet.lease_epoch) else None
        self.lease.check_silence(
            now_ns, holder_cmd.mono_ns if holder_cmd is not None else None, int(self.safety.lease_silence_s * 1e9)
        )
        if holder_cmd is not None and holder_cmd.packet.has(Flag.SOURCE_AUTO):
            self.lease.mark_auto(holder_cmd.packet.source_id)
        if r.watchdog == "damping" and sup.mode != "damping":  # the backend stopped on its own: say so, and latch it
            sup.request_damping("the robot's own state stopped coming (backend watchdog)")
        mode = sup.update(now_ns, latest, self.lease.epoch, r.q[pr.arm_idx], gravity_xy(r.imu_quat))

        following = mode in FOLLOWING
        if sup.changed:
            self._on_enter(mode, now_ns, r)
            if following:
                # From the newest packet: those sent while the robot engaged or held are neither
                # replayed in turn (up to 20 ms late) nor counted as missed.
                self._applied = None
        self._catching_up = self.catch_up_ns > 0 and self.pd_hz >= CATCH_UP_MARGIN * self.intake.arrival_hz()
        head = latest
        if sup.driving and latest is not None:
            # The next to apply (intake.next_after), else the newest again.
            head = (None if sup.changed else self._fresh(now_ns)) or latest
            self._follow(head, now_ns)
        elif mode == "home":
            goal = pr.default_pose[self._upper]
            self.shaper.set_desired(self._upper, self._motion.at(now_ns, goal))
        elif mode == "damping":
            # Targets track the limp pose so that a re-engage starts from where the arms are.
            self.shaper.current[self._upper] = r.q[self._upper]
            self.shaper.desired[self._upper] = r.q[self._upper]
        if mode not in ("teleop", "auto"):
            self.loco[:3] = 0.0  # no motion command unless an operator or a policy drives

        targets = self.shaper.step(self.dt_sub)  # the rest of the period: _between, once per physics step
        kp, kd = pr.kp, pr.kd
        if self.locomotion is not None:
            legs = self.locomotion.step(r, self.loco)
            targets = targets.copy()
            kp, kd = kp.copy(), kd.copy()
            targets[legs.idx], kp[legs.idx], kd[legs.idx] = legs.q, legs.kp, legs.kd
        if mode == "damping":
            kp = self._zero_kp
        finite = np.isfinite(targets)
        if not finite.all():  # nothing non-finite reaches the motors, whoever computed it
            self.nonfinite_targets += 1
            targets = np.where(finite, targets, r.q)
        self.backend.set_targets(targets, kp, kd)
        if head is not None and head.t_applied_ns == 0 and sup.driving:
            head.t_applied_ns = time.time_ns()
        if head is not None and head is not self._applied and following:
            self._mark_applied(head)
        if self.substeps > 1:
            # Slots from the period's first physics step, which goes now: counted from the tick's
            # start instead, the work above (π_loco, about 0.9 ms here) came on top of the gap
            # after the period's last step, and a packet that landed there waited up to 2.9 ms.
            self._tick_mono, self._substep = time.monotonic(), 0
            self.backend.step(self.dt, self._between)
        else:
            self.backend.step(self.dt)
        self.reading = self.backend.read()
        return latest, counters

    def _between(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Before a physics step within the period: follow a packet newer than the last applied
        (teleop or auto only, from the engaged holder), then one step of the slew limit.

        Paced, the step waits for its moment of wall time, or less: a packet that arrives
        first is applied at once and the step runs then, so it waits for no slot; the next
        step waits for its own moment again, so the physics never runs more than one step
        ahead of the wall clock."""
        self._substep += 1
        cmd = self._fresh(time.monotonic_ns())
        if self.pace_s is not None and cmd is None:
            deadline = self._tick_mono + self._substep * self.pace_s
            while cmd is None and (delay := deadline - time.monotonic()) > 0:
                self.intake.arrived.clear()
                cmd = self._fresh(time.monotonic_ns())
                if cmd is None:
                    self.intake.arrived.wait(delay)
                    cmd = self._fresh(time.monotonic_ns())
        if cmd is not None:
            self._follow(cmd, time.monotonic_ns())
            cmd.t_applied_ns = cmd.t_applied_ns or time.time_ns()
            self._mark_applied(cmd)
        upper = self.shaper.step(self.dt_sub)[self._upper]
        return (self._upper, upper) if np.isfinite(upper).all() else None

    def _mark_applied(self, cmd: AcceptedCommand) -> None:
        prev, p = self._applied, cmd.packet
        if prev is not None and (prev.packet.source_id, prev.packet.lease_epoch) == (p.source_id, p.lease_epoch):
            gap = (p.seq - prev.packet.seq) & 0xFFFFFFFF  # the wire's u32 wraps
            if 0 < gap < 1 << 31:
                self.missed_packets += gap - 1
        self._applied = cmd
        self.applied_packets += 1
        self.applied_log.add(cmd.t_applied_ns - cmd.packet.t_send_ns)

    def _fresh(self, now_ns: int) -> AcceptedCommand | None:
        """The next packet not applied yet that may drive now (teleop or auto, the engaged holder's):
        the oldest of those younger than the catch-up age, else the newest."""
        sup = self.supervisor
        if sup.mode not in FOLLOWING:
            return None
        epoch = sup.engaged_epoch

        def usable(cmd: AcceptedCommand) -> bool:
            p = cmd.packet
            return p.lease_epoch == epoch and self.lease.allows(p.source_id, p.lease_epoch)

        return self.intake.next_after(self._applied, now_ns, self.catch_up_ns if self._catching_up else 0, usable)

    def lying(self) -> bool:
        """The robot is tilted past the fall detector's limit (on the floor, most likely)."""
        return gravity_xy(self.reading.imu_quat) > self.supervisor.cfg.fall_gravity_xy

    def restart(self, reason: str, now_ns: int) -> None:
        """After the backend's world was reset: targets, leg policy and mode start afresh."""
        self.reading = self.backend.read()
        self.shaper.current[:] = self.reading.q
        self.shaper.desired[:] = self.reading.q
        self.loco[:] = (0.0, 0.0, 0.0, self.profile.loco.default_height)
        self._motion = None
        if self.locomotion is not None:
            self.locomotion.reset()
        self.supervisor.restart(reason, now_ns)

    def _on_enter(self, mode: str, now_ns: int, r: BackendReading) -> None:
        if mode == "engaging":
            self._motion = Blend(self.shaper.current[self.profile.arm_idx].copy(), now_ns, int(self.safety.engage_ramp_s * 1e9))
        elif mode == "home":
            self._motion = Blend(self.shaper.current[self._upper].copy(), now_ns, int(self.safety.home_duration_s * 1e9))
        elif mode in ("hold", "engage_blocked"):
            # Hold where the targets are now, not where a jump in the commands was heading.
            self.shaper.desired[self._upper] = self.shaper.current[self._upper]

    def _follow(self, cmd: AcceptedCommand, now_ns: int) -> None:
        p, pr = cmd.packet, self.profile
        if p.has(Flag.ARMS_VALID):
            arms = cmd.arms
            if self.supervisor.mode == "engaging" and self._motion is not None:
                arms = self._motion.at(now_ns, cmd.arms)
            self.shaper.set_desired(pr.arm_idx, arms)
        if p.has(Flag.HANDS_VALID):
            self.shaper.set_desired(pr.hand_idx, cmd.hands)
        if p.has(Flag.WAIST_VALID):
            self.shaper.set_desired(pr.waist_yaw_idx, cmd.waist_yaw)
        if p.has(Flag.LOCO_VALID):
            self.loco[:] = cmd.loco
