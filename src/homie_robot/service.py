"""The robot service: Zenoh in and out around one fixed-rate control loop.

Threads: a receive thread judges each command packet as it arrives (so `t_recv_ns` is
the arrival time, not the next tick); Zenoh's own threads answer lease queries and
liveliness events; the main thread runs the control loop, which is the only code that
touches the backend.
"""

from __future__ import annotations

import collections
import logging
import threading
import time

import msgpack
import numpy as np
import zenoh

from homie_common import qos
from homie_common.keys import RobotKeys, parse_alive, source_instance
from homie_common.lease import LeaseReply, LeaseRequest
from homie_common.profiles import RobotProfile
from homie_common.rate import RateLoop
from homie_common.realtime import RealtimePromoter, current_thread_id, keep_normal_priority
from homie_common.session import ShutdownSignal
from homie_common.state import CommandEcho, RobotState, pack_sim_state
from homie_common.stats import summarize
from homie_robot.backends import BackendReading, RobotBackend
from homie_robot.config import RobotServiceConfig
from homie_robot.controller import Controller
from homie_robot.intake import AcceptedCommand, CommandIntake
from homie_robot.lease import LeaseArbiter
from homie_robot.loco.runner import LocoRunner
from homie_robot.outbox import Outbox
from homie_robot.rtf import RealTimeFactor
from homie_common.clock import clock_id

log = logging.getLogger("homie.robot")
DAMP_PER_S = 20  # damp requests the robot answers per second, from everyone together
RESET_WAIT_S = 2.0  # how long a reset or stand-up request waits for the control loop to carry it out
STANDUP_LIFT_S = 1.0  # simulated seconds the harness holds a robot that was stood up


class PendingReset:
    """A simulator-only request (a task scene's reset, a stand-up), asked for on a Zenoh
    thread and carried out by the control loop (the only code that touches the backend);
    the asker waits for it."""

    def __init__(self, op: str, seed: int | None, source_id: int) -> None:
        self.op, self.seed, self.source_id = op, seed, source_id
        self.done = threading.Event()
        self.error: str | None = None


class TokenBucket:
    """At most `rate` takes a second on average, bursts of up to `rate`."""

    def __init__(self, rate: float) -> None:
        self.rate, self.tokens, self.t = float(rate), float(rate), None

    def take(self, now_s: float) -> bool:
        if self.t is not None:
            self.tokens = min(self.rate, self.tokens + (now_s - self.t) * self.rate)
        self.t = now_s
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


def receive_commands(channel, intake: CommandIntake, stop: threading.Event) -> None:
    """Every packet judged by the intake; nothing a packet holds may end this loop.

    A packet that makes the intake raise (a bug: every field is range-checked) is counted
    as `errors` and dropped, and the loop goes on. Should the channel itself ever raise,
    the loop logs it and starts reading again; meanwhile no packet is accepted, so the
    watchdog holds the robot as for a lost link. Each restart is counted (`rx_restarts`).
    Returns when the channel ends (the session closed) or `stop` is set.
    """
    while not stop.is_set():
        try:
            for sample in channel:
                try:
                    intake.offer(sample.payload.to_bytes(), time.time_ns())
                except Exception:
                    intake.count_error()
            return  # the channel ended: the session closed
        except zenoh.ZError:
            return
        except Exception:
            n = intake.count_restart()
            log.exception("the command receive loop failed (restart %d); reading again", n)
            time.sleep(0.01)


