"""An independent G1 client: Unitree's Python SDK only, no homie code.

`python sdk_client.py DOMAIN IFACE SECONDS MOTOR TARGET` reads rt/lowstate for SECONDS,
then for as long again holds motor MOTOR at TARGET with rt/lowcmd (every other motor at its
measured position, the same gains on all), echoing mode_machine and sealing each command
with the SDK's CRC; prints one JSON line: the state rate, the motor's first and last
position, and the mode_machine it saw.
"""

import json
import sys
import threading
import time

from unitree_sdk2py.core.channel import ChannelFactoryInitialize, ChannelPublisher, ChannelSubscriber
from unitree_sdk2py.idl.default import unitree_hg_msg_dds__LowCmd_
from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_, LowState_
from unitree_sdk2py.utils.crc import CRC


def main() -> None:
    domain, iface, seconds, motor, target = int(sys.argv[1]), sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5])
    ChannelFactoryInitialize(domain, iface)
    lock, seen = threading.Lock(), {"n": 0, "state": None}

    def on_state(msg: LowState_) -> None:
        with lock:
            seen["n"] += 1
            seen["state"] = msg

    sub = ChannelSubscriber("rt/lowstate", LowState_)
    sub.Init(on_state, 10)
    deadline = time.time() + 10
    while seen["state"] is None and time.time() < deadline:
        time.sleep(0.01)
    with lock:
        n0, t0 = seen["n"], time.perf_counter()
    time.sleep(seconds)
    with lock:
        rate = (seen["n"] - n0) / (time.perf_counter() - t0)
        state = seen["state"]
    first = state.motor_state[motor].q
    hold = [state.motor_state[i].q for i in range(29)]
    pub = ChannelPublisher("rt/lowcmd", LowCmd_)
    pub.Init()
    cmd, crc = unitree_hg_msg_dds__LowCmd_(), CRC()
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        with lock:
            cmd.mode_machine = seen["state"].mode_machine
        for i in range(29):
            c = cmd.motor_cmd[i]
            c.mode, c.q, c.dq, c.tau, c.kp, c.kd = 1, (target if i == motor else hold[i]), 0.0, 0.0, 60.0, 2.0
        cmd.crc = crc.Crc(cmd)
        pub.Write(cmd)
        time.sleep(0.002)
    with lock:
        last, mode_machine = seen["state"].motor_state[motor].q, seen["state"].mode_machine
    print(json.dumps({"lowstate_hz": rate, "first_q": first, "last_q": last, "mode_machine": mode_machine}), flush=True)


if __name__ == "__main__":
    main()
