"""The robot's mode: who drives, and what the motors do when nobody does.

Stop levels, each with its trigger (all visible in the state as mode + reason):

- `hold`: no valid command for `watchdog_s` (100 ms): loco command zero, the upper body
  keeps its last targets.
- `home`: `hold` for `home_after_s` (2 s): the upper body eases to the default pose over
  `home_duration_s` (2 s), minimum jerk.
- `damping`: an ESTOP flag, a fall (|g_xy| > 0.8) or a request: kp = 0 with kd > 0 on
  every joint, never a zero-torque collapse. Latched: only the lease holder's explicit
  `engage` request leaves it.

The engage gate: whenever a holder starts driving (first command after acquire, after
hold/home/damping, after a handover, after a reconnect) the commanded arm pose is
compared with the robot's measured one. Further than `engage_max_error` on any joint:
`engage_blocked`, with the per-joint error in the state, until the operator matches the
pose; otherwise `engaging`: a minimum-jerk ramp over `engage_ramp_s` from the robot's
targets to the command, then `teleop` (or `auto` for SOURCE_AUTO senders).

Pure logic, no clock and no Zenoh of its own: the service passes `now_ns` and the
measured pose, so every rule is testable directly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from homie_cli.options import opt
from homie_common.packet import Flag
from homie_robot.intake import AcceptedCommand

DRIVING = ("teleop", "auto", "engaging")


@dataclass
class SafetyConfig:
    watchdog_s: float = field(default=0.1, metadata=opt("no valid command this long: hold", flag="--watchdog-ms", unit="ms", scale=1000.0))
    home_after_s: float = field(default=2.0, metadata=opt("time in hold before easing home", flag="--home-after", unit="s"))
    home_duration_s: float = 2.0
    engage_max_error: float = field(default=0.5, metadata=opt("engage gate: the largest arm joint error", unit="rad"))
    engage_ramp_s: float = field(default=1.0, metadata=opt("engage ramp duration", flag="--engage-ramp", unit="s"))
    fall_gravity_xy: float = 0.8  # |g_xy| of the unit gravity vector in the pelvis frame
    lease_silence_s: float = field(default=1.0, metadata=opt("the lease lapses after this long without a valid command",
                                                             flag="--lease-silence", unit="s"))
    start_damped: bool = field(default=False, metadata=opt(
        "start in damping (kp 0, kd on) until the lease holder engages: the motors only damp, whatever the "
        "policy or the default pose asks (a first run on hardware)"))


class Supervisor:
    def __init__(self, cfg: SafetyConfig) -> None:
        self.cfg = cfg
        self.mode = "damping" if cfg.start_damped else "idle"
        self.reason = "started in damping (--start-damped): the holder engages to drive" if cfg.start_damped \
            else "no command yet"
        self.since_ns = 0
        self.changed = False
        self.watchdog_trips = 0
        self.engage_blocks = 0
        self.engage_error: np.ndarray | None = None
        self._engaged_epoch: int | None = None
        self._seen: AcceptedCommand | None = None
        self._damping_requested: str | None = None
        self._engage_requested = False

    @property
    def driving(self) -> bool:
        return self.mode in DRIVING

    @property
    def engaged_epoch(self) -> int | None:
        """The lease epoch whose holder passed the engage gate (None: nobody is engaged)."""
        return self._engaged_epoch

    def _enter(self, mode: str, reason: str, now_ns: int) -> None:
        if mode != self.mode:
            self.mode, self.since_ns, self.changed = mode, now_ns, True
        self.reason = reason

    def request_damping(self, reason: str) -> None:
        self._damping_requested = reason

    def restart(self, reason: str, now_ns: int) -> None:
        """The simulated world was reset under the robot (a task scene's new episode): the robot
        stands again, so a damping latched by a fall is over; whoever drives next meets the
        engage gate, as after any stop."""
        self._engaged_epoch, self._damping_requested, self._engage_requested = None, None, False
        self._enter("hold", reason, now_ns)

    def request_engage(self) -> bool:
        """Leave damping (the lease holder's explicit re-engage); False if not in damping."""
        if self.mode != "damping":
            return False
        self._engage_requested = True
        return True

    def update(
        self,
        now_ns: int,
        latest: AcceptedCommand | None,
        lease_epoch: int,
        arm_pose: np.ndarray,
        gravity_xy: float,
    ) -> str:
        self.changed = False
        new = latest is not None and latest is not self._seen
        self._seen = latest
        fresh = latest is not None and now_ns - latest.mono_ns <= self.cfg.watchdog_s * 1e9
        current = fresh and latest.packet.lease_epoch == lease_epoch

        if self.mode == "damping":
            if self._engage_requested:
                self._engage_requested = False
                self._engaged_epoch = None
                self._enter("hold", "re-engaged after damping: waiting for commands", now_ns)
            return self.mode
        if gravity_xy > self.cfg.fall_gravity_xy:
            return self._damp(f"fall detected (|g_xy| {gravity_xy:.2f} > {self.cfg.fall_gravity_xy})", now_ns)
        if self._damping_requested is not None:
            reason, self._damping_requested = self._damping_requested, None
            return self._damp(reason, now_ns)
        if new and latest.packet.has(Flag.ESTOP):
            return self._damp(f"ESTOP flag from source {latest.packet.source_id}", now_ns)

        if self.driving:
            if not current:
                self.watchdog_trips += 1
                self._engaged_epoch = None
                self._enter("hold", f"no valid command for {self.cfg.watchdog_s * 1e3:.0f} ms", now_ns)
            elif latest.packet.lease_epoch != self._engaged_epoch:
                self._gate(latest, arm_pose, now_ns)  # a handover while driving
            elif self.mode == "engaging" and now_ns - self.since_ns >= self.cfg.engage_ramp_s * 1e9:
                self._drive(latest, now_ns)
            return self.mode

        # Waiting: idle, hold, home, engage_blocked.
        if current and new:
            self._gate(latest, arm_pose, now_ns)
        elif not fresh and self.mode == "engage_blocked":
            self._enter("hold", f"no valid command for {self.cfg.watchdog_s * 1e3:.0f} ms", now_ns)
        elif self.mode == "hold" and now_ns - self.since_ns >= self.cfg.home_after_s * 1e9:
            self._enter("home", f"held {self.cfg.home_after_s:g} s: easing to the default pose", now_ns)
        return self.mode

    def _damp(self, reason: str, now_ns: int) -> str:
        self._engaged_epoch = None
        self._enter("damping", reason, now_ns)
        return self.mode

    def _drive(self, cmd: AcceptedCommand, now_ns: int) -> None:
        auto = cmd.packet.has(Flag.SOURCE_AUTO)
        self._enter("auto" if auto else "teleop", f"driven by source {cmd.packet.source_id}", now_ns)

    def _gate(self, cmd: AcceptedCommand, arm_pose: np.ndarray, now_ns: int) -> None:
        if cmd.packet.has(Flag.ARMS_VALID):
            err = cmd.arms - arm_pose
            worst = int(np.argmax(np.abs(err)))
            if abs(err[worst]) > self.cfg.engage_max_error:
                if self.mode != "engage_blocked":
                    self.engage_blocks += 1
                self.engage_error = err
                self._enter(
                    "engage_blocked",
                    f"commanded arm pose {abs(err[worst]):.2f} rad from the robot's at arm joint {worst} "
                    f"(limit {self.cfg.engage_max_error:g}): match the robot's pose to engage",
                    now_ns,
                )
                return
        self.engage_error = None
        self._engaged_epoch = cmd.packet.lease_epoch
        self._enter("engaging", f"engaging source {cmd.packet.source_id}: {self.cfg.engage_ramp_s:g} s ramp", now_ns)
