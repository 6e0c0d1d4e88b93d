"""The trainer end to end on the tiny config: runs, resumes exactly, exports a runnable policy."""

from __future__ import annotations

import csv
import json
import shutil
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import torch
from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.loco.evaluate import run_episode
from homie_robot.loco.runner import LocoRunner
from homie_train_loco import cli, publish
from homie_train_loco.config import from_dict, load_config
from homie_train_loco.trainer import Trainer

TINY = Path(str(resources.files("homie_train_loco").joinpath("configs/tiny.toml")))


def tiny(**run):
    cfg = load_config(TINY)
    for k, v in run.items():
        setattr(cfg.run, k, v)
    return cfg


def params(t: Trainer) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in t.ac.parameters()])


def test_resume_reproduces_the_next_iteration(tmp_path):
    a = Trainer(tiny(), tmp_path / "a")
    a.iterate()
    a.save(tmp_path / "state.pt")
    row_a = a.iterate()
    b = Trainer.resume(tmp_path / "state.pt", tmp_path / "b")
    assert b.iteration == 1 and b.env_steps == a.env_steps - 128
    row_b = b.iterate()
    assert torch.equal(params(a), params(b))
    for key in ("mean_return", "surrogate", "value", "track_vx", "curriculum_ratio", "lr"):
        assert row_a[key] == row_b[key] or (np.isnan(row_a[key]) and np.isnan(row_b[key])), key
    np.testing.assert_array_equal(a.env.phys, b.env.phys)


def test_resume_redraws_only_the_randomization_terms_whose_range_changed(tmp_path):
    a = Trainer(tiny(), tmp_path / "a")
    a.save(tmp_path / "state.pt")
    cfg = tiny()
    cfg.randomization.hand_payload = (1.0, 1.5)
    b = Trainer.resume(tmp_path / "state.pt", tmp_path / "b", cfg)
    before, after = a.env.pool.params, b.env.pool.params
    assert np.all((after["hand_payload"] >= 1.0) & (after["hand_payload"] <= 1.5))
    for key in before:
        if key != "hand_payload":
            np.testing.assert_array_equal(before[key], after[key])
    wrists = b.env.lay.hand_bodies
    masses = np.array([m.body_mass[wrists] for m in b.env.pool.models])
    assert np.all(masses > np.array([m.body_mass[wrists] for m in a.env.pool.models]) + 0.9)


def test_same_seed_same_run_other_seed_other_run(tmp_path):
    a, b = Trainer(tiny(), tmp_path / "a"), Trainer(tiny(), tmp_path / "b")
    c = Trainer(tiny(seed=4), tmp_path / "c")
    for t in (a, b, c):
        t.iterate()
    assert torch.equal(params(a), params(b))
    assert not torch.equal(params(a), params(c))


@pytest.mark.parametrize("table,key", [("curriculum", "enabled"), ("rewards", "knee_enabled"), ("symmetry", "enabled")])
def test_each_technique_switches_off(tmp_path, table, key):
    cfg = tiny()
    setattr(getattr(cfg, table), key, False)
    t = Trainer(cfg, tmp_path)
    row = t.iterate()
    if table == "curriculum":
        assert t.env.curriculum.ratio == 1.0
    elif table == "rewards":
        assert "knee" not in row
    else:
        assert row["sym_actor"] == 0.0 and row["sym_critic"] == 0.0


def test_symmetry_loss_is_on_by_default(tmp_path):
    row = Trainer(tiny(), tmp_path).iterate()
    assert row["sym_actor"] > 0 and "knee" in row


def test_unknown_config_key_is_an_error():
    with pytest.raises(ValueError, match="unknown key"):
        from_dict({"ppo": {"epoch": 3}})
    with pytest.raises(ValueError, match="unknown reward"):
        from_dict({"rewards": {"scales": {"track_vz": 1.0}}})


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny") / "run"
    assert cli.main(["--config", str(TINY), "--out", str(out), "--no-progress"]) == 0
    return out


