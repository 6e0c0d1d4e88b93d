"""π_auto's 10 Hz loop as deployed: inference time per step and the loop's overruns.

    python bench/bench_policy_loop.py [--checkpoint artifacts/pi_auto/pick-place] [--seconds 30]
        [--json bench/results/policy_loop.json]

Runs the real stack on this machine (`homie-robot --sim --scene pick-place`, the head
camera through `homie-video --source sim`, and `homie-policy` with one torch thread), so
the inference competes for the CPU with the simulator and the renderer, as on a
one-computer setup. Reports the inference percentiles (image resize, colour conversion
and the network, per 10 Hz step) and how many steps started more than one period late.
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe, machine_info  # noqa: E402

from homie_policy.simstack import ROBOT, SimStack, exe  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", type=Path, default=ROOT / "artifacts" / "pi_auto" / "pick-place")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    logs = Path("/tmp") / f"bench_policy_loop.{int(time.time())}"
    figures = logs / "policy.json"
    with SimStack("pick-place", logs, free_port(), seed=90000) as stack:
        stack.start()
        policy = stack.spawn("policy", [exe("homie-policy"), "--checkpoint", str(a.checkpoint), "--robot", ROBOT,
                                        "--connect", stack.endpoint, "--reset-scene", "90000",
                                        "--duration", str(a.seconds), "--json", str(figures)])
        rc = stack.finish(policy, a.seconds + 60)
    if rc != 0 or not figures.exists():
        sys.exit(f"homie-policy exited {rc}: see {logs / 'policy.log'}")
    d = json.loads(figures.read_text())
    info = machine_info()
    result = {"machine": info, "checkpoint": a.checkpoint.name, "seconds": a.seconds,
              "inferences": d["inferences"], "inference_ms": d["inference_ms"],
              "overruns": d["inference_overruns"], "packets_sent": d.get("sent")}
    print(f"Machine: {describe(info)}")
    print(f"π_auto loop, {a.seconds:g} s beside the simulator and the renderer: {d['inferences']} inferences, "
          f"p50 {d['inference_ms']['p50']:.1f} ms, p99 {d['inference_ms']['p99']:.1f} ms, "
          f"{d['inference_overruns']} overruns of the 10 Hz schedule")
    if a.json:
        a.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
