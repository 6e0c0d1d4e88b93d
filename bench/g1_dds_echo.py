"""A G1 controller that answers every rt/lowstate at once: the round-trip probe of bench_g1_dds.py.

    python bench/g1_dds_echo.py DOMAIN SECONDS OUT.json

On each state it writes an rt/lowcmd whose motor 0 target is the state's tick (kp 0: no
torque), so the simulator's trace tells when the answer to each state reached its PD.
Written with homie's DDS layer (homie_robot.g1dds), as the unitree backend is.
"""

from __future__ import annotations

import json
import resource
import sys
import threading
import time

from homie_robot.g1dds import messages as m
from homie_robot.g1dds.topics import LOWCMD, LOWSTATE
from homie_robot.g1dds.transport import DdsNode


def main() -> None:
    domain, seconds, out = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
    node = DdsNode(domain, "lo")
    pub = node.writer(LOWCMD, "LowCmd_")
    cmd = m.LOW_CMD.new()
    log: list[tuple[int, int, int]] = []  # (tick, arrived ns, answered ns)
    lock = threading.Lock()

    def on_state(data: bytes, t_ns: int) -> None:
        tick = int(m.LOW_STATE.parse(data).get("tick")[0])
        cmd.set_at("motor_cmd.q", [0], float(tick))
        pub.write(m.seal(cmd).tobytes())
        with lock:
            log.append((tick, t_ns, time.monotonic_ns()))

    node.reader(LOWSTATE, "LowState_", on_state)
    while not log:
        time.sleep(0.01)
    u0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
    time.sleep(seconds)
    u1, t1 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
    with lock:
        got = list(log)
    node.close()
    cpu = (u1.ru_utime + u1.ru_stime - u0.ru_utime - u0.ru_stime) / (t1 - t0)
    json.dump({"log": got, "cpu_core_fraction": cpu}, open(out, "w"))


if __name__ == "__main__":
    main()
