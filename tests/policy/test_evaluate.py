"""The evaluation's arithmetic: the success interval and the summary of episodes."""

from __future__ import annotations

import pytest

from homie_policy.evaluate import summarize, wilson


def test_wilson_interval_matches_the_textbook_values():
    lo, hi = wilson(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-3) and hi == pytest.approx(0.9433, abs=1e-3)
    lo, hi = wilson(40, 50)
    assert lo == pytest.approx(0.6696, abs=1e-3) and hi == pytest.approx(0.8876, abs=1e-3)
    assert wilson(0, 5)[0] == 0.0 and wilson(5, 5)[1] == 1.0
    assert wilson(0, 0) == (0.0, 1.0)


def test_summary_counts_failures_by_reason_and_times_only_successes():
    eps = [{"seed": 1, "success": True, "reason": "done", "time_to_success_s": 10.0, "limit_s": 40},
           {"seed": 2, "success": False, "reason": "can not in the tray (0.1 m from its centre)", "time_to_success_s": None,
            "limit_s": 40},
           {"seed": 3, "success": True, "reason": "done", "time_to_success_s": 14.0, "limit_s": 40},
           {"seed": 4, "success": False, "reason": "can not in the tray (0.2 m from its centre)", "time_to_success_s": None,
            "limit_s": 40}]
    s = summarize("pick-place", "ckpt", eps)
    assert (s["episodes"], s["successes"], s["success_rate"]) == (4, 2, 0.5)
    assert s["failures"] == {"can not in the tray": 2}
    assert s["time_to_success_s"]["median"] == 12.0


def test_each_episode_names_its_layout_and_the_plot_shows_where_it_failed(tmp_path):
    from homie_policy.evaluate import episode_layout, plot
    from homie_sim.tasks import TASKS, layout

    placed = episode_layout("squat-pick", 3)
    truth = layout(TASKS["squat-pick"], 3)
    assert set(placed) == {"stool", "can"} and placed["can"][:2] == [round(truth["can"].x, 3), round(truth["can"].y, 3)]
    eps = [{"seed": k, "success": k % 2 == 0, "reason": "done" if k % 2 == 0 else "can -0.38 m from where it stood",
            "time_to_success_s": 15.0 if k % 2 == 0 else None, "limit_s": 30, "layout": episode_layout("squat-pick", k)}
           for k in range(6)]
    s = summarize("squat-pick", "ckpt", eps)
    assert s["object"] == "can"
    plot(s, tmp_path / "eval.png")
    assert (tmp_path / "eval.png").stat().st_size > 10_000