class RobotService:
    def __init__(
        self,
        cfg: RobotServiceConfig,
        profile: RobotProfile,
        backend: RobotBackend,
        session: zenoh.Session,
        shutdown: ShutdownSignal,
        locomotion: LocoRunner | None = None,
    ) -> None:
        self.cfg = cfg
        self.profile = profile
        self.backend = backend
        self.session = session
        self.shutdown = shutdown
        self.keys = RobotKeys(cfg.robot)
        self._lease_events: collections.deque[dict] = collections.deque(maxlen=64)
        self.lease = LeaseArbiter(on_change=self._on_lease_change)
        self.intake = CommandIntake(profile, self.lease, cfg.accept_unauthenticated)
        self.controller = Controller(
            profile, backend, self.intake, self.lease, cfg.safety, cfg.control_hz, cfg.upper_body_max_vel,
            cfg.hand_max_vel, locomotion, cfg.arms_at_physics_rate,
            period_wall_s=1.0 / (cfg.control_hz * cfg.speed), catch_up_s=cfg.arm_catch_up_ms / 1000.0,
        )
        self._ticks = 0
        self._clock_id = clock_id()
        self._rtf = RealTimeFactor() if hasattr(backend, "qpos") else None  # a simulator's only
        self._latency: dict[str, int] = {"n": 0}
        self._damp_budget = TokenBucket(DAMP_PER_S)
        self._reset: PendingReset | None = None
        self._reset_lock = threading.Lock()

    # ---- Zenoh side -------------------------------------------------------------------
    def _declare(self) -> None:
        s, k = self.session, self.keys
        self._token = s.liveliness().declare_token(k.alive("robot", self.cfg.robot))
        self._alive_sub = s.liveliness().declare_subscriber(k.alive_all, self._on_liveliness, history=True)
        self._lease_q = s.declare_queryable(k.lease, self._on_lease_query)
        self._state_pub = qos.STATE.publisher(s, k.state)
        self._lease_pub = s.declare_publisher(k.lease_events)
        # A simulator also publishes its full state, so the video service can render the scene.
        self._sim_pub = qos.STATE.publisher(s, k.sim_state) if hasattr(self.backend, "qpos") else None
        self._outbox = Outbox()  # the control loop hands its messages over; a put never holds it up
        self._cmd_sub = s.declare_subscriber(k.cmd, zenoh.handlers.FifoChannel(1024))
        self._rx = threading.Thread(target=self._receive_loop, name="cmd-rx", daemon=True)
        self._rx.start()

    def _receive_loop(self) -> None:
        receive_commands(self._cmd_sub, self.intake, self.shutdown.event)



    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)  # the full key: another role's token with the holder's id is another token
        who = parse_alive(key)
        if who is not None and who[1] == "video":
            return  # a camera, not a source: it can neither hold the lease nor ask for damping
        if sample.kind == zenoh.SampleKind.PUT:
            self.lease.token_appeared(key)
        else:
            self.lease.token_gone(key, time.monotonic_ns())

    def _on_lease_change(self, lease: LeaseArbiter, why: str) -> None:
        # Called under the arbiter's lock from a Zenoh thread: record only, publish in the loop.
        log.info("lease: %s (holder %s, epoch %d)", why, lease.holder, lease.epoch)
        self._lease_events.append(
            {"holder": lease.holder, "epoch": lease.epoch, "name": lease.holder_name, "why": why, "t_ns": time.time_ns()}
        )

    def _on_lease_query(self, query: zenoh.Query) -> None:
        try:
            payload = query.payload
            req = LeaseRequest.from_bytes(payload.to_bytes() if payload is not None else b"")
        except ValueError as exc:
            self.lease.counters.malformed += 1
            reply = LeaseReply(False, self.lease.holder, self.lease.epoch, f"bad request: {exc}")
        else:
            reply = self._handle_lease(req)
        query.reply(query.key_expr, reply.to_bytes())

    def _handle_lease(self, req: LeaseRequest) -> LeaseReply:
        if req.op in ("reset", "standup"):
            return self._handle_reset(req)
        if req.op in ("engage", "damp"):
            lease = self.lease
            sup = self.controller.supervisor
            if req.op == "damp":
                # Anyone who can be seen may stop the robot, as anyone near a machine may press
                # its e-stop: a second operator watching must not need the lease. Only the
                # holder re-engages. Seen: a liveliness token for the source; and at most
                # DAMP_PER_S requests a second in all, so a storm of them costs the loop nothing.
                if source_instance(req.source_id) not in lease.alive:
                    lease.counters.refused += 1
                    return LeaseReply(False, lease.holder, lease.epoch,
                                      "damp needs a liveliness token for its source (homie/<robot>/alive/<role>/<id>)")
                if not self._damp_budget.take(time.monotonic()):
                    lease.counters.refused += 1
                    return LeaseReply(False, lease.holder, lease.epoch, f"more than {DAMP_PER_S} damp requests a second")
                who = "the holder" if lease.is_holder(req.source_id) else "a non-holder"
                sup.request_damping(f"damping requested by source {req.source_id} ({who}, {req.name or 'unnamed'})")
                log.warning("damping requested by source %d (%s)", req.source_id, req.name)
                return LeaseReply(True, lease.holder, lease.epoch, None, lease.holder_name or None)
            if not lease.proves_holder(req):
                lease.counters.refused += 1
                return LeaseReply(False, lease.holder, lease.epoch, "only the lease holder may engage (id and lease secret)")
            if sup.mode == "damping" and self.controller.lying():
                # Engaging would put a robot on the floor into hold, and the fall detector back in damping.
                return LeaseReply(False, lease.holder, lease.epoch, "the robot is lying down: " + (
                    "stand it up first (Stand up on the page, or `homie-cockpit lease standup`)"
                    if hasattr(self.backend, "stand_up") else "stand it up by hand first (docs/g1.md, after a fall)"))
            ok = sup.request_engage()
            reason = None if ok else f"nothing to re-engage: mode is {sup.mode}"
            return LeaseReply(ok, lease.holder, lease.epoch, reason, lease.holder_name or None)
        return self.lease.handle(req, time.monotonic_ns())

    def _handle_reset(self, req: LeaseRequest) -> LeaseReply:
        lease = self.lease
        if req.op == "reset" and getattr(self.backend, "task_status", lambda: None)() is None:
            return LeaseReply(False, lease.holder, lease.epoch,
                              "reset is for simulated task scenes (homie-robot --sim --scene pick-place or squat-pick)")
        if req.op == "standup" and not hasattr(self.backend, "stand_up"):
            return LeaseReply(False, lease.holder, lease.epoch,
                              "standup is for the simulated robot; a real G1 is stood up by hand (docs/g1.md, after a fall)")
        if not lease.proves_holder(req):
            lease.counters.refused += 1
            what = "reset the scene" if req.op == "reset" else "stand the robot up"
            return LeaseReply(False, lease.holder, lease.epoch, f"only the lease holder may {what} (id and lease secret)")
        pending = PendingReset(req.op, req.seed, req.source_id)
        with self._reset_lock:
            self._reset = pending
        if not pending.done.wait(RESET_WAIT_S):
            return LeaseReply(False, lease.holder, lease.epoch, f"the control loop did not reset within {RESET_WAIT_S:g} s")
        return LeaseReply(pending.error is None, lease.holder, lease.epoch, pending.error, lease.holder_name or None)

    def _apply_reset(self, pending: PendingReset) -> None:
        try:
            if pending.op == "standup":
                self.backend.stand_up(STANDUP_LIFT_S)
                why = f"stood up by source {pending.source_id}: harness for {STANDUP_LIFT_S:g} s, then the legs' policy"
            else:
                task = self.backend.reset_episode(pending.seed)
                why = f"scene reset by source {pending.source_id}: episode {task.episode}, seed {task.seed}"
        except ValueError as exc:
            pending.error = str(exc)
        else:
            self.controller.restart(why, time.monotonic_ns())
            log.info(why)
        pending.done.set()

    # ---- control loop -----------------------------------------------------------------
    def run(self) -> None:
        self._declare()
        # Communication threads preempt the physics; the control thread itself stays normal.
        keep_normal_priority(current_thread_id())
        self._realtime = RealtimePromoter(self.cfg.rt_priority)
        self._realtime.refresh()
        loop = RateLoop(self.cfg.control_hz * self.cfg.speed, stop=self.shutdown.event)
        self._loop = loop
        try:
            while loop.wait():
                self.tick()
        finally:
            self._outbox.close()

    def tick(self) -> None:
        with self._reset_lock:
            pending, self._reset = self._reset, None
        if pending is not None:
            self._apply_reset(pending)
        latest, counters = self.controller.tick(time.monotonic_ns())
        sup = self.controller.supervisor
        if sup.changed:  # every change of mode in the log too: it is all there is when nobody can see the state
            log.info("mode %s: %s", sup.mode, sup.reason)
        while self._lease_events:
            self._outbox.put(self._lease_pub, msgpack.packb(self._lease_events.popleft()))
        self._publish(self.controller.reading, latest, counters)
        if self._sim_pub is not None:
            world = getattr(self.backend, "sim_world", None)  # a shared world says which, so renderers rebuild it
            task = getattr(self.backend, "task_status", lambda: None)()
            self._outbox.put(self._sim_pub, pack_sim_state(time.time_ns(), self.controller.reading.sim_time,
                                                           self.backend.qpos(), world, task))
        self._ticks += 1

    def _publish(self, r: BackendReading, latest: AcceptedCommand | None, counters: dict) -> None:
        now = time.time_ns()
        sup, lease = self.controller.supervisor, self.lease
        counters["watchdog_trips"] = sup.watchdog_trips
        counters["engage_blocks"] = sup.engage_blocks
        loco = self.controller.locomotion
        counters["policy_bad_outputs"] = loco.bad_outputs if loco is not None else 0
        counters["nonfinite_targets"] = self.controller.nonfinite_targets
        counters["applied"] = self.controller.applied_packets  # accepted packets whose targets reached the PD
        counters["missed"] = self.controller.missed_packets  # the driver's packets between those that did not
        counters["lease"] = vars(lease.counters).copy()
        once_a_second = self._ticks % max(1, int(self.cfg.control_hz)) == 0
        samples_us = applied_us = None
        if once_a_second:
            self._realtime.refresh()
            drained = self.intake.drain_latency()
            self._latency = summarize(drained)
            samples_us = np.clip(drained // 1000, -(2**31), 2**31 - 1).astype("<i4")  # a skewed clock saturates
            applied_us = np.clip(self.controller.applied_log.drain() // 1000, -(2**31), 2**31 - 1).astype("<i4")
        echo = None
        if latest is not None:
            p = latest.packet
            echo = CommandEcho(p.seq, p.source_id, p.t_send_ns, latest.t_recv_ns, latest.t_validated_ns, latest.t_applied_ns)
        stats = self._loop.stats
        loop = {"ticks": stats.ticks, "overruns": stats.overruns, "max_late_us": stats.max_late_ns // 1000,
                "sim_time_ms": int(r.sim_time * 1000)}
        rtf = self._rtf.update(time.monotonic(), r.sim_time) if self._rtf is not None else None
        if rtf is not None:
            loop["rtf"] = round(rtf, 3)
        state = RobotState(
            robot=self.cfg.robot,
            t_ns=now,
            mode=sup.mode,
            reason=sup.reason,
            joint_names=self.profile.joint_names if once_a_second else None,
            q=r.q,
            dq=r.dq,
            q_target=self.controller.shaper.current,
            imu_quat=r.imu_quat,
            imu_gyro=r.imu_gyro,
            base_height=r.base_height,
            base_vel=r.base_lin_vel,
            cmd=echo,
            lease_holder=lease.holder,
            lease_epoch=lease.epoch,
            lease_name=lease.holder_name,
            lease_auto=lease.holder_auto,
            engage_error=sup.engage_error if sup.mode == "engage_blocked" else None,
            loco=self.controller.loco,
            counters=counters,
            latency=self._latency,
            latency_samples_us=samples_us,
            applied_samples_us=applied_us,
            loop=loop,
            clock_id=self._clock_id,
        )
        self._outbox.put(self._state_pub, state.to_bytes())
