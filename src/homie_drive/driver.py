"""The cockpit's sender: one packet per tick from the input, while it holds the lease.

`Driver` is also what the web page drives: take and release control, engage, e-stop
and switching to another robot are thread-safe calls; the sender loop owns timing, and
each packet is put under the same lock a switch takes, so none reaches the wrong robot.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace

import numpy as np
import zenoh

from homie_drive.config import DriveConfig
from homie_drive.frame import InputDevice, TeleopFrame
from homie_drive.halfopen import HalfOpenWatch
from homie_drive.lease_client import LeaseError, acquire, lease_request
from homie_drive.packets import PacketBuilder
from homie_drive.simclock import SimClock
from homie_drive.stages import CommandStages
from homie_drive.status import StateWatch, StatusLine, format_status
from homie_common import qos
from homie_common.keys import RobotKeys, source_instance
from homie_common.lease import LeaseReply, LeaseRequest
from homie_common.profiles import RobotProfile
from homie_common.rate import RateLoop, RateMeter
from homie_common.realtime import RealtimePromoter
from homie_common.session import SessionError, ShutdownSignal, close_in_background

log = logging.getLogger("homie.cockpit")


@dataclass
class DriveStats:
    source_id: int
    epoch: int
    sent: int
    first_send_ns: int
    last_send_ns: int
    duration_s: float
    overruns: int
    ended_by: str  # "input" (script done, q), "signal"
    bad_states: int = 0  # state messages refused as not the shape the robot sends (forged or damaged)

    def to_dict(self) -> dict:
        return asdict(self)


class Driver:
    def __init__(
        self,
        cfg: DriveConfig,
        profile: RobotProfile,
        device: InputDevice,
        session: zenoh.Session,
        shutdown: ShutdownSignal,
        status: StatusLine | None = None,
        open_session: Callable[[], zenoh.Session] | None = None,
    ) -> None:
        """`session` is the caller's (it closes it); `open_session` opens another on the same
        network, which the driver moves to when its link to the robot is half-open (halfopen.py)."""
        self.cfg, self.profile, self.device = cfg, profile, device
        self.session, self.shutdown, self.status = session, shutdown, status
        self._given_session, self._open_session = session, open_session
        self.halfopen = HalfOpenWatch()
        self.builder = PacketBuilder(profile, cfg.source_id, auto=cfg.auto)
        self.stages = CommandStages(cfg.source_id)
        self._attach(cfg.robot, [self.stages.on_state])
        self.meter = RateMeter()
        self.holding = False
        self.last_frame: TeleopFrame | None = None
        self.sent = 0
        self._estop = False
        self._lock = threading.Lock()
        self.input_ended = False
        self.secret: bytes | None = None  # the lease secret of our last granted acquire
        self._reacquiring = threading.Lock()
        self._next_reacquire = 0.0
        self._seen_mine: int | None = None  # the newest epoch a state showed us holding
        # What else listens on our session (the page's video, an input's own subscriptions): called
        # with the new session after a half-open move, so it does not stay deaf on the old one.
        self.on_moved: list[Callable[[zenoh.Session], None]] = []

    def _attach(self, robot: str, listeners: list) -> None:
        """Everything that names one robot: its keys, our liveliness token there, its state, the publisher."""
        self.keys = RobotKeys(robot)
        self._token = self.session.liveliness().declare_token(self.keys.alive("cockpit", source_instance(self.cfg.source_id)))
        self.watch = StateWatch(self.session, self.keys)
        self.watch.listeners.extend(listeners)
        self._pub = qos.COMMAND.publisher(self.session, self.keys.cmd)

    # ---- control, from any thread -----------------------------------------------------
    def switch_robot(self, robot: str) -> None:
        """Drive `robot` from now on (the page's robot picker): the lease on the current one
        is released first, so it holds; on the new one nothing is sent until the lease is
        taken, and the robot's engage gate then applies as for any new holder."""
        if robot == self.cfg.robot:
            return
        release = self.release_control()
        if release is not None and not release.ok:
            log.warning("lease release on %s refused: %s", self.cfg.robot, release.reason)
        with self._lock:
            token, watch, pub = self._token, self.watch, self._pub
            listeners = [f for f in watch.listeners if f != self.stages.on_state]  # the sim clock, say
            self.cfg = replace(self.cfg, robot=robot)
            self.stages = CommandStages(self.cfg.source_id)
            self._attach(robot, [self.stages.on_state, *listeners])
            self.builder.epoch, self.builder.key, self.secret, self._seen_mine = 0, None, None, None
            self._estop, self.holding, self.last_frame = False, False, None
        token.undeclare()
        watch.close()
        pub.undeclare()
        log.info("now on robot %s", robot)

    def take_control(self, wait_s: float | None = None) -> LeaseReply:
        reply = acquire(
            self.session, self.keys, self.cfg.source_id, self.cfg.name,
            self.cfg.lease_wait_s if wait_s is None else wait_s, self.shutdown.event,
            auto=self.cfg.auto, queue=self.cfg.queue_for_lease, secret=self.secret,
            on_wait=self._waiting if wait_s is None else None,
        )
        with self._lock:
            self.builder.epoch, self.holding, self._estop = reply.epoch, True, False
            self.secret = reply.secret or self.secret
            self.builder.key = self.secret
        log.info("lease acquired on %s: source %d, epoch %d", self.cfg.robot, self.cfg.source_id, reply.epoch)
        return reply

    def _waiting(self, text: str) -> None:
        if self.status is not None:
            self.status.show(text, force=True)
        else:
            log.info("%s", text)

    def release_control(self) -> LeaseReply | None:
        with self._lock:
            was, self.holding = self.holding, False
        if not was:
            return None
        req = LeaseRequest("release", self.cfg.source_id, self.cfg.name, secret=self.secret)
        return lease_request(self.session, self.keys, req, 0.5)

    def reset_scene(self, seed: int | None = None) -> LeaseReply | None:
        """A simulated task scene's next episode, laid out for `seed` (None: the next one);
        the holder's request. The robot stands again and meets the engage gate."""
        req = LeaseRequest("reset", self.cfg.source_id, self.cfg.name, secret=self.secret, seed=seed)
        return lease_request(self.session, self.keys, req, 3.0)

    def stand_up(self) -> LeaseReply | None:
        """A simulated robot that fell or lies limp: stood up, held a second by the harness,
        then on its legs' policy in `hold`; the e-stop is cleared, as by `engage`."""
        with self._lock:
            self._estop = False
        req = LeaseRequest("standup", self.cfg.source_id, self.cfg.name, secret=self.secret)
        return lease_request(self.session, self.keys, req, 3.0)

    def engage(self) -> LeaseReply | None:
        """Leave damping (after an e-stop): the robot then runs the engage gate again."""
        with self._lock:
            self._estop = False
        req = LeaseRequest("engage", self.cfg.source_id, self.cfg.name, secret=self.secret)
        return lease_request(self.session, self.keys, req, 1.0)

    def estop(self) -> LeaseReply | None:
        """Every packet from now on carries ESTOP, until `engage`; and a `damp` request over
        the reliable lease channel, which works without the lease and when the command
        link is the part that failed."""
        with self._lock:
            self._estop = True
        return lease_request(self.session, self.keys, LeaseRequest("damp", self.cfg.source_id, self.cfg.name), 1.0)

    @property
    def estopped(self) -> bool:
        return self._estop

    # ---- the sender loop --------------------------------------------------------------
    def run(self) -> DriveStats:
        cfg = self.cfg
        realtime = RealtimePromoter(cfg.rt_priority)  # the sender loop included: it is the clock
        realtime.refresh()
        loop = RateLoop(cfg.rate_hz, stop=self.shutdown.event)
        first_ns, last_ns, ended_by = 0, 0, "signal"
        sim_clock = SimClock(cfg.start_at) if cfg.clock == "sim" else None
        if sim_clock is not None:
            self.watch.listeners.append(sim_clock.on_state)
        self.device.start()
        t0 = time.monotonic() + (0.0 if cfg.start_at is None or sim_clock is not None else cfg.start_at - time.time())
        try:
            while loop.wait():
                t_read_ns = time.time_ns()
                t_input = time.monotonic() - t0 if sim_clock is None else sim_clock.now()
                frame = self.device.read(-1.0 if t_input is None else t_input)  # no state yet: the first pose
                t_mapped_ns = time.time_ns()
                if frame is None:
                    ended_by, self.input_ended = "input", True
                    break
                with self._lock:
                    if self._estop:
                        frame.estop = True
                    self.last_frame = frame
                    seq = self.builder.seq
                    packet = self.builder.build(frame) if self.holding else None
                    if packet is not None:  # under the lock: a switch to another robot waits for the put
                        self.stages.sent(seq, frame.t_sample_ns or t_read_ns, t_mapped_ns, self.builder.last_t_send_ns)
                        for _ in range(cfg.copies):  # express puts: each copy is its own datagram
                            self._pub.put(packet)
                if packet is not None:
                    last_ns = time.time_ns()
                    first_ns = first_ns or last_ns
                    self.sent += 1
                    self.meter.tick()
                if self.sent % 1000 == 1:
                    realtime.refresh()  # Zenoh may have started threads since
                state = self.watch.poll()  # keeps `watch.latest` fresh for the status line and the web page
                self._recover_lease(state)
                self._check_deaf()
                if self.status is not None:
                    self.status.show(format_status(self.meter.rate(), self.sent, state, cfg.source_id))
        finally:
            self.device.close()
            if self.status is not None:
                self.status.end()
            release = self.release_control()
            if release is not None and not release.ok:
                log.warning("lease release refused: %s", release.reason)
        return DriveStats(
            source_id=cfg.source_id, epoch=self.builder.epoch, sent=self.sent, first_send_ns=first_ns,
            last_send_ns=last_ns, duration_s=time.monotonic() - t0, overruns=loop.stats.overruns, ended_by=ended_by,
            bad_states=self.watch.bad,
        )

    def _recover_lease(self, state) -> None:
        """Follow the lease as the robot reports it, with a policy's manners (an operator's too):

        - someone else holds it now (an operator took over from a policy, a transfer): stop
          sending, and never take it back by ourselves;
        - it lapsed from us and nobody held it since (a link gap longer than the robot's lease
          silence: the epoch moved by exactly one, or the epoch before this one was seen held
          by us: a retake the robot granted whose answer was lost, so we never had its secret
          and it lapsed in turn): take it back if it is free;
        - it was handed to us (`transfer --to` our id, the epoch moved): take it up.

        The robot then runs its engage gate, so nothing moves unless our pose matches.
        """
        if state is None:
            return
        if state.lease_holder == self.cfg.source_id:
            self._seen_mine = state.lease_epoch  # ours, a grant whose answer we never heard included
        ahead = (state.lease_epoch - self.builder.epoch) % 65536  # epochs since ours, modulo the u16
        if ahead == 0 or ahead > 32768:  # ours, or a state published before our acquire was granted
            return
        me = self.cfg.source_id
        if self.holding and state.lease_holder is not None and state.lease_holder != me:
            with self._lock:
                self.holding = False
            log.warning("lease taken by %s (source %d, epoch %d): not sending; it is not taken back",
                        state.lease_name or "another source", state.lease_holder, state.lease_epoch)
            return
        lapsed = self.holding and state.lease_holder is None and (
            ahead == 1 or self._seen_mine == (state.lease_epoch - 1) % 65536)
        handed = not self.holding and state.lease_holder == me
        if not (lapsed or handed):
            return
        now = time.monotonic()
        if now < self._next_reacquire or not self._reacquiring.acquire(blocking=False):
            return
        self._next_reacquire = now + 1.0
        relapse = self.halfopen.after_lapse(now) if lapsed else None

        def retake() -> None:
            try:
                if relapse is not None:
                    self._move_session(relapse)
                log.warning("lease %s (epoch %d now %d): taking it %s", "lapsed" if lapsed else "handed to us",
                            self.builder.epoch, state.lease_epoch, "back" if lapsed else "up")
                self.take_control(wait_s=1.0)
                self.halfopen.retaken(time.monotonic())
            except LeaseError as exc:
                log.warning("could not take the lease: %s", exc)
                why = self.halfopen.after_refusal(exc.reply, time.monotonic())
                if why is not None:
                    self._move_session(why)  # the next retake, a second on, asks through it
            finally:
                self._reacquiring.release()

        threading.Thread(target=retake, name="lease-retake", daemon=True).start()

    def _check_deaf(self) -> None:
        """No state for a while though we hold the lease: if the robot still answers a lease
        request, the state no longer finds its way to us (halfopen.py)."""
        arrived = self.watch.arrived_at
        if not self.holding or not self.halfopen.deaf(arrived, time.monotonic()):
            return
        if not self._reacquiring.acquire(blocking=False):
            return

        def probe() -> None:
            try:
                reply = lease_request(self.session, self.keys, LeaseRequest("status", self.cfg.source_id, self.cfg.name))
                now = time.monotonic()
                why = self.halfopen.after_silence(reply is not None, now - (arrived or now), now)
                if why is not None:
                    self._move_session(why)
            finally:
                self._reacquiring.release()

        threading.Thread(target=probe, name="state-probe", daemon=True).start()

    def _move_session(self, why: str) -> None:
        """Our token, state subscriber and command publisher onto a session the robot has never
        seen, whose links and declarations start afresh (halfopen.py)."""
        if self._open_session is None:
            log.warning("the link to %s looks half-open (%s), and this driver cannot open another session", self.cfg.robot, why)
            return
        try:
            fresh = self._open_session()
        except SessionError as exc:
            log.warning("the link to %s looks half-open (%s); no new session: %s", self.cfg.robot, why, exc)
            return
        with self._lock:
            old, token, watch, pub = self.session, self._token, self.watch, self._pub
            self.session = fresh
            self._attach(self.cfg.robot, list(watch.listeners))
            self.watch.arrived_at = watch.arrived_at  # still deaf on this one too: asked again in due course
        token.undeclare()
        watch.close()
        pub.undeclare()
        if old is not self._given_session:
            close_in_background(old)  # one we opened on an earlier move
        log.warning("the link to %s looks half-open (%s): now on a new Zenoh session", self.cfg.robot, why)
        for move in list(self.on_moved):
            try:
                move(fresh)
            except Exception as exc:  # noqa: BLE001 - one listener that cannot move must not stop the others
                log.warning("after the move to a new session: %s", exc)

    def close(self) -> None:
        self._token.undeclare()
        if self.session is not self._given_session:
            close_in_background(self.session)

    def _device_health(self) -> dict:
        """Per device of the input, as the page shows it: {name: {healthy, hz, ...} or {health: text}}."""
        rates = getattr(self.device, "rates", None)  # the rig: exoskeleton, each glove, the pedals
        if rates is not None:
            try:
                return rates()
            except Exception as exc:  # noqa: BLE001 - a device that cannot say is shown as such, never a crash
                return {self.device.name: {"healthy": False, "error": str(exc)}}
        health = getattr(self.device, "health", None)
        return {self.device.name: {"health": health()}} if health is not None else {}

    def snapshot(self) -> dict:
        """What the operator's page shows about the cockpit itself."""
        f = self.last_frame
        return {
            "source_id": self.cfg.source_id,
            "holding": self.holding,
            "estop": self._estop,
            "rate_hz": round(self.meter.rate(), 1),
            "sent": self.sent,
            "input": f"{self.device.name} ({'ended' if self.input_ended else 'running'})",
            "devices": self._device_health(),
            "loco": None if f is None or f.loco is None else [round(float(x), 3) for x in f.loco],
            "arms": None if f is None or f.arms is None else [round(float(x), 3) for x in np.asarray(f.arms)],
            "command_path": self.stages.summary(),
        }
