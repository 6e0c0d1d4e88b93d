"""UDP probes run inside a namespace: `python udp_probe.py echo|ping|blast|sink ...`.

Standard library only, so `ip netns exec NS python udp_probe.py` starts fast. Each
packet carries a sequence number and the sender's CLOCK_MONOTONIC, which is shared by
all namespaces of one host, so the sink can measure one-way delay directly. Results are
one JSON object on stdout; servers print `ready` first, once bound.
"""

from __future__ import annotations

import argparse
import json
import select
import socket
import struct
import sys
import time

HEADER = struct.Struct("!IQ")  # seq, send time (monotonic ns)


def _addr(text: str) -> tuple[str, int]:
    host, port = text.rsplit(":", 1)
    return host, int(port)


def _packet(seq: int, size: int) -> bytes:
    head = HEADER.pack(seq, time.monotonic_ns())
    return head + bytes(max(size - len(head), 0))


def _ready() -> None:
    print("ready", flush=True)


def echo(args: argparse.Namespace) -> dict:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(_addr(args.bind))
    _ready()
    end = time.monotonic() + args.max_seconds
    n = 0
    while time.monotonic() < end:
        r, _, _ = select.select([s], [], [], 0.2)
        if r:
            data, peer = s.recvfrom(65535)
            s.sendto(data, peer)
            n += 1
    return {"echoed": n}


def ping(args: argparse.Namespace) -> dict:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setblocking(False)
    to = _addr(args.to)
    replies: list[list[float]] = []
    start = time.monotonic()
    seq = 0
    deadline = start + args.count * args.interval + args.wait
    while True:
        now = time.monotonic()
        if seq < args.count and now >= start + seq * args.interval:
            s.sendto(_packet(seq, args.size), to)
            seq += 1
            continue
        if seq >= args.count and now >= deadline:
            break
        nxt = start + seq * args.interval if seq < args.count else deadline
        r, _, _ = select.select([s], [], [], max(nxt - now, 0.0))
        while r:
            try:
                data = s.recv(65535)
            except BlockingIOError:
                break
            got, sent_ns = HEADER.unpack_from(data)
            replies.append([got, (time.monotonic_ns() - sent_ns) / 1e6])
    return {"sent": seq, "replies": replies}


def blast(args: argparse.Namespace) -> dict:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    to = _addr(args.to)
    start = time.monotonic()
    for seq in range(args.count):
        due = start + seq * args.interval
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        s.sendto(_packet(seq, args.size), to)
    return {"sent": args.count, "seconds": time.monotonic() - start}


def sink(args: argparse.Namespace) -> dict:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    s.bind(_addr(args.bind))
    _ready()
    seqs: list[int] = []
    owd: list[float] = []
    nbytes = 0
    first = last = 0.0
    end = time.monotonic() + args.max_seconds
    while True:
        now = time.monotonic()
        limit = end if not seqs else min(end, last + args.idle)
        if now >= limit:
            break
        r, _, _ = select.select([s], [], [], limit - now)
        if not r:
            continue
        data = s.recv(65535)
        t = time.monotonic()
        seq, sent_ns = HEADER.unpack_from(data)
        if not seqs:
            first = t
        last = t
        seqs.append(seq)
        owd.append((time.monotonic_ns() - sent_ns) / 1e6)
        nbytes += len(data)
    return {"count": len(seqs), "seqs": seqs, "owd_ms": owd, "bytes": nbytes, "span_s": last - first}


def main() -> None:
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="mode", required=True)
    e = sub.add_parser("echo")
    e.add_argument("--bind", required=True)
    e.add_argument("--max-seconds", type=float, default=60)
    for name in ("ping", "blast"):
        c = sub.add_parser(name)
        c.add_argument("--to", required=True)
        c.add_argument("--count", type=int, required=True)
        c.add_argument("--interval", type=float, required=True)
        c.add_argument("--size", type=int, default=64)
        c.add_argument("--wait", type=float, default=0.5)
    k = sub.add_parser("sink")
    k.add_argument("--bind", required=True)
    k.add_argument("--idle", type=float, default=0.5)
    k.add_argument("--max-seconds", type=float, default=20)
    args = p.parse_args()
    result = {"echo": echo, "ping": ping, "blast": blast, "sink": sink}[args.mode](args)
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