def test_cli_trains_exports_and_the_runner_walks_with_it(tiny_run, g1):
    out = tiny_run
    for name in ("state.pt", "metrics.csv", "policy_last.npz", "policy_last.toml", "learning_curves.png"):
        assert (out / name).is_file(), name
    rows = (out / "metrics.csv").read_text().splitlines()
    assert len(rows) == 1 + 3
    # resume to a later iteration count through the CLI: the CSV continues, not restarts
    assert cli.main(["--resume", str(out / "state.pt"), "--out", str(out), "--iterations", "4", "--no-progress"]) == 0
    assert [r.split(",")[0] for r in (out / "metrics.csv").read_text().splitlines()[1:]] == ["1", "2", "3", "4"]
    runner = LocoRunner.from_checkpoint(out / "policy_last.npz", g1)
    assert runner.profile.name == "policy_last" and runner.profile.obs_size == 456
    r = run_episode(runner, MujocoBackend(g1, harness=False), lambda t: np.array([0, 0, 0, 0.74]), None, 0.2)
    assert r.living_time_s > 0 and np.isfinite(r.height_error)


def test_a_warm_start_adds_the_gait_clock_and_the_runner_walks_with_it(tiny_run, g1, tmp_path, capsys):
    from homie_train_loco.trainer import load_state
    start = int(load_state(tiny_run / "state.pt")["iteration"])
    cfg = tmp_path / "gait.toml"
    cfg.write_text(f'extends = "{TINY}"\n[sim]\npolicy_profile = "homie_g1_gait"\n[rewards.scales]\ngait_contact = 0.5\n')
    out = tmp_path / "gait"
    assert cli.main(["--config", str(cfg), "--init", str(tiny_run / "state.pt"), "--out", str(out),
                     "--iterations", str(start + 1), "--no-progress"]) == 0
    assert "new inputs start at zero weight in estimator.net.0.weight" in capsys.readouterr().out
    with (out / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["iteration"]) for r in rows] == [start + 1] and "gait_contact" in rows[0]
    assert "extends" not in (out / "policy_last.toml").read_text()  # written out whole
    runner = LocoRunner.from_checkpoint(out / "policy_last.npz", g1)
    assert runner.profile.gait_period_s == 0.8 and runner.profile.obs_size == 6 * 78
    r = run_episode(runner, MujocoBackend(g1, harness=False), lambda t: np.array([0, 0, 0, 0.74]), None, 0.2)
    assert r.living_time_s > 0 and np.isfinite(r.height_error)
    assert cli.main(["--resume", str(out / "state.pt"), "--init", str(out / "state.pt")]) == 2  # one or the other


def test_publish_copies_policy_eval_and_a_split_resume_state(tiny_run, tmp_path):
    dest = tmp_path / "ckpt"
    assert publish.main(["--run", str(tiny_run), "--dest", str(dest), "--episodes", "2"]) == 0
    for name in ("policy.npz", "policy.toml", "eval.json", "resume/learner.pt", "resume/estimator.pt", "resume/envs.pt"):
        assert (dest / name).is_file(), name
        assert (dest / name).stat().st_size < 10e6, name
    ev = json.loads((dest / "eval.json").read_text())
    assert ev["summary"]["episodes"] == 6 and ev["training"]["stage_a"] is False  # 2 on each of 3 seeds
    assert ev["seeds"] == [0, 1, 7] and set(ev["per_seed"]) == {"0", "1", "7"}
    t = Trainer.resume(dest / "resume", tmp_path / "again")
    assert t.iteration == ev["training"]["iteration"]
    state = Trainer.resume(tiny_run / "state.pt", tmp_path / "direct").state_dict()
    for name, p in t.ppo.est_opt.state_dict()["state"].items():  # the estimator's Adam came back too
        assert torch.equal(p["exp_avg"], state["est_optimizer"]["state"][name]["exp_avg"])


def test_publish_keeps_a_higher_ranked_policy_and_still_writes_the_latest(tiny_run, tmp_path):
    dest = tmp_path / "ckpt"
    assert publish.main(["--run", str(tiny_run), "--dest", str(dest), "--episodes", "1", "--seeds", "3"]) == 0
    ev = json.loads((dest / "eval.json").read_text())
    ev["summary"]["survival"] = 2.0  # no policy can beat this one now
    (dest / "eval.json").write_text(json.dumps(ev))
    (dest / "policy.toml").write_text((dest / "policy.toml").read_text() + "# the published one\n")
    assert publish.main(["--run", str(tiny_run), "--dest", str(dest), "--episodes", "2", "--seeds", "3"]) == 0
    assert (dest / "policy.toml").read_text().endswith("# the published one\n")  # kept
    assert json.loads((dest / "eval.json").read_text())["summary"]["survival"] == 2.0
    latest = json.loads((dest / "latest" / "eval.json").read_text())
    assert latest["summary"]["episodes"] == 2  # the second scoring, not the first
    assert all((dest / "latest" / n).is_file() for n in ("policy.npz", "policy.toml", "eval.png"))


