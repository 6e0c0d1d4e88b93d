"""The metrics CSV stays one consistent table across resumes."""

from __future__ import annotations

import csv

from homie_train_loco.logs import MetricsLog


def read(path):
    with path.open() as f:
        return list(csv.DictReader(f))


def test_resume_drops_rows_past_the_resumed_iteration(tmp_path):
    log = MetricsLog(tmp_path)
    for i in range(1, 6):
        log.add({"iteration": i, "env_steps": 10 * i, "loss": 0.5})
    log.close()
    log = MetricsLog(tmp_path, resume_iteration=3)
    log.add({"iteration": 4, "env_steps": 40, "loss": 0.25})
    log.close()
    assert [r["iteration"] for r in read(tmp_path / "metrics.csv")] == ["1", "2", "3", "4"]


def test_a_metric_new_since_the_resumed_run_widens_the_file(tmp_path):
    log = MetricsLog(tmp_path)
    log.add({"iteration": 1, "env_steps": 10, "loss": 0.5})
    log.close()
    log = MetricsLog(tmp_path, resume_iteration=1)
    log.add({"iteration": 2, "env_steps": 20, "loss": 0.25, "swap": 0.125})
    log.add({"iteration": 3, "env_steps": 30, "loss": 0.2, "swap": 0.1})
    log.close()
    rows = read(tmp_path / "metrics.csv")
    assert [r["swap"] for r in rows] == ["", "0.125", "0.1"]
    assert [r["loss"] for r in rows] == ["0.5", "0.25", "0.2"]
