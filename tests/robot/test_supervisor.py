"""Stop levels and the engage gate, as pure logic with explicit clocks."""

import numpy as np
import pytest

from homie_common.packet import ALL_VALID, CommandPacket, Flag
from homie_robot.intake import AcceptedCommand
from homie_robot.supervisor import SafetyConfig, Supervisor

MS = 1_000_000
S = 1_000_000_000
POSE = np.zeros(14)
UPRIGHT = 0.0


def cmd(at_ns, arms=POSE, flags=int(ALL_VALID), epoch=1, source=3):
    p = CommandPacket(flags=flags, source_id=source, lease_epoch=epoch)
    return AcceptedCommand(p, 0, at_ns, np.zeros(4), np.asarray(arms, float), np.zeros(14), 0.0)


def drive(s, t0, t1, arms=POSE, step=4 * MS, epoch=1, flags=int(ALL_VALID), pose=POSE):
    """Feed a fresh command every `step` from t0 to t1; returns the modes seen."""
    seen = []
    for t in range(t0, t1, step):
        seen.append(s.update(t, cmd(t, arms, flags, epoch), epoch, pose, UPRIGHT))
    return seen


def test_first_command_engages_with_a_ramp_then_teleop():
    s = Supervisor(SafetyConfig())
    assert s.update(0, None, 1, POSE, UPRIGHT) == "idle"
    modes = drive(s, 0, int(1.2 * S))
    assert modes[0] == "engaging" and modes[-1] == "teleop"
    assert "engaging" in modes[: int(0.99 * S / (4 * MS))][-1]


def test_watchdog_hold_then_home_after_two_seconds():
    s = Supervisor(SafetyConfig())
    drive(s, 0, int(1.5 * S))
    last = cmd(int(1.5 * S))
    assert s.update(int(1.5 * S), last, 1, POSE, UPRIGHT) == "teleop"
    assert s.update(int(1.5 * S) + 100 * MS, last, 1, POSE, UPRIGHT) == "teleop"
    assert s.update(int(1.5 * S) + 101 * MS, last, 1, POSE, UPRIGHT) == "hold"
    assert s.watchdog_trips == 1 and "100 ms" in s.reason
    t_hold = int(1.5 * S) + 101 * MS
    assert s.update(t_hold + int(1.99 * S), last, 1, POSE, UPRIGHT) == "hold"
    assert s.update(t_hold + 2 * S, last, 1, POSE, UPRIGHT) == "home"
    assert s.watchdog_trips == 1


def test_commands_after_hold_pass_the_engage_gate_again():
    s = Supervisor(SafetyConfig())
    drive(s, 0, int(1.5 * S))
    s.update(2 * S, cmd(int(1.5 * S)), 1, POSE, UPRIGHT)
    assert s.mode == "hold"
    assert s.update(3 * S, cmd(3 * S, arms=np.full(14, 0.8)), 1, POSE, UPRIGHT) == "engage_blocked"
    assert s.engage_error is not None and s.engage_error.max() == pytest.approx(0.8)
    assert "0.80 rad" in s.reason and s.engage_blocks == 1
    assert s.update(3 * S + 4 * MS, cmd(3 * S + 4 * MS, arms=np.full(14, 0.3)), 1, POSE, UPRIGHT) == "engaging"
    assert s.engage_error is None


@pytest.mark.parametrize("offset, mode", [(1.0, "engage_blocked"), (0.51, "engage_blocked"), (0.49, "engaging"), (0.3, "engaging")])
def test_gate_threshold_on_any_single_joint(offset, mode):
    s = Supervisor(SafetyConfig())
    arms = np.zeros(14)
    arms[9] = -offset
    assert s.update(0, cmd(0, arms), 1, POSE, UPRIGHT) == mode


def test_handover_while_driving_reruns_the_gate():
    s = Supervisor(SafetyConfig())
    drive(s, 0, int(1.2 * S), epoch=1)
    assert s.mode == "teleop"
    t = int(1.2 * S)
    assert s.update(t, cmd(t, np.full(14, 0.7), epoch=2, source=4), 2, POSE, UPRIGHT) == "engage_blocked"


def test_stale_epoch_while_driving_is_a_hold():
    s = Supervisor(SafetyConfig())
    drive(s, 0, int(1.2 * S), epoch=1)
    t = int(1.2 * S)
    assert s.update(t, cmd(t, epoch=1), 2, POSE, UPRIGHT) == "hold"  # lease moved on


def test_estop_fall_and_request_latch_damping_until_engage():
    for trigger in ("estop", "fall", "request"):
        s = Supervisor(SafetyConfig())
        drive(s, 0, int(1.2 * S))
        t = int(1.2 * S)
        flags = int(ALL_VALID | Flag.ESTOP) if trigger == "estop" else int(ALL_VALID)
        g = 0.9 if trigger == "fall" else UPRIGHT
        if trigger == "request":
            s.request_damping("operator asked")
        assert s.update(t, cmd(t, flags=flags), 1, POSE, g) == "damping", trigger
        assert {"estop": "ESTOP", "fall": "fall detected", "request": "operator asked"}[trigger] in s.reason
        assert drive(s, t + 4 * MS, t + S)[-1] == "damping"  # fresh commands do not leave it
        assert s.request_engage()
        assert s.update(t + S, None, 1, POSE, UPRIGHT) == "hold"
        assert drive(s, t + S, t + int(2.1 * S))[-1] == "teleop"  # through the gate again


def test_engage_request_outside_damping_refused():
    assert not Supervisor(SafetyConfig()).request_engage()


def test_source_auto_drives_in_auto_mode():
    s = Supervisor(SafetyConfig())
    assert drive(s, 0, int(1.2 * S), flags=int(ALL_VALID | Flag.SOURCE_AUTO))[-1] == "auto"


def test_invalid_arms_skip_the_gate():
    s = Supervisor(SafetyConfig())
    assert s.update(0, cmd(0, np.full(14, 2.0), flags=int(Flag.LOCO_VALID)), 1, POSE, UPRIGHT) == "engaging"