@pytest.mark.parametrize("name", ["g1.toml", "g1_paper.toml", "tiny.toml"])
def test_shipped_configs_load(name):
    cfg = load_config(Path(str(resources.files("homie_train_loco").joinpath(f"configs/{name}"))))
    assert cfg.env.num_envs > 0 and cfg.ppo.epochs > 0
    if name == "g1_paper.toml":
        assert (cfg.env.num_envs, cfg.ppo.steps_per_iter, cfg.ppo.epochs, cfg.ppo.minibatches) == (4096, 50, 5, 4)


def test_publish_scores_a_kept_iteration_with_that_iterations_step_count(tiny_run, tmp_path):
    dest = tmp_path / "ckpt"
    assert publish.main(["--run", str(tiny_run), "--dest", str(dest), "--iteration", "2", "--episodes", "1"]) == 2  # none kept
    for ext in (".npz", ".toml"):
        shutil.copyfile(tiny_run / f"policy_last{ext}", tiny_run / f"policy_000002{ext}")
        shutil.copyfile(tiny_run / f"policy_last{ext}", tiny_run / f"policy_000099{ext}")
    assert publish.main(["--run", str(tiny_run), "--dest", str(dest), "--iteration", "99"]) == 2  # not in the metrics
    assert not dest.exists()  # refused before scoring or writing anything
    assert publish.main(["--run", str(tiny_run), "--dest", str(dest), "--iteration", "2", "--episodes", "1"]) == 0
    steps = {r["iteration"]: int(r["env_steps"]) for r in csv.DictReader((tiny_run / "metrics.csv").read_text().splitlines())}
    training = json.loads((dest / "eval.json").read_text())["training"]
    assert training["iteration"] == 2 and training["env_steps"] == steps["2"] < steps["3"]
    assert Trainer.resume(dest / "resume", tmp_path / "again").iteration == int(max(steps, key=int))  # the newest state


def _summary(survival: float, height: float, vx: float = 0.3, yaw: float = 0.6) -> dict:
    return {"survival": survival, "living_time_s": {"mean": 20 * survival}, "height_error": {"mean": height},
            "vx_error": {"mean": vx}, "yaw_error": {"mean": yaw}}


def test_publish_pools_the_seeds_episodes_into_one_summary():
    def report(seed, alive):
        eps = [{"survived": a, "living_time_s": 20.0 if a else 5.0, "vx_error": 0.2, "yaw_error": 0.4,
                "height_error": 0.03} for a in alive]
        return {"policy": "p.pt", "seed": seed, "summary": {"survival": sum(alive) / len(alive)}, "episodes": eps}

    out = publish.pooled([report(0, [True] * 4), report(7, [True, False, False, False])])
    assert out["summary"]["episodes"] == 8 and out["summary"]["survival"] == 5 / 8
    assert out["summary"]["living_time_s"]["mean"] == (20 * 5 + 5 * 3) / 8
    assert out["seeds"] == [0, 7] and out["per_seed"]["7"]["survival"] == 0.25 and "seed" not in out


def test_publish_ranks_a_stage_a_pass_above_a_longer_survivor_that_misses_height():
    stands_tall = _summary(0.99, 0.090)  # survives, ignores the height command
    squats = _summary(0.95, 0.030)       # just meets stage A
    assert publish.stages(squats) == {"stage_a": True, "stage_b": False}
    assert publish.stages(stands_tall) == {"stage_a": False, "stage_b": False}
    assert publish.score(squats) > publish.score(stands_tall)
    assert publish.score(_summary(0.95, 0.03, 0.19, 0.44)) > publish.score(_summary(1.0, 0.01))  # stage B first
    assert publish.score(_summary(0.97, 0.03)) > publish.score(squats)  # then survival
