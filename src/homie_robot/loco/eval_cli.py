"""`homie-robot eval-loco`: score a π_loco checkpoint the way the HOMIE paper does."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from homie_common.profiles import load_profile
from homie_sim.assets import AssetError
from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.loco.evaluate import EvalConfig, EpisodeResult, SquatPoint, evaluation_episode, squat_sweep
from homie_robot.loco.runner import LocoRunner

PAPER_G1 = {"vx_error": 0.194, "yaw_error": 0.451, "height_error": 0.022, "living_time_s": 19.947}
SWEEP_HEIGHTS = [0.74, 0.64, 0.54, 0.44, 0.34, 0.24]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="homie-robot eval-loco", description=__doc__)
    p.add_argument("--policy", required=True, metavar="CKPT")
    p.add_argument("--policy-profile", metavar="NAME|TOML")
    p.add_argument("--allow-torchscript", action="store_true",
                   help="let --policy be TorchScript (.pt, .ts): a program that runs as it loads; only from a source you trust")
    p.add_argument("--profile", default="g1", help="robot profile (default g1)")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--curriculum-ratio", type=float, default=1.0, help="upper-body range, 0..1 (default 1)")
    p.add_argument("--json", type=Path, help="write per-episode results and the summary")
    p.add_argument("--plot", type=Path, help="write a PNG: per-episode errors and one episode's tracking")
    p.add_argument("--sweep", action="store_true",
                   help="instead of random episodes: hold each command 10 s (vx, vy, yaw, low walks), drop it to zero, "
                        "and push the robot; writes the table, --json and --plot of that (loco/sweep.py)")
    p.add_argument("--push-repeats", type=int, default=5, help="--sweep: each of the 8 pushes this many times (default 5)")
    p.add_argument("--squat-sweep", action="store_true",
                   help="also hold height commands 0.74 ... 0.24 m at zero velocity and report the heights reached")
    return p


def summarize(results: list[EpisodeResult]) -> dict:
    def stat(key: str) -> dict:
        v = np.array([getattr(r, key) for r in results], dtype=float)
        v = v[np.isfinite(v)]
        return {"mean": float(v.mean()), "std": float(v.std())}

    return {
        "episodes": len(results),
        "survival": float(np.mean([r.survived for r in results])),
        **{k: stat(k) for k in ("living_time_s", "vx_error", "yaw_error", "height_error")},
    }


def table(s: dict) -> str:
    rows = [
        ("survival (20 s episodes)", f"{100 * s['survival']:.0f} %", "-"),
        ("living time (s of 20)", f"{s['living_time_s']['mean']:.3f} ± {s['living_time_s']['std']:.3f}", "19.947 ± 0.092"),
        ("vx error (m/s)", f"{s['vx_error']['mean']:.3f} ± {s['vx_error']['std']:.3f}", "0.194 ± 0.003"),
        ("yaw rate error (rad/s)", f"{s['yaw_error']['mean']:.3f} ± {s['yaw_error']['std']:.3f}", "0.451 ± 0.006"),
        ("height error (m)", f"{s['height_error']['mean']:.3f} ± {s['height_error']['std']:.3f}", "0.022 ± 0.019"),
    ]
    out = ["| metric | this run | paper, G1 |", "|---|---|---|"]
    out += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(out)


def squat_table(points: list[SquatPoint]) -> str:
    out = ["| height command (m) | reached (m) | knees (rad) | stayed up |", "|---|---|---|---|"]
    out += [f"| {p.command:.2f} | {p.reached:.3f} | {p.knee:.2f} | {'yes' if p.survived else 'no'} |" for p in points]
    return "\n".join(out)


def plot(results: list[EpisodeResult], path: Path, title: str) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed, no plot (pip install matplotlib)", file=sys.stderr)
        return
    fig, ax = plt.subplots(2, 2, figsize=(10, 6))
    n = np.arange(len(results))
    for a, key, label in ((ax[0, 0], "vx_error", "vx error (m/s)"), (ax[0, 1], "yaw_error", "yaw rate error (rad/s)")):
        a.bar(n, [getattr(r, key) for r in results], color=["C0" if r.survived else "C3" for r in results])
        a.axhline(PAPER_G1[key], color="grey", ls="--", lw=1, label="paper G1")
        a.set_xlabel("episode"), a.set_ylabel(label), a.legend(fontsize=8)
    tr = results[0].trace
    ax[1, 0].plot(tr["t"], tr["vx_cmd"], "k--", lw=1, label="vx command")
    ax[1, 0].plot(tr["t"], tr["vx"], lw=1, label="vx")
    ax[1, 0].plot(tr["t"], tr["yaw_cmd"], "g--", lw=1, label="yaw command")
    ax[1, 0].plot(tr["t"], tr["yaw"], "g", lw=1, alpha=0.7, label="yaw rate")
    ax[1, 0].set_xlabel("t (s), episode 0"), ax[1, 0].legend(fontsize=7)
    ax[1, 1].plot(tr["t"], tr["h_cmd"], "k--", lw=1, label="height command")
    ax[1, 1].plot(tr["t"], tr["h"], lw=1, label="height")
    ax[1, 1].set_xlabel("t (s), episode 0"), ax[1, 1].set_ylabel("m"), ax[1, 1].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main(argv: list[str]) -> int:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    args = build_parser().parse_args(argv)
    try:
        robot = load_profile(args.profile)
        runner = LocoRunner.from_checkpoint(args.policy, robot, args.policy_profile, args.allow_torchscript)
        backend = MujocoBackend(robot, harness=False)
    except (AssetError, ValueError, RuntimeError) as exc:
        print(f"homie-robot eval-loco: error: {exc}", file=sys.stderr)
        return 2
    cfg = EvalConfig(curriculum_ratio=args.curriculum_ratio)
    rng = np.random.default_rng(args.seed)
    if args.sweep:
        return sweep_main(args, runner, backend, rng)
    results: list[EpisodeResult] = []
    columns = (TextColumn("eval-loco"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[status]}"),
               TimeRemainingColumn())
    with Progress(*columns, transient=False) as progress:
        task = progress.add_task("episodes", total=args.episodes, status="")
        for i in range(args.episodes):
            results.append(evaluation_episode(runner, backend, cfg, rng, keep_trace=(i == 0)))
            alive = sum(r.survived for r in results)
            progress.update(task, advance=1, status=f"survived {alive}/{len(results)}")
    summary = summarize(results)
    print(table(summary))
    sweep = squat_sweep(runner, backend, SWEEP_HEIGHTS) if args.squat_sweep else []
    if sweep:
        print()
        print(squat_table(sweep))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        report = {"policy": str(args.policy), "seed": args.seed, "config": vars(cfg), "summary": summary,
                  "episodes": [r.summary() for r in results]}
        if sweep:
            report["squat_sweep"] = [vars(p) for p in sweep]
        args.json.write_text(json.dumps(report, indent=2))
    if args.plot:
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        plot(results, args.plot, f"eval-loco {Path(args.policy).name}: {args.episodes} episodes, seed {args.seed}")
    return 0


def sweep_main(args, runner, backend, rng) -> int:
    from homie_robot.loco.sweep import plot_sweep, run_sweep, sweep_table

    report = run_sweep(runner, backend, rng, push_repeats=args.push_repeats,
                       progress=lambda line: print(line, file=sys.stderr, flush=True))
    report["policy"], report["seed"] = str(args.policy), args.seed
    print(sweep_table(report))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2))
    if args.plot:
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        plot_sweep(report, args.plot, f"eval-loco --sweep {Path(args.policy).name}: held commands, last 5 s")
    return 0
