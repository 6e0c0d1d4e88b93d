"""Copy a run's policy into the repository when eval-loco scores it better than the one there.

    python -m homie_train_loco.publish --run runs/g1 \
        --dest src/homie_robot/loco/checkpoints/homie_mj_g1 --record artifacts/loco/homie_mj_g1

Scores `policy_last.npz` (or, with `--iteration N`, the run's kept `policy_<N>.npz`) with
eval-loco (the paper's protocol, random upper-body poses) on several seeds, 100 episodes
each, pooled, and if it beats the published one copies the policy, its profile, the eval
JSON and plot (`--dest`: what the robot package ships). The run's record (`--record`:
`latest/`, the metrics, the learning curves and the resume state) stays in the repository,
outside the installed package. Why several: one policy scored 96 %, 89 % and 92 % on seeds 0, 7 and 1 (with
the simulator's target clip, since removed), so one seed of 100 episodes cannot tell 92 %
from the 95 % that stage A asks for. The same
four always go to `latest/` too, so a run's newest policy can be tried even while the
published one ranks higher. Ranking: stages passed first (stage A is what makes a policy the
`--sim` default, so a policy meeting it beats one that survives longer without tracking
height), then survival, living time and height error. The resume state is always refreshed,
split in files so each stays under 10 MB.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import sys
from pathlib import Path
from types import SimpleNamespace

from homie_robot.loco import eval_cli

from .export import POLICY_SUFFIX
from .trainer import load_state, save_state

MAX_FILE_BYTES = 10_000_000
STAGE_A = {"survival": 0.95, "height_error": 0.04}
STAGE_B = {"vx_error": 0.2, "yaw_error": 0.45}


def score(summary: dict) -> tuple[bool, bool, float, float, float]:
    passed = stages(summary)
    return (passed["stage_b"], passed["stage_a"], summary["survival"], summary["living_time_s"]["mean"],
            -summary["height_error"]["mean"])


def stages(summary: dict) -> dict[str, bool]:
    a = summary["survival"] >= STAGE_A["survival"] and summary["height_error"]["mean"] <= STAGE_A["height_error"]
    b = a and summary["vx_error"]["mean"] <= STAGE_B["vx_error"] and summary["yaw_error"]["mean"] <= STAGE_B["yaw_error"]
    return {"stage_a": a, "stage_b": b}


def pooled(reports: list[dict]) -> dict:
    """One eval-loco report from several seeds' reports: all their episodes, one summary, each seed's kept."""
    episodes = [e for r in reports for e in r["episodes"]]
    out = {k: v for k, v in reports[0].items() if k != "seed"}
    out["seeds"] = [r["seed"] for r in reports]
    out["per_seed"] = {str(r["seed"]): r["summary"] for r in reports}
    out["episodes"] = episodes
    out["summary"] = eval_cli.summarize([SimpleNamespace(**e) for e in episodes])
    return out


def env_steps_at(run: Path, iteration: int, state: dict) -> int:
    """Env steps at the end of `iteration`: the state's own count, else its row in the run's metrics."""
    if iteration == int(state["iteration"]):
        return int(state["env_steps"])
    with open(run / "metrics.csv", newline="") as f:
        for row in csv.DictReader(f):
            if int(row["iteration"]) == iteration:
                return int(row["env_steps"])
    raise ValueError(f"iteration {iteration} is not in {run / 'metrics.csv'}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m homie_train_loco.publish", description=__doc__.split("\n")[0])
    ap.add_argument("--run", type=Path, required=True)
    ap.add_argument("--dest", type=Path, required=True, help="the shipped policy's folder (policy, profile, eval JSON and plot)")
    ap.add_argument("--record", type=Path,
                    help="the run's record: latest/, metrics, curves, resume state (default: --dest)")
    ap.add_argument("--episodes", type=int, default=100, help="per seed (default 100)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 7], help="eval-loco seeds, pooled (default 0 1 7)")
    ap.add_argument("--iteration", type=int,
                    help="score the kept policy of this iteration instead of the newest (the resume state stays the newest)")
    a = ap.parse_args(argv)
    state = load_state(a.run / "state.pt")
    source = "policy_last" if a.iteration is None else f"policy_{a.iteration:06d}"
    if not (a.run / f"{source}{POLICY_SUFFIX}").is_file():
        print(f"publish: error: {a.run / source}{POLICY_SUFFIX} does not exist (the run keeps every keep_every-th)", file=sys.stderr)
        return 2
    iteration = int(state["iteration"]) if a.iteration is None else a.iteration
    try:
        env_steps = env_steps_at(a.run, iteration, state)
    except ValueError as exc:
        print(f"publish: error: {exc}", file=sys.stderr)
        return 2
    a.dest.mkdir(parents=True, exist_ok=True)
    record = a.record or a.dest
    record.mkdir(parents=True, exist_ok=True)
    staging = a.run / "publish"
    staging.mkdir(exist_ok=True)
    # export-time snapshot: copy first so the trainer can overwrite policy_last meanwhile
    for ext in (POLICY_SUFFIX, ".toml"):
        shutil.copyfile(a.run / f"{source}{ext}", staging / f"policy{ext}")
    reports = []
    for i, seed in enumerate(a.seeds):
        report = staging / f"eval_seed{seed}.json"
        first = ["--plot", str(staging / "eval.png"), "--squat-sweep"] if i == 0 else []  # the sweep has no randomness
        rc = eval_cli.main(["--policy", str(staging / f"policy{POLICY_SUFFIX}"), "--episodes", str(a.episodes), "--seed", str(seed),
                            "--json", str(report), *first])
        if rc != 0:
            return rc
        reports.append(json.loads(report.read_text()))
    new = pooled(reports)
    new["training"] = {"iteration": iteration, "env_steps": env_steps,
                       **stages(new["summary"])}
    (staging / "eval.json").write_text(json.dumps(new, indent=2))
    old_path = a.dest / "eval.json"
    better = not old_path.is_file() or score(new["summary"]) > score(json.loads(old_path.read_text())["summary"])
    (record / "latest").mkdir(exist_ok=True)
    for name in (f"policy{POLICY_SUFFIX}", "policy.toml", "eval.json", "eval.png"):
        shutil.copyfile(staging / name, record / "latest" / name)
        if better:
            shutil.copyfile(staging / name, a.dest / name)
    for name in ("metrics.csv", "learning_curves.png"):
        if (a.run / name).is_file():
            shutil.copyfile(a.run / name, record / name)
    save_state(state, record / "resume")
    too_big = [f"{f.name} ({f.stat().st_size / 1e6:.1f} MB)" for f in (record / "resume").iterdir()
               if f.stat().st_size >= MAX_FILE_BYTES]
    if too_big:
        print(f"publish: error: over the repository's 10 MB file limit: {', '.join(too_big)}", file=sys.stderr)
        return 1
    s = new["summary"]
    t = new["training"]
    print(f"iteration {t['iteration']}, {t['env_steps']} env steps: survival {s['survival']:.2f}, "
          f"height error {s['height_error']['mean']:.3f} m, vx error {s['vx_error']['mean']:.3f}, "
          f"yaw error {s['yaw_error']['mean']:.3f}; {'published' if better else 'kept the published one'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
