"""The rig as one cockpit input: exo -> arms, gloves -> hands, pedals -> loco.

Each group goes out with its VALID bit set only while its device is healthy right now;
a device that is lost or silent just drops its group (the robot holds that group's last
target) while the others carry on, and its reader reopens it in the background, so the
group comes back by itself. Nothing here waits on a port.
"""

from __future__ import annotations

import json
import logging
import time

import numpy as np

from homie_cockpit.devices.dynamixel.errors import ExoError
from homie_cockpit.devices.dynamixel.exo import ExoArms
from homie_cockpit.devices.gloves.gloves import Gloves
from homie_cockpit.devices.gloves.retarget import HandProfile
from homie_cockpit.devices.pedals.pedals import Pedals
from homie_drive.frame import InputError, TeleopFrame, wall_ns_from_monotonic
from homie_common.profiles import RobotProfile

log = logging.getLogger("homie.cockpit.rig")


class RigInput:
    name = "rig"

    def __init__(self, profile: RobotProfile, exo: ExoArms | None = None, gloves: Gloves | None = None,
                 hand: HandProfile | None = None, pedals: Pedals | None = None, on_close=None,
                 first_frame_timeout_s: float = 3.0, log_every_s: float = 5.0) -> None:
        if gloves is not None and hand is None:
            raise InputError("gloves need a hand profile")
        self.profile, self.exo, self.gloves, self.hand, self.pedals = profile, exo, gloves, hand, pedals
        self._hand_order = hand.order_for([profile.joint_names[i] for i in profile.hand_idx]) if hand else None
        self._on_close = on_close
        self.first_frame_timeout_s = first_frame_timeout_s
        self.groups_sent = {"arms": 0, "hands": 0, "loco": 0}
        self.frames = 0
        self.log_every_s = log_every_s
        self._next_log = time.monotonic() + log_every_s

    def start(self) -> None:
        if self.gloves is not None:
            self.gloves.start()
        if self.pedals is not None:
            self.pedals.start()
        if self.exo is not None:
            try:
                self.exo.start()
            except ExoError as e:
                self.close()
                raise InputError(f"exoskeleton: {e}") from None
        deadline = time.monotonic() + self.first_frame_timeout_s
        for board in self._boards():
            if not board.first_frame.wait(max(0.0, deadline - time.monotonic())):
                log.warning("%s: no frame yet on %s (%s); its group stays off until it streams",
                            board.config.name, board.config.port, board.error or "silent")

    def _boards(self):
        out = list(self.gloves.readers.values()) if self.gloves else []
        return out + ([self.pedals.reader] if self.pedals else [])

    def read(self, t: float) -> TeleopFrame:
        frame = TeleopFrame()
        if self.exo is not None:
            r = self.exo.read()
            if r is not None and r.valid:
                frame.arms = r.q.copy()
                frame.t_sample_ns = wall_ns_from_monotonic(r.t)  # the arms: the latency that matters most
        if self.gloves is not None:
            left, right = self.gloves.read()
            if left is not None and right is not None and left.valid and right.valid:
                frame.hands = self.hand.targets(left.fractions, right.fractions)[self._hand_order]
        if self.pedals is not None:
            p = self.pedals.read()
            if p is not None and p.valid:
                frame.loco = p.command
        self.frames += 1
        for group, value in (("arms", frame.arms), ("hands", frame.hands), ("loco", frame.loco)):
            if value is not None:
                self.groups_sent[group] += 1
        if self.log_every_s and time.monotonic() >= self._next_log:
            self._next_log = time.monotonic() + self.log_every_s
            log.info("device rates %s", json.dumps(self.rates()))
        return frame

    def rates(self) -> dict:
        """Per device: reads or frames per second, healthy or not, frames dropped and lost."""
        out: dict = {}
        if self.exo is not None:
            r = self.exo.read()
            out["exo"] = {"hz": [round(x, 1) for x in (r.rates_hz if r else ())], "healthy": bool(r and r.valid)}
        for board in self._boards():
            st = board.status()
            dec = st["decoder"]
            out[board.config.name.replace(" ", "_")] = {
                "hz": st["rate_hz"], "healthy": st["healthy"], "dropped": sum(dec["dropped"].values()), "lost": dec["lost"],
            }
        return out

    def status(self) -> dict:
        """Per device: state, rates, decoder counters, the latest reading."""
        out: dict = {}
        if self.exo is not None:
            r = self.exo.read()
            out["exo"] = {
                "healthy": bool(r is not None and r.valid),
                "rate_hz": [round(x, 1) for x in (r.rates_hz if r else ())],
                "errors": list(r.errors) if r else [],
                "reading": None if r is None else {"deg": [round(float(v), 1) for v in np.degrees(r.q)]},
            }
        if self.gloves is not None:
            out.update(self.gloves.status())
        if self.pedals is not None:
            out.update(self.pedals.status())
        out["groups_sent"] = dict(self.groups_sent)
        out["frames"] = self.frames
        return out

    def close(self) -> None:
        if self.exo is not None:
            self.exo.close()
        if self.gloves is not None:
            self.gloves.close()
        if self.pedals is not None:
            self.pedals.close()
        if self._on_close is not None:
            cb, self._on_close = self._on_close, None
            cb()
