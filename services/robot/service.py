"""The robot service: Zenoh in and out around one fixed-rate control loop.

Threads: a receive thread judges each command packet as it arrives (so `t_recv_ns` is
the arrival time, not the next tick); Zenoh's own threads answer lease queries and
liveliness events; the main thread runs the control loop, which is the only code that
touches the backend.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np
import zenoh

from homie_common import qos
from homie_common.keys import RobotKeys, instance_of
from homie_common.lease import LeaseReply, LeaseRequest
from homie_common.packet import Flag
from homie_common.profiles import RobotProfile
from homie_common.rate import RateLoop
from homie_common.realtime import RealtimePromoter, current_thread_id
from homie_common.session import ShutdownSignal
from homie_common.state import CommandEcho, RobotState
from homie_common.stats import summarize
from homie_robot.backends import BackendReading, RobotBackend
from homie_robot.config import RobotServiceConfig
from homie_robot.intake import AcceptedCommand, CommandIntake
from homie_robot.lease import LeaseArbiter
from homie_robot.supervisor import Supervisor
from homie_robot.targets import TargetShaper

log = logging.getLogger("homie.robot")


class RobotService:
    def __init__(
        self,
        cfg: RobotServiceConfig,
        profile: RobotProfile,
        backend: RobotBackend,
        session: zenoh.Session,
        shutdown: ShutdownSignal,
    ) -> None:
        self.cfg = cfg
        self.profile = profile
        self.backend = backend
        self.session = session
        self.shutdown = shutdown
        self.keys = RobotKeys(cfg.robot)
        self.lease = LeaseArbiter()
        self.intake = CommandIntake(profile, self.lease)
        self.supervisor = Supervisor(watchdog_ns=int(cfg.watchdog_s * 1e9))
        self.shaper = TargetShaper(profile, cfg.upper_body_max_vel, cfg.hand_max_vel)
        self.loco = np.array([0.0, 0.0, 0.0, profile.loco.default_height])
        self.dt = 1.0 / cfg.control_hz
        self._applied: AcceptedCommand | None = None
        self._damping_kp = np.zeros(len(profile.joints))
        self._ticks = 0
        self._latency: dict[str, int] = {"n": 0}

    # ---- Zenoh side -------------------------------------------------------------------
    def _declare(self) -> None:
        s, k = self.session, self.keys
        self._token = s.liveliness().declare_token(k.alive("robot", self.cfg.robot))
        self._alive_sub = s.liveliness().declare_subscriber(k.alive_all, self._on_liveliness, history=True)
        self._lease_q = s.declare_queryable(k.lease, self._on_lease_query)
        self._state_pub = qos.STATE.publisher(s, k.state)
        self._cmd_sub = s.declare_subscriber(k.cmd, zenoh.handlers.FifoChannel(1024))
        self._rx = threading.Thread(target=self._receive_loop, name="cmd-rx", daemon=True)
        self._rx.start()

    def _receive_loop(self) -> None:
        intake = self.intake
        try:
            for sample in self._cmd_sub:
                intake.offer(sample.payload.to_bytes(), time.time_ns())
        except zenoh.ZError:
            pass  # the session closed: the subscriber's channel ends
        except Exception:  # never let a receive bug die silently
            log.exception("command receive loop failed")
            self.shutdown.set()

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        instance = instance_of(str(sample.key_expr))
        if sample.kind == zenoh.SampleKind.PUT:
            self.lease.token_appeared(instance)
        elif self.lease.token_gone(instance):
            log.warning("lease holder %s lost its liveliness token: lease lapsed (epoch %d)", instance, self.lease.epoch)

    def _on_lease_query(self, query: zenoh.Query) -> None:
        try:
            payload = query.payload
            req = LeaseRequest.from_bytes(payload.to_bytes() if payload is not None else b"")
        except ValueError as exc:
            reply = LeaseReply(False, self.lease.holder, self.lease.epoch, f"bad request: {exc}")
        else:
            before = (self.lease.holder, self.lease.epoch)
            reply = self.lease.handle(req)
            if (reply.holder, reply.epoch) != before:
                log.info("lease %s by %s: holder %s, epoch %d", req.op, req.source_id, reply.holder, reply.epoch)
        query.reply(query.key_expr, reply.to_bytes())

    # ---- control loop -----------------------------------------------------------------
    def run(self) -> None:
        self._declare()
        # Communication threads preempt the physics; the control thread itself stays normal.
        self._realtime = RealtimePromoter(self.cfg.rt_priority, exclude={current_thread_id()})
        self._realtime.refresh()
        loop = RateLoop(self.cfg.control_hz * self.cfg.speed, stop=self.shutdown.event)
        self._loop = loop
        while loop.wait():
            self.tick()

    def tick(self) -> None:
        latest, counters = self.intake.snapshot()
        mode = self.supervisor.update(latest, time.monotonic_ns())
        if latest is not None and latest is not self._applied and self.supervisor.driving:
            self._apply(latest)
        if mode != "teleop" and mode != "auto":
            self.loco[:3] = 0.0  # hold, idle, damping: no motion command
        targets = self.shaper.step(self.dt)
        kp = self._damping_kp if mode == "damping" else self.profile.kp
        self.backend.set_targets(targets, kp, self.profile.kd)
        self.backend.step(self.dt)
        self._publish(self.backend.read(), latest, counters)
        self._ticks += 1

    def _apply(self, cmd: AcceptedCommand) -> None:
        p, pr = cmd.packet, self.profile
        if p.has(Flag.ARMS_VALID):
            self.shaper.set_desired(pr.arm_idx, cmd.arms)
        if p.has(Flag.HANDS_VALID):
            self.shaper.set_desired(pr.hand_idx, cmd.hands)
        if p.has(Flag.WAIST_VALID):
            self.shaper.set_desired(pr.waist_yaw_idx, cmd.waist_yaw)
        if p.has(Flag.LOCO_VALID):
            self.loco[:] = cmd.loco
        self._applied = cmd

    def _publish(self, r: BackendReading, latest: AcceptedCommand | None, counters: dict) -> None:
        now = time.time_ns()
        counters["watchdog_trips"] = self.supervisor.watchdog_trips
        once_a_second = self._ticks % max(1, int(self.cfg.control_hz)) == 0
        samples_us = None
        if once_a_second:
            self._realtime.refresh()
            drained = self.intake.drain_latency()
            self._latency = summarize(drained)
            samples_us = (drained // 1000).astype("<i4")
        echo = None
        if latest is not None:
            p = latest.packet
            echo = CommandEcho(p.seq, p.source_id, p.t_send_ns, latest.t_recv_ns)
        stats = self._loop.stats
        state = RobotState(
            robot=self.cfg.robot,
            t_ns=now,
            mode=self.supervisor.mode,
            reason=self.supervisor.reason,
            joint_names=self.profile.joint_names if once_a_second else None,
            q=r.q,
            dq=r.dq,
            q_target=self.shaper.current,
            imu_quat=r.imu_quat,
            imu_gyro=r.imu_gyro,
            base_height=r.base_height,
            cmd=echo,
            lease_holder=self.lease.holder,
            lease_epoch=self.lease.epoch,
            counters=counters,
            latency=self._latency,
            latency_samples_us=samples_us,
            loop={"ticks": stats.ticks, "overruns": stats.overruns, "sim_time_ms": int(r.sim_time * 1000)},
        )
        self._state_pub.put(state.to_bytes())
