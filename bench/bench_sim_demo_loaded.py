"""README command 1's demo (`deploy/launch/sim-demo.sh`) on a loaded machine, N times in a row.

    python bench/bench_sim_demo_loaded.py [--repeat 5] [--load 4] [--json bench/results/sim_demo_loaded.json]

Beside it run `--load` CPU-bound processes (two per core on a 2-core machine, the issue's
load). A run succeeds when the script exits 0 and its cockpit drove the robot: the lease
acquired and the script played to its end. Printed per run: the seconds from start to
the robot's first state (the cockpit's wait) and to the end.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.loaded import repeat_beside_load, report  # noqa: E402
from tests.conftest import free_port  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def one_run(timeout_s: float) -> dict:
    env = {**os.environ, "HOMIE_ENDPOINT": f"tcp/127.0.0.1:{free_port()}"}
    t0 = time.monotonic()
    p = subprocess.Popen([str(ROOT / "deploy/launch/sim-demo.sh")], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         text=True, env=env, start_new_session=True)
    acquired_s = None
    lines = []
    try:
        for line in p.stdout:
            lines.append(line)
            if acquired_s is None and "lease acquired" in line:
                acquired_s = time.monotonic() - t0
            if time.monotonic() - t0 > timeout_s:
                break
        p.wait(timeout=max(1.0, timeout_s - (time.monotonic() - t0)))
    except subprocess.TimeoutExpired:
        pass
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    text = "".join(lines)
    m = re.search(r"sent (\d+) packets in ([\d.]+) s", text)
    ok = p.returncode == 0 and acquired_s is not None and m is not None and "ended by input" in text
    return {"ok": ok, "rc": p.returncode, "to_lease_s": acquired_s, "total_s": round(time.monotonic() - t0, 1),
            "sent": int(m.group(1)) if m else 0, "tail": "" if ok else text[-1500:]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--load", type=int, default=4, help="CPU-bound processes beside it (default 4)")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds one run may take")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    runs = repeat_beside_load(a.repeat, a.load, lambda: one_run(a.timeout), lambda r: (
        f"{'ok' if r['ok'] else 'FAILED'}, lease after {r['to_lease_s'] or float('nan'):.1f} s, done after "
        f"{r['total_s']:.1f} s, {r['sent']} packets"))
    return report("sim-demo", a.load, runs, a.json)


if __name__ == "__main__":
    sys.exit(main())
