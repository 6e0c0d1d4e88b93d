"""Control over the emulated Wi-Fi link: no trip at 3 ± 2 ms / 1 % loss; every cut holds.

Robot and cockpit run in two network namespaces joined by the link emulator (wifi_rig.py).
How soon a cut holds (150 ms worst of 50 here, on the robot's clock) is bench/bench_linkemu.py's.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.e2e.wifi_rig import WifiRig, recent, wait_mode

pytestmark = pytest.mark.e2e
TRIALS = 50
CUT_S = 0.4  # each short cut: 4 watchdog periods, inside the 1 s leases
# A short cut seldom stalls TCP's retransmissions past the 1 s link lease, under load; the
# links then reconnect, sometimes half-open (test_wifi_halfopen.py), and driving again takes
# seconds, not the ramp's 0.3 s. The budget allows for that; how long it takes is not asserted.
REENGAGE_S = 15.0


def test_wifi_good_no_trip_then_every_cut_holds(make_link, tmp_path, g1):
    link = make_link("wifi-good", seed=3)
    rig = WifiRig(link, tmp_path)
    states_log = rig.states
    try:
        start = time.time_ns()
        assert wait_mode(states_log, "teleop", 0, timeout=60), rig.log_tail("robot")
        time.sleep(5.0)  # phase 1: the wifi-good link, no cut (a duration, not a wait: not scaled)
        s = states_log.read()
        steady = [x for x in s if x["t_ns"] > start]
        assert steady[-1]["mode"] == "teleop"
        assert steady[-1]["counters"]["watchdog_trips"] == 0, "watchdog tripped on wifi-good"
        trips_before = steady[-1]["counters"]["watchdog_trips"]

        hold_ms = []
        for trial in range(TRIALS):
            # A cut of a fixed length, shorter than the lease silence and the transport lease
            # (1 s each): healed on time whether or not this process has read the hold yet, so
            # a late read on a loaded machine cannot stretch it into a lapse.
            t_cut = time.time_ns()
            link.cut(True)
            time.sleep(CUT_S)
            link.cut(False)
            t_heal = time.time_ns()
            cut_ms = (t_heal - t_cut) / 1e6
            held = wait_mode(states_log, "hold", t_cut, timeout=2.0)
            assert held is not None and held["t_ns"] <= t_heal, \
                f"trial {trial}: no hold during the {cut_ms:.0f} ms cut; {recent(states_log, t_cut)}"
            # From the last valid command the robot accepted to the state saying hold.
            hold_ms.append((held["t_ns"] - held["cmd"]["t_recv_ns"]) / 1e6)
            assert wait_mode(states_log, "teleop", t_heal, timeout=REENGAGE_S), \
                f"trial {trial}: no re-engage after a {cut_ms:.0f} ms cut; {recent(states_log, t_cut)}"
        hold_states = states_log.read()
        # A gap longer than the lease silence (1 s): the lease lapses, the cockpit takes it back
        # when the link returns, and the robot engages again through the gate.
        link.cut(True)
        time.sleep(1.6)
        link.cut(False)
        t_heal = time.time_ns()
        back = wait_mode(states_log, "teleop", t_heal, timeout=REENGAGE_S)
        assert back is not None, rig.log_tail("cockpit")
        assert back["counters"]["lease"]["lapsed"] >= 1
        states = hold_states
    finally:
        rig.stop()

    # Each cut held, after the last command the robot took (the figure, not a bound: a busy machine stretches it).
    print(f"link cut -> hold: median {np.median(hold_ms):.1f} ms, worst of {TRIALS} {max(hold_ms):.1f} ms")
    assert len(hold_ms) == TRIALS and min(hold_ms) > 0, hold_ms
    # Each heal went through the gate (hold -> engaging -> teleop) and the arm targets did not move while held.
    modes = [x["mode"] for x in states]
    arm = g1.arm_idx
    for i in range(1, len(states)):
        if modes[i - 1] == "hold" and modes[i] not in ("hold", "home"):
            assert modes[i] in ("engaging", "engage_blocked"), f"left hold straight to {modes[i]}"
        if modes[i - 1] == "hold" and modes[i] == "hold":
            moved = np.abs(np.array(states[i]["q_target"])[arm] - np.array(states[i - 1]["q_target"])[arm]).max()
            assert moved < 1e-6, "arm targets moved while in hold"
    final_trips = states[-1]["counters"]["watchdog_trips"]
    assert final_trips - trips_before >= TRIALS  # every cut tripped it, as it must
