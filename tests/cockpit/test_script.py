"""The cockpit script format: parsing, interpolation, errors with file and line."""

import numpy as np
import pytest

from homie_cockpit.inputs import InputError, make_input
from homie_drive.script import ScriptError, ScriptInput, parse_script

SCRIPT = """\
# a comment line
0.0  height=0.74 left_arm=0,0,0,0,0,0,0 left_hand=open   # trailing comment
2.0  left_arm=1,0,0,1,0,0,0 vx=0.4
4.0  left_hand=closed waist_yaw=0.2
5.0
"""


def test_interpolates_each_field_between_its_keys(g1):
    s = ScriptInput(parse_script(SCRIPT, g1), g1)
    f = s.read(1.0)
    np.testing.assert_allclose(f.arms[:7], [0.5, 0, 0, 0.5, 0, 0, 0])
    np.testing.assert_allclose(f.arms[7:], g1.default_pose[g1.arm_idx][7:])  # never mentioned: default
    assert f.loco[0] == pytest.approx(0.4)  # vx has one key at 2.0: held before it
    assert f.loco[3] == pytest.approx(0.74)
    closed = np.array(g1.hand_poses["left_closed"])
    np.testing.assert_allclose(s.read(2.0).hands[:7], 0.5 * closed)  # keys at 0 and 4
    np.testing.assert_allclose(s.read(4.5).hands[:7], closed)
    assert s.read(4.5).waist_yaw == pytest.approx(0.2)


def test_ends_at_last_time(g1):
    s = ScriptInput(parse_script(SCRIPT, g1), g1)
    assert s.duration == 5.0 and s.read(5.0) is not None and s.read(5.01) is None


def test_unmentioned_groups_are_not_valid(g1):
    s = ScriptInput(parse_script("0 vx=0.1\n1\n", g1), g1)
    f = s.read(0.5)
    assert f.loco is not None and f.arms is None and f.hands is None and f.waist_yaw is None


def test_estop_from_its_time_on(g1):
    s = ScriptInput(parse_script("0 vx=0\n1 estop=1\n2\n", g1), g1)
    assert not s.read(0.5).estop and s.read(1.0).estop and s.read(1.5).estop


@pytest.mark.parametrize(
    "text, line, message",
    [
        ("0 vx=0\nabc vx=1\n", 2, "must start with a time"),
        ("0 vx=0\n\n# c\n1 left_arm=1,2,3\n", 4, "left_arm needs 7 values, got 3"),
        ("0 speed=1\n", 1, "unknown field 'speed'"),
        ("1 vx=0\n0.5 vx=1\n", 2, "goes back before 1"),
        ("0 vx\n", 1, "expected field=value"),
        ("0 left_hand=fist\n", 1, "unknown hand pose 'fist'"),
        ("0 vx=nan\n", 1, "finite"),
        ("0 vx=1,2\n", 1, "vx needs 1 value"),
        ("# nothing\n", 1, "no key poses"),
    ],
)
def test_errors_name_file_and_line(g1, text, line, message):
    with pytest.raises(ScriptError, match=message) as e:
        parse_script(text, g1, "drive.txt")
    assert e.value.line == line and str(e.value).startswith(f"drive.txt:{line}: ")


def test_unreadable_file_names_the_file(g1, tmp_path):
    missing = tmp_path / "nope.txt"
    with pytest.raises(InputError, match=f"cannot read script {missing}"):
        make_input("script", str(missing), g1)
    binary = tmp_path / "bin.txt"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InputError, match="cannot read script"):
        make_input("script", str(binary), g1)


def test_shipped_example_parses(g1):
    from pathlib import Path

    s = ScriptInput.load(Path(__file__).parents[2] / "src/homie_drive/scripts/wave.txt", g1)
    assert s.duration > 5 and s.read(2.0).arms is not None and s.read(2.0).hands is not None
