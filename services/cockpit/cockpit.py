"""The cockpit's sender: take the lease, then send one packet per tick from the input."""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass

import zenoh

from homie_cockpit.config import CockpitConfig
from homie_cockpit.inputs import InputDevice
from homie_cockpit.lease_client import acquire, lease_request
from homie_cockpit.sender import PacketBuilder
from homie_cockpit.status import StateWatch, StatusLine, format_status
from homie_common import qos
from homie_common.keys import RobotKeys, source_instance
from homie_common.lease import LeaseRequest
from homie_common.profiles import RobotProfile
from homie_common.rate import RateLoop, RateMeter
from homie_common.realtime import RealtimePromoter
from homie_common.session import ShutdownSignal

log = logging.getLogger("homie.cockpit")


@dataclass
class CockpitStats:
    source_id: int
    epoch: int
    sent: int
    first_send_ns: int
    last_send_ns: int
    duration_s: float
    overruns: int
    ended_by: str  # "input" (script done, q), "signal"

    def to_dict(self) -> dict:
        return asdict(self)


def run_cockpit(
    cfg: CockpitConfig,
    profile: RobotProfile,
    device: InputDevice,
    session: zenoh.Session,
    shutdown: ShutdownSignal,
    status: StatusLine | None = None,
) -> CockpitStats:
    keys = RobotKeys(cfg.robot)
    token = session.liveliness().declare_token(keys.alive("cockpit", source_instance(cfg.source_id)))
    watch = StateWatch(session, keys)
    pub = qos.COMMAND.publisher(session, keys.cmd)
    builder = PacketBuilder(profile, cfg.source_id, auto=cfg.auto)
    if cfg.queue_for_lease:
        log.info("waiting for the lease of %s as source %d", cfg.robot, cfg.source_id)
    reply = acquire(
        session, keys, cfg.source_id, cfg.name, cfg.lease_wait_s, shutdown.event, auto=cfg.auto, queue=cfg.queue_for_lease
    )
    builder.epoch = reply.epoch
    log.info("lease acquired on %s: source %d, epoch %d", cfg.robot, cfg.source_id, reply.epoch)

    realtime = RealtimePromoter(cfg.rt_priority)  # the sender loop included: it is the clock
    realtime.refresh()
    loop = RateLoop(cfg.rate_hz, stop=shutdown.event)
    sent, first_ns, last_ns, ended_by = 0, 0, 0, "signal"
    device.start()
    t0 = time.monotonic()
    meter = RateMeter()
    try:
        while loop.wait():
            frame = device.read(time.monotonic() - t0)
            if frame is None:
                ended_by = "input"
                break
            pub.put(builder.build(frame))
            last_ns = time.time_ns()
            first_ns = first_ns or last_ns
            sent += 1
            if sent % 1000 == 0:
                realtime.refresh()  # Zenoh may have started threads since
            if status is not None:
                meter.tick()
                status.show(format_status(meter.rate(), sent, watch.poll(), cfg.source_id))
    finally:
        device.close()
        if status is not None:
            status.end()
        release = lease_request(session, keys, LeaseRequest("release", cfg.source_id, cfg.name), timeout=0.5)
        if release is not None and not release.ok:
            log.warning("lease release refused: %s", release.reason)
        token.undeclare()
    return CockpitStats(
        source_id=cfg.source_id,
        epoch=builder.epoch,
        sent=sent,
        first_send_ns=first_ns,
        last_send_ns=last_ns,
        duration_s=time.monotonic() - t0,
        overruns=loop.stats.overruns,
        ended_by=ended_by,
    )
