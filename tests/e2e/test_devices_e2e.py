"""The cockpit with every device emulated (`homie-cockpit --emulate`) drives `homie-robot --sim`.

Real processes and real bytes all the way: the servo chain answers Protocol 2.0 on a pty,
the gloves and pedals stream their frames on ptys, the cockpit reads them through the
SDK and pyserial and publishes packets over Zenoh, and the robot's state is read back.
"""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

from tests.e2e.procs import StateRecorder, cockpit, robot
from tests.timing import scaled

pytestmark = pytest.mark.e2e

ZERO = "0,0,0,0,0,0,0"
POSE_A = ("-0.6,0.3,0.2,0.9,0.3,0.2,-0.2", "-0.6,-0.3,-0.2,0.9,-0.3,0.2,0.2")
POSE_B = ("-0.2,0.8,-0.3,1.3,-0.4,-0.3,0.3", "0.3,-0.5,0.4,0.6,0.5,-0.2,-0.3")
# The operator: still at the G1 zero pose while the robot engages, then two poses, each
# held for a while; the left hand closes part way; feet stay off the pedals.
SCRIPT = f"""\
0    left_arm={ZERO} right_arm={ZERO} left_glove=0 right_glove=0 pedals=0,0,0 buttons=0,0
3    left_arm={ZERO} right_arm={ZERO}
4.5  left_arm={POSE_A[0]} right_arm={POSE_A[1]} left_glove=0.6
30
"""
SCRIPT_B = SCRIPT.replace("30\n", f"9 left_arm={POSE_A[0]} right_arm={POSE_A[1]}\n"
                                  f"10.5 left_arm={POSE_B[0]} right_arm={POSE_B[1]}\n30\n")


def arm_vector(pose) -> np.ndarray:
    return np.array([float(x) for side in pose for x in side.split(",")])


def test_emulated_exoskeleton_gloves_and_pedals_drive_the_simulated_robot(tmp_path, port, g1):
    script = tmp_path / "operator.txt"
    script.write_text(SCRIPT_B)
    robot_proc = robot(port, tmp_path / "robot.log")
    rec = StateRecorder(port)
    cp = None
    try:
        rec.wait_ready(robot_proc)
        cp = cockpit(port, tmp_path / "cockpit.log", "--emulate", "--emulate-script", str(script), "--source-id", "77")
        arms = g1.arm_idx

        def settled_on(pose, what: str):
            """Wait until the robot is commanded `pose`, then it must hold it within 0.05 rad."""
            target = arm_vector(pose)
            got = rec.wait_for(lambda s: s.q_target.size and np.abs(s.q_target[arms] - target).max() < 0.005, timeout=20)
            assert got is not None, f"the robot was never commanded {what}:\n{cp.output()}\n{robot_proc.output()}"
            t_cmd = got.t_ns
            rec.wait_for(lambda s: s.t_ns > t_cmd + 1.5e9, timeout=5)
            window = [s for s in rec.snapshot() if t_cmd + 1.0e9 <= s.t_ns <= t_cmd + 1.5e9]
            assert len(window) >= 2, f"only {len(window)} states while holding {what}"  # (50/s: bench/)
            err = np.array([np.abs(s.q[arms] - target).max() for s in window])
            assert err.max() < 0.05, f"{what}: arm error up to {err.max():.3f} rad"
            assert all(s.mode == "teleop" for s in window), [s.mode for s in window]
            return window[-1]

        at_a = settled_on(POSE_A, "pose A")
        # The left glove at 0.6 flexion: the left index and middle bend (toward negative), the right hand stays open.
        names = g1.joint_names
        left_index_1 = names.index("left_hand_index_1_joint")
        right_index_1 = names.index("right_hand_index_1_joint")
        assert at_a.q_target[left_index_1] == pytest.approx(-0.6 * 1.7453, abs=0.03)
        assert at_a.q[left_index_1] < -0.6 and abs(at_a.q[right_index_1]) < 0.1
        # The pedals: released, so standing still at full height.
        assert np.allclose(at_a.loco, [0.0, 0.0, 0.0, g1.loco.default_height], atol=1e-3)
        settled_on(POSE_B, "pose B")

        counters = rec.latest().counters
        assert sum(counters["rejected"].values()) == 0, counters
        assert counters["accepted"] > 0  # packets per second: bench/bench_devices.py
    finally:
        if cp is not None:
            if cp.p.poll() is None:
                cp.terminate_and_time(signal.SIGTERM)
            cp.stop()
        rec.close()
        robot_proc.stop()


