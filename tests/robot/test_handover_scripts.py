"""The apple handover in the shared world: the committed scripts, rehearsed in real physics."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import pytest

from homie_drive.script import ScriptInput, parse_script
from homie_sim.scene import HANDOVER, ContactConfig, SceneConfig, build_spec
from homie_robot.backends.shared_world import SharedWorld
from homie_robot.rehearse import held_by, rehearse
from tests.timing import scaled

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / "src" / "homie_drive" / "scripts"


@pytest.fixture()
def world(g1):
    w = SharedWorld(g1, HANDOVER, ["g1a", "g1b"])
    yield w
    w.close()


@pytest.fixture(scope="module")
def scripts(g1):
    return {r: ScriptInput.load(SCRIPTS / f"handover_{r[-1]}.txt", g1) for r in ("g1a", "g1b")}


def test_the_apple_starts_on_the_pedestal_touching_nothing_else(world):
    for _ in range(10):  # it is placed 1 mm above the pedestal: let it settle
        world.step_all(0.02)
    assert world.touching("apple") == {"world"}  # the pedestal is a fixed geom of the world body
    assert world.data.body("apple").xpos[2] > 0.75
    assert not held_by(world, "apple", "g1b", "left")


@pytest.mark.parametrize("g1b_late_s", [0.0, 0.75])
def test_the_scripts_hand_the_apple_from_g1a_to_g1b(world, scripts, g1b_late_s):
    seen = rehearse(world, scripts, 18.0, start_s={"g1b": g1b_late_s}, track=("apple",))
    # g1a had it in the air on its own: lifted off the pedestal, g1b's hand not there yet
    assert seen.position("apple", 8.0)[2] > 0.85
    assert held_by(world, "apple", "g1b", "left"), sorted(world.touching("apple"))
    assert not any(n.startswith("g1a/") for n in world.touching("apple"))


def test_without_g1b_the_apple_falls_when_g1a_lets_go(world, scripts):
    rehearse(world, {"g1a": scripts["g1a"]}, 14.0)
    assert world.data.body("apple").xpos[2] < 0.1  # on the floor
    assert not held_by(world, "apple", "g1b", "left")


def test_a_late_start_delays_that_robot_only(world, g1):
    text = "0 right_arm=0,0,0,0,0,0,0\n0.5 right_arm=-0.8,0,0,0,0,0,0\n1.0\n"
    script = ScriptInput(parse_script(text, g1), g1)
    rehearse(world, {"g1a": script, "g1b": script}, 1.0, start_s={"g1b": 2.0})
    pitch = g1.joint_names.index("right_shoulder_pitch_joint")
    assert world.read("g1a").q[pitch] < -0.7
    assert abs(world.read("g1b").q[pitch]) < 0.05


def test_scripts_for_a_robot_not_in_the_world_are_refused(world, scripts):
    with pytest.raises(ValueError, match="g1c"):
        rehearse(world, {"g1c": scripts["g1a"]}, 1.0)


def test_the_handover_world_uses_grasping_friction(g1):
    model = build_spec(g1, HANDOVER, ["g1a", "g1b"]).compile()
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and model.opt.impratio == 10.0
    plain = SceneConfig("plain", HANDOVER.placements)
    model = build_spec(g1, plain, ["g1a", "g1b"]).compile()
    assert model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL and model.opt.impratio == 1.0


@pytest.mark.parametrize("contact, message", [(ContactConfig(cone="round"), "cone"),
                                              (ContactConfig(impratio=0.5), "impratio")])
def test_bad_contact_settings_are_refused(g1, contact, message):
    with pytest.raises(ValueError, match=message):
        build_spec(g1, SceneConfig("bad", HANDOVER.placements, contact=contact), ["g1a", "g1b"])


def test_the_generator_writes_scripts_that_hand_over(tmp_path):
    """examples/make_handover.py solves the poses, writes both scripts and rehearses them."""
    run = subprocess.run([sys.executable, str(ROOT / "examples" / "make_handover.py"), "--out", str(tmp_path)],
                         check=False, capture_output=True, text=True, timeout=scaled(300))
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.count("handed over") == 3 and "NOT" not in run.stdout
    for name in ("handover_a.txt", "handover_b.txt"):
        text = (tmp_path / name).read_text()
        assert text.splitlines()[-1].startswith("16.0")
        committed = (SCRIPTS / name).read_text()
        assert [ln.split()[0] for ln in text.splitlines() if not ln.startswith("#")] == \
               [ln.split()[0] for ln in committed.splitlines() if not ln.startswith("#")]  # same key times
