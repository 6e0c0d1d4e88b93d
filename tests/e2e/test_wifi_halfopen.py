"""A link that fades one way before it drops: the robot's side of the Zenoh transport
expires and its goodbye is lost, the cockpit's never does, and the links come back into
the cockpit's old transport while the robot has opened a new one (homie_drive/halfopen.py).

Before the cockpit moved to a new session on the signs of it, the robot then refused every
acquire for want of the cockpit's liveliness token (or heard none of its commands) and held
for good with every link up, from the first such gap in every run tried without the move.
Each gap here must end with the robot driving again; how long it takes is printed, not asserted.
"""

from __future__ import annotations

import time

import pytest

from tests.e2e.wifi_rig import WifiRig, recent, wait_mode

pytestmark = pytest.mark.e2e
# (cockpit -> robot cut alone, then both ways) in seconds: the robot's side expires (1 s
# link lease) while its goodbye cannot cross; the cockpit's side never goes 1 s unheard.
GAPS = [(0.9, 0.35), (0.8, 0.5), (0.9, 0.35), (0.8, 0.5)]
BACK_S = 30.0  # the budget for driving again: a move waits for the refusal that shows it


def test_a_half_open_link_is_mended_and_the_robot_drives_again(make_link, tmp_path):
    link = make_link("wifi-good", seed=5)
    rig = WifiRig(link, tmp_path)
    back_s = []
    try:
        assert wait_mode(rig.states, "teleop", 0, timeout=60), rig.log_tail("robot")
        time.sleep(2.0)
        for i, (one_way, both) in enumerate(GAPS):
            t0 = time.time_ns()
            link.cut(True, "c2r")
            time.sleep(one_way)
            link.cut(True)
            time.sleep(both)
            link.cut(False)
            t_heal = time.time_ns()
            back = wait_mode(rig.states, "teleop", t_heal, timeout=BACK_S)
            assert back is not None, (f"gap {i} ({one_way} s one way, {both} s both): the robot never drove again; "
                                      f"{recent(rig.states, t0)}\ncockpit log:\n{rig.log_tail('cockpit')}")
            back_s.append((back["t_ns"] - t_heal) / 1e9)
            time.sleep(1.0)
    finally:
        rig.stop()
    print("driving again after each half-open gap (s): " + ", ".join(f"{x:.1f}" for x in back_s))
