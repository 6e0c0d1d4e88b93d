"""The robot's control loop under a flood of malformed packets, beside a valid 250 Hz stream.

    python bench/bench_flood.py [--rate 4000] [--duration 10] [--kind mac|crc] [--policy none] [--json bench/results/flood.json]

A `homie-robot --sim` runs its 50 Hz loop (on the shipped π_loco unless `--policy none`);
this process holds the lease and sends valid (tagged) packets at 250 Hz, and from a second
session floods `homie/g1a/cmd` with packets the robot must refuse: by default forgeries in
the holder's name with a guessed secret, the costliest kind to refuse (they pass every
check but the tag, so each costs a BLAKE2s), or with `--kind crc` plain packets that fail
the CRC. Every rejected packet must cost the loop nothing it needs: the figure is the loop
rate (ticks per wall second, from the state's `loop.ticks`) before and during the flood,
and how many of the flood were counted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from homie_common import qos  # noqa: E402
from homie_common.keys import RobotKeys, source_instance  # noqa: E402
from homie_common.lease import LeaseReply, LeaseRequest  # noqa: E402
from homie_common.packet import ALL_VALID, CommandPacket, encode  # noqa: E402
from homie_common.profiles import load_profile  # noqa: E402
from homie_common.session import ZenohOptions, open_session  # noqa: E402

from bench.machine import describe, machine_info  # noqa: E402
from tests.conftest import free_port  # noqa: E402
from tests.e2e.procs import StateRecorder, robot  # noqa: E402

SOURCE = 77


def loop_rate(rec: StateRecorder, seconds: float) -> float:
    first = rec.latest()
    t0 = time.monotonic()
    time.sleep(seconds)
    last = rec.latest()
    return (last.loop["ticks"] - first.loop["ticks"]) / (time.monotonic() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rate", type=float, default=4000.0, help="malformed packets per second (default 4000)")
    ap.add_argument("--duration", type=float, default=10.0, help="seconds of flood (default 10)")
    ap.add_argument("--kind", choices=("mac", "crc"), default="mac", help="what the flood is made of (default mac)")
    ap.add_argument("--policy", default=None, help="the robot's --policy (default: the shipped π_loco)")
    ap.add_argument("--json", type=Path, metavar="FILE")
    args = ap.parse_args()
    g1 = load_profile("g1")
    port = free_port()
    log = Path("/tmp/bench_flood_robot.log")
    proc = robot(port, log, *(["--policy", args.policy] if args.policy else []))
    rec = StateRecorder(port)
    flood_session = open_session(ZenohOptions(connect=[f"tcp/127.0.0.1:{port}"]))
    try:
        rec.wait_ready(proc, timeout=300)
        keys = RobotKeys("g1a")
        token = rec.session.liveliness().declare_token(keys.alive("cockpit", source_instance(SOURCE)))
        for _ in range(100):
            reply = next(iter(rec.session.get(keys.lease, payload=LeaseRequest("acquire", SOURCE, "bench").to_bytes())))
            lease = LeaseReply.from_bytes(reply.ok.payload.to_bytes())
            if lease.ok:
                break
            time.sleep(0.1)
        pub = qos.COMMAND.publisher(rec.session, keys.cmd)
        bad_pub = qos.COMMAND.publisher(flood_session, keys.cmd)
        pose = g1.default_pose
        seq = [0]
        stop = [False]

        def valid_stream() -> None:
            while not stop[0]:
                seq[0] += 1
                pub.put(encode(CommandPacket(int(ALL_VALID), SOURCE, lease.epoch, seq[0], time.time_ns(),
                                             (0.0, 0.0, 0.0, 0.74), tuple(pose[g1.arm_idx]), g1.hands_to_wire(pose[g1.hand_idx])),
                               lease.secret))
                time.sleep(0.004)

        import threading

        threading.Thread(target=valid_stream, daemon=True).start()
        time.sleep(2.0)
        before = loop_rate(rec, 5.0)
        if args.kind == "crc":
            bad = bytearray(encode(CommandPacket(int(ALL_VALID), 9, 0, 1, 0)))
            bad[-1] ^= 0xFF  # the CRC fails
            bad = bytes(bad)
        else:  # the holder's id and epoch, far ahead in seq, tagged with a guessed secret
            bad = encode(CommandPacket(int(ALL_VALID), SOURCE, lease.epoch, 2**31, 0, (0.0, 0.0, 0.0, 0.74)), os.urandom(16))
        rejected0 = sum(rec.latest().counters["rejected"].values())
        t0 = time.monotonic()
        sent = 0
        first = rec.latest()
        while (now := time.monotonic()) - t0 < args.duration:
            due = int((now - t0) * args.rate)
            while sent < due:
                bad_pub.put(bad)
                sent += 1
            time.sleep(0.001)
        elapsed = time.monotonic() - t0
        last = rec.latest()
        during = (last.loop["ticks"] - first.loop["ticks"]) / elapsed
        time.sleep(1.0)
        counted = sum(rec.latest().counters["rejected"].values()) - rejected0
        stop[0] = True
        token.undeclare()
        result = {"machine": machine_info(), "policy": args.policy or "shipped", "kind": args.kind, "flood_rate": sent / elapsed,
                  "flood_sent": sent, "flood_counted": counted, "loop_hz_before": before, "loop_hz_during": during,
                  "mode_after": rec.latest().mode}
        print(f"loop {before:.1f} Hz before, {during:.1f} Hz during {sent / elapsed:.0f} {args.kind} packets/s "
              f"({counted} of {sent} counted as rejected); mode after: {result['mode_after']}; {describe(machine_info())}")
        if args.json:
            args.json.write_text(json.dumps(result, indent=2))
        return 0
    finally:
        flood_session.close()
        rec.close()
        proc.stop()


if __name__ == "__main__":
    sys.exit(main())
