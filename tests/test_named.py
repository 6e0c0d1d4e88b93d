"""Shipped scripts and training configs are reachable by name, from any folder, and say what ships."""

import pytest

from homie_drive.frame import InputError
from homie_drive.script import ScriptInput, resolve_script, shipped_scripts
from homie_train_loco.config import load_config, resolve_config


def test_a_shipped_script_by_name_from_another_folder(g1, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert {"wave", "meet", "handover_a", "handover_b"} <= set(shipped_scripts())
    s = ScriptInput.load("wave", g1)
    assert s.duration > 0 and resolve_script("wave.txt") == resolve_script("wave")


def test_a_file_wins_over_a_shipped_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "wave").write_text("0.0\n1.0\n")
    assert resolve_script("wave").resolve() == (tmp_path / "wave").resolve()


def test_an_unknown_name_lists_what_ships(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match="shipped: handover_a, handover_b, meet, wave"):
        resolve_script("nope")
    with pytest.raises(OSError, match="shipped: g1, g1_cmd, g1_gait, g1_paper"):
        resolve_config("nope")


def test_a_shipped_training_config_by_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_config("tiny").env.num_envs > 0 and load_config("g1_track").rewards.sigma == 0.1
