"""Codec speed: encode and decode of one 128-byte command packet, in µs per packet.

    python bench/bench_codec.py [--n 200000] [--json bench/results/codec.json]

Prints the best and median of several repeats (the best is the least disturbed by other
load on a shared machine).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe, machine_info  # noqa: E402

from homie_common.packet import ALL_VALID, CommandPacket, decode, encode  # noqa: E402


def per_op_us(fn, arg, n: int, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t = time.perf_counter_ns()
        for _ in range(n):
            fn(arg)
        out.append((time.perf_counter_ns() - t) / n / 1000)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    p = CommandPacket(
        flags=int(ALL_VALID), source_id=7, lease_epoch=1, seq=1, t_send_ns=time.time_ns(),
        loco=(0.3, 0.0, 0.1, 0.74), arms=tuple(0.05 * i for i in range(14)), hands=(30000,) * 14, waist_yaw=0.1,
    )
    b = encode(p)
    enc = per_op_us(encode, p, a.n, a.repeats)
    dec = per_op_us(decode, b, a.n, a.repeats)
    info = machine_info()
    result = {
        "machine": info,
        "encode_us": {"best": min(enc), "median": statistics.median(enc)},
        "decode_us": {"best": min(dec), "median": statistics.median(dec)},
        "n": a.n,
        "repeats": a.repeats,
    }
    print(f"machine: {describe(info)}")
    print(f"encode: best {min(enc):.2f} us, median {statistics.median(enc):.2f} us per packet (target <= 5)")
    print(f"decode: best {min(dec):.2f} us, median {statistics.median(dec):.2f} us per packet (target <= 5)")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
