"""`homie-robot rehearse`: a script played into a scene, its props reported; clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from homie_robot.cli import main

MEET = str(Path(__file__).resolve().parents[2] / "src" / "homie_drive" / "scripts" / "meet.txt")


def test_the_report_follows_the_apple_into_g1as_hand(capsys):
    script = str(Path(MEET).with_name("handover_a.txt"))
    assert main(["rehearse", "--scene", "handover", "--script", f"g1a={script}", "--duration", "7", "--every", "1"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0] == f"scene handover, 7 s of physics; g1a: {script}; g1b: at rest"
    rows = [ln for ln in lines if ln.strip()[:1].isdigit()]
    assert [float(r.split()[0]) for r in rows] == [float(t) for t in range(8)]
    heights = [float(r.split(",")[-1]) for r in rows]
    assert heights[0] < 0.79 and heights[-1] > 0.85  # picked up between 4.5 and 6 s
    end = next(ln for ln in lines if ln.startswith("apple ends at"))
    touching = end.split("touching ", 1)[1].split(", ")
    assert touching and all(t.startswith("g1a/right_hand_") for t in touching), end


@pytest.mark.parametrize("args, message", [
    (["--script", "g1a"], "ROBOT=VALUE"),
    (["--script", f"g1c={MEET}"], "not 'g1c'"),
    (["--script", "g1a=/nonexistent/script.txt"], "cannot read script"),
    ([], "at least one --script"),
    (["--script", f"g1a={MEET}", "--start", "g1a=soon"], "not a number of seconds"),
    (["--script", f"g1a={MEET}", "--script", f"g1a={MEET}"], "twice"),
    (["--script", f"g1a={MEET}", "--duration", "0"], "positive"),
])
def test_bad_arguments_are_clear_errors(args, message, capsys):
    assert main(["rehearse", "--scene", "handover", *args]) == 2
    assert message in capsys.readouterr().err


def test_frames_show_each_robots_head_camera_over_time(tmp_path, capsys):
    import cv2

    out = tmp_path / "frames.png"
    assert main(["rehearse", "--scene", "handover", "--script", f"g1a={MEET}", "--duration", "2", "--every", "1",
                 "--frames", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    grid = cv2.imread(str(out))
    assert grid.shape == (2 * 240, 3 * 320, 3)  # a row per robot, a column per time (0, 1, 2 s)
    view = lambda row, col: grid[240 * row + 30:240 * (row + 1), 320 * col:320 * (col + 1)].astype(int)  # below the label
    assert np.abs(view(0, 0) - view(1, 0)).mean() > 5  # two cameras, two views
    assert np.abs(view(0, 2) - view(0, 0)).mean() > 1  # g1a's arm came into view by 2 s
    assert np.abs(view(1, 2) - view(1, 0)).mean() > 1  # and g1b sees it from across the pedestal
