"""`homie-robot --sim` start-up: from the command to its first state, and where the time goes.

    python bench/bench_startup.py [--repeat 5] [--json bench/results/startup.json]

Each run starts the robot as a user does and times the first state message; the robot's
own "start-up:" log line splits its part (config, π_loco, backend = the MuJoCo model,
zenoh, the id check); what is left before it is the interpreter and imports, what is left
after it the first control tick. Runs alternate with the compiled-model cache off
(`HOMIE_MODEL_CACHE=off`, every start compiles the XML) and on (warm).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import describe, machine_info  # noqa: E402
from tests.conftest import free_port  # noqa: E402
from tests.e2e.procs import StateRecorder, console_script  # noqa: E402


def one_start(cache: str) -> dict:
    port = free_port()
    log = tempfile.NamedTemporaryFile("w+", suffix=".log", delete=False)
    env = {**os.environ, "HOMIE_MODEL_CACHE": cache}
    rec = StateRecorder(port)
    t0 = time.monotonic()
    p = subprocess.Popen([console_script("homie-robot"), "--sim", "--listen", f"tcp/127.0.0.1:{port}"], stdout=log,
                         stderr=subprocess.STDOUT, env=env, start_new_session=True)
    try:
        while rec.latest() is None and time.monotonic() - t0 < 300 and p.poll() is None:
            time.sleep(0.005)
        first = time.monotonic() - t0
    finally:
        p.terminate()
        p.wait(timeout=30)
        rec.close()
    text = Path(log.name).read_text()
    os.unlink(log.name)
    m = re.search(r"start-up: (.*)", text)
    phases = {k: float(v) for k, v in re.findall(r"(\w+) ([\d.]+) s", m.group(1))} if m else {}
    return {"first_state_s": round(first, 3), "phases_s": phases}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    cache = tempfile.mkdtemp(prefix="homie-model-cache-")
    one_start(cache)  # fill the cache; not counted
    runs: dict[str, list[dict]] = {"compile": [], "cached": []}
    for _ in range(a.repeat):
        for name, where in (("compile", "off"), ("cached", cache)):
            runs[name].append(one_start(where))
    out = {"machine": machine_info(), "repeat": a.repeat}
    for name, rs in runs.items():
        firsts = [r["first_state_s"] for r in rs]
        keys = rs[0]["phases_s"].keys()
        phases = {k: round(statistics.median(r["phases_s"].get(k, 0.0) for r in rs), 3) for k in keys}
        out[name] = {"first_state_s": {"median": round(statistics.median(firsts), 2), "min": min(firsts),
                                       "max": max(firsts)}, "phases_median_s": phases}
        print(f"{name}: first state median {statistics.median(firsts):.2f} s (min {min(firsts):.2f}, max "
              f"{max(firsts):.2f}); {', '.join(f'{k} {v:.2f}' for k, v in phases.items())}")
    print(f"on {describe(machine_info())}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