# Arms wave and both hands open and close, all the time, so a held group stands out.
MOVING = """\
0    left_arm=0,0,0,0,0,0,0 right_arm=0,0,0,0,0,0,0 left_glove=0 right_glove=0 pedals=0,0,0
1    left_arm=-0.4,0.3,0,0.6,0,0,0 right_arm=-0.4,-0.3,0,0.6,0,0,0 left_glove=1 right_glove=1
2    left_arm=0,0,0,0,0,0,0 right_arm=0,0,0,0,0,0,0 left_glove=0 right_glove=0
2
loop
"""


def test_unplugged_gloves_and_pedals_make_the_robot_hold_hands_while_the_arms_go_on(tmp_path, port, g1):
    """Boards gone: their groups' VALID bits clear, the robot holds the hands; back: they follow again."""
    from homie_cockpit.devices.rig import motion
    from homie_cockpit.devices.rig.cli import write_rig_files
    from homie_cockpit.devices.rig.emulated import EmulatedRig, EmulatedRigConfig

    rig = EmulatedRig(motion.parse(MOVING), EmulatedRigConfig(link_dir=str(tmp_path / "dev"))).start()
    rig_file = tmp_path / "rig.toml"
    write_rig_files(rig, rig_file, tmp_path / "calibration")
    robot_proc = robot(port, tmp_path / "robot.log")
    rec = StateRecorder(port)
    cp = None
    hands, arms = g1.hand_idx, g1.arm_idx
    try:
        rec.wait_ready(robot_proc)
        cp = cockpit(port, tmp_path / "cockpit.log", "--input", "rig", str(rig_file))
        assert rec.wait_for(lambda s: s.mode == "teleop", timeout=20), cp.output()

        def spread(seconds: float, idx) -> float:
            """How far the commanded targets of `idx` moved over the next `seconds`."""
            t_end = rec.latest().t_ns + seconds * 1e9
            rec.wait_for(lambda s: s.t_ns >= t_end, timeout=seconds + 5)
            window = np.array([s.q_target[idx] for s in rec.snapshot() if t_end - seconds * 1e9 <= s.t_ns <= t_end])
            assert len(window) >= 2, f"{len(window)} states in {seconds} s"
            return float((window.max(axis=0) - window.min(axis=0)).max())

        assert spread(1.5, hands) > 0.5 and spread(1.5, arms) > 0.3  # everything follows the operator

        rig.stop_boards()  # both gloves and the pedal box unplugged
        time.sleep(scaled(1.0))  # the 3 rad/s slew limit may still be carrying the hands to their last target
        assert spread(1.5, hands) < 1e-4, "the robot should hold the hands while the gloves are gone"
        assert spread(1.5, arms) > 0.3, "the arms should go on following the exoskeleton"
        latest = rec.latest()
        assert latest.mode == "teleop" and sum(latest.counters["rejected"].values()) == 0

        rig.start_boards()  # plugged back in: the cockpit reopens them by their stable names
        time.sleep(scaled(1.5))  # reopened by their stable names
        assert spread(1.5, hands) > 0.5
        assert "glove lost" in cp.output() or "lost:" in cp.output()
    finally:
        if cp is not None:
            if cp.p.poll() is None:
                cp.terminate_and_time(signal.SIGTERM)
            cp.stop()
        rec.close()
        robot_proc.stop()
        rig.stop()
