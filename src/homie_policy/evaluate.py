"""`homie-policy eval --checkpoint C --scene TASK --episodes N --seed K`: how often π_auto does the task alone.

It is judged on layouts it never saw.

Each episode runs the way a deployment does: a real `homie-robot --sim --scene TASK`, the
head camera through `homie-video`, and one `homie-policy --checkpoint C --reset-scene SEED`
process that takes the lease as an autonomous source, lays the scene out for SEED, and
drives. The evaluator only watches: the simulator's verdict (published with the sim
state) ends the episode as a success, and the time limit as a failure, with the
simulator's words for what was missing. It keeps the head-camera video of every failed
episode, and reports the success rate with a Wilson 95 % interval and the time to success.
Each episode also names where its seed laid the props out, and the plot shows the object's
place for every episode, succeeded or not: a policy that fails in one region of the layouts
(Squat Pick's stool close to the robot) shows it at a glance.
Seeds K..K+N-1 should not overlap the collection's (`homie-policy collect --seed`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from homie_cli.commands import console
from homie_policy.simstack import ROBOT, SimStack, exe

POLICY_SOURCE = 910


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % for z = 1.96)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


class CameraTape:
    """The head camera's JPEGs while armed, so a failed episode's video can be written."""

    def __init__(self, session) -> None:
        from homie_common.video import VideoReceiver

        self._lock = threading.Lock()
        self._frames: list[bytes] | None = None
        self.rx = VideoReceiver(session, ROBOT, "head", decode=False, on_frame=self._on)

    def _on(self, frame) -> None:
        with self._lock:
            if self._frames is not None and frame.jpeg:
                self._frames.append(bytes(frame.jpeg))

    def arm(self) -> None:
        with self._lock:
            self._frames = []

    def take(self) -> list[bytes]:
        with self._lock:
            frames, self._frames = self._frames or [], None
        return frames

    def close(self) -> None:
        self.rx.close()


def write_video(jpegs: list[bytes], path: Path, fps: int = 15) -> int:
    from homie_policy.recorder import videofile

    frames = (cv2.imdecode(np.frombuffer(j, np.uint8), cv2.IMREAD_COLOR) for j in jpegs)
    return videofile.encode((f for f in frames if f is not None), path, fps)


def episode_layout(task: str, seed: int) -> dict[str, list[float]] | None:
    """Where the scene lays each prop out for `seed`: x, y (m, in the robot's start frame) and yaw
    (rad); None where the simulation library is not installed."""
    try:
        from homie_sim.tasks import TASKS, layout
    except ImportError:
        return None
    return {name: [round(p.x, 3), round(p.y, 3), round(p.yaw, 3)] for name, p in layout(TASKS[task], seed).items()}


def task_object(task: str) -> str | None:
    try:
        from homie_sim.tasks import TASKS
    except ImportError:
        return None
    return TASKS[task].object


def summarize(task: str, checkpoint: Path, episodes: list[dict]) -> dict:
    n, ok = len(episodes), sum(e["success"] for e in episodes)
    lo, hi = wilson(ok, n)
    times = [e["time_to_success_s"] for e in episodes if e["success"]]
    reasons: dict[str, int] = {}
    for e in episodes:
        if not e["success"]:
            kind = e["reason"].split(" (")[0]  # "can not in the tray (0.19 m from its centre)": by kind, not distance
            reasons[kind] = reasons.get(kind, 0) + 1
    return {"task": task, "object": task_object(task), "checkpoint": str(checkpoint), "episodes": n, "successes": ok,
            "success_rate": ok / n if n else 0.0, "ci95": [round(lo, 4), round(hi, 4)],
            "time_to_success_s": {"median": float(np.median(times)) if times else None,
                                  "p90": float(np.percentile(times, 90)) if times else None},
            "failures": reasons,
            "inference": {"p99_ms_worst_episode": max((e.get("inference_ms_p99", 0.0) for e in episodes), default=None),
                          "overruns": sum(e.get("inference_overruns", 0) for e in episodes),
                          "image_age_ms_median_episode": _median([e["image_age_ms_p50"] for e in episodes
                                                                  if "image_age_ms_p50" in e])},
            "episodes_detail": episodes}


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def plot(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    eps = summary["episodes_detail"]
    obj = summary.get("object")
    placed = [e for e in eps if obj and (e.get("layout") or {}).get(obj)]
    fig, axes = plt.subplots(1, 3 if placed else 2, figsize=(14 if placed else 10, 3.6),
                             gridspec_kw={"width_ratios": [2, 1, 1] if placed else [2, 1]})
    a, b = axes[0], axes[1]
    seeds = [e["seed"] for e in eps]
    a.bar(range(len(eps)), [e["time_to_success_s"] or e["limit_s"] for e in eps],
          color=["tab:green" if e["success"] else "tab:red" for e in eps])
    a.set_xticks(range(len(eps)), [str(s) for s in seeds], rotation=90, fontsize=6)
    a.set_xlabel("seed"), a.set_ylabel("time to success (s); red: failed at the limit")
    lo, hi = summary["ci95"]
    a.set_title(f"{summary['task']}: {summary['successes']}/{summary['episodes']} "
                f"({100 * summary['success_rate']:.0f} %, 95 % CI {100 * lo:.0f}-{100 * hi:.0f} %)")
    reasons = summary["failures"]
    b.barh([r[:40] for r in reasons] or ["(no failures)"], list(reasons.values()) or [0], color="tab:red")
    b.set_xlabel("failed episodes"), b.tick_params(axis="y", labelsize=7)
    if placed:
        c = axes[2]
        for ok, colour, label in ((True, "tab:green", "succeeded"), (False, "tab:red", "failed")):
            pts = [e["layout"][obj] for e in placed if e["success"] == ok]
            c.scatter([q[1] for q in pts], [q[0] for q in pts], c=colour, s=18, label=label)
        c.invert_xaxis()  # +y is the robot's left: drawn as seen from behind the robot
        c.set_xlabel(f"{obj} y (m, + left)"), c.set_ylabel(f"{obj} x (m, ahead of the robot)")
        c.set_title(f"where the {obj} stood", fontsize=9)
        c.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="homie-policy eval", description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", type=Path, required=True, help="a homie-train-auto folder or policy.pt")
    p.add_argument("--scene", required=True, choices=("pick-place", "squat-pick"))
    p.add_argument("--episodes", type=int, default=50, metavar="N", help="default 50")
    p.add_argument("--seed", type=int, default=0, help="the first episode's layout; episode i takes seed + i (default 0)")
    p.add_argument("--limit-s", type=float, default=40.0, help="an episode without success by then failed (default 40)")
    p.add_argument("--out", type=Path, help="failure videos and logs (default: CHECKPOINT/eval-SCENE)")
    p.add_argument("--port", type=int, default=7463, help="local Zenoh port of the processes started (default 7463)")
    p.add_argument("--ensemble-k", type=float, metavar="K", help="passed to homie-policy (its --ensemble-k)")
    p.add_argument("--json", type=Path, metavar="FILE", help="write the figures as JSON")
    p.add_argument("--plot", type=Path, metavar="PNG", help="plot each episode's outcome and the failure reasons")
    return p


def run_episode(stack: SimStack, tape: CameraTape, args, seed: int) -> dict:
    before = stack.verdicts.latest.episode
    tape.arm()
    t0 = time.monotonic()
    policy = stack.spawn(f"policy-{seed}", [
        exe("homie-policy"), "--checkpoint", str(args.checkpoint), "--robot", ROBOT, "--connect", stack.endpoint,
        "--reset-scene", str(seed), "--source-id", str(POLICY_SOURCE), "--duration", str(args.limit_s + 15),
        "--json", str(stack.logs / f"policy-{seed}.json"),
        *([] if args.ensemble_k is None else ["--ensemble-k", str(args.ensemble_k)])])
    episode = None
    while True:
        v = stack.verdicts.latest
        if episode is None and v.episode > before and v.seed == seed:
            episode = v.episode
        began = stack.verdicts.began.get(episode) if episode is not None else None
        if episode is not None and episode in stack.verdicts.succeeded:
            break
        if policy.poll() is not None or (began or t0) + args.limit_s < time.monotonic():
            break
        time.sleep(0.05)
    exited = policy.poll()  # None: still driving, stopped here
    stack.finish(policy, 0)
    verdict = stack.verdicts.of(seed)
    success = episode is not None and episode in stack.verdicts.succeeded
    if success:
        reason = "done"
    elif exited not in (None, 0):
        reason = f"homie-policy exited {exited} (log: {stack.logs / f'policy-{seed}.log'})"
    elif episode is None:
        reason = "the scene was never reset"
    else:
        reason = verdict.detail if verdict is not None else "no verdict"
    result = {"seed": seed, "success": success, "reason": reason, "limit_s": args.limit_s,
              "layout": episode_layout(args.scene, seed),
              "time_to_success_s": round(stack.verdicts.succeeded[episode] - stack.verdicts.began[episode], 2)
              if success else None}
    try:
        loop = json.loads((stack.logs / f"policy-{seed}.json").read_text())
        result["inference_ms_p99"] = round(loop["inference_ms"]["p99"], 2)
        result["inference_overruns"] = loop["inference_overruns"]
        result["image_age_ms_p50"] = round(loop["image_age_ms"]["p50"], 1)  # capture to inference
    except (OSError, ValueError, KeyError):
        pass  # the policy process died before writing its figures: the reason says so
    frames = tape.take()
    if not success and frames:
        video = args.out / "failures" / f"seed-{seed}.mp4"
        video.parent.mkdir(parents=True, exist_ok=True)
        write_video(frames, video)
        result["video"] = str(video)
    return result


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.episodes < 1:
        print("homie-policy eval: error: --episodes must be at least 1", file=sys.stderr)
        return 2
    if not args.checkpoint.exists():
        print(f"homie-policy eval: error: no checkpoint at {args.checkpoint}", file=sys.stderr)
        return 2
    ckpt_dir = args.checkpoint if args.checkpoint.is_dir() else args.checkpoint.parent
    args.out = args.out or ckpt_dir / f"eval-{args.scene}"
    episodes: list[dict] = []
    with SimStack(args.scene, args.out / "logs", args.port, args.seed) as stack:
        stack.start()
        tape = CameraTape(stack.session)
        try:
            for i in range(args.episodes):
                episodes.append(run_episode(stack, tape, args, args.seed + i))
                e, done = episodes[-1], sum(x["success"] for x in episodes)
                bar = "#" * round(30 * (i + 1) / args.episodes)
                outcome = f"success in {e['time_to_success_s']:.1f} s" if e["success"] else f"failed ({e['reason']})"
                print(f"[{bar:<30}] {i + 1}/{args.episodes} seed {e['seed']}: {outcome}; "
                      f"{done}/{i + 1} ({100 * done / (i + 1):.0f} %)", flush=True)
        finally:
            tape.close()
    summary = summarize(args.scene, args.checkpoint, episodes)
    if args.ensemble_k is not None:
        summary["ensemble_k"] = args.ensemble_k
    lo, hi = summary["ci95"]
    median = summary["time_to_success_s"]["median"]
    print(f"homie-policy eval: {args.scene}, {summary['successes']}/{summary['episodes']} succeeded "
          f"({100 * summary['success_rate']:.1f} %, 95 % CI {100 * lo:.1f}-{100 * hi:.1f} %)"
          + ("" if median is None else f"; median time to success {median:.1f} s"))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2))
    if args.plot:
        plot(summary, args.plot)
    return 0


entry = console(main)

if __name__ == "__main__":
    sys.exit(main())
