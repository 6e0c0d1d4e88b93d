"""`homie-policy collect --task TASK --episodes N --out DIR`: demonstrations, recorded unattended.

Every demonstration travels the path a human's does: a real `homie-robot --sim --scene
TASK`, the head camera through `homie-video --source sim`, `homie-record` writing the
LeRobotDataset, and for each episode a `homie-cockpit --input expert TASK --reset-scene
SEED` that takes the lease, starts the episode laid out for SEED, drives it, and lets go.
The collector only starts those processes and watches: the simulator's verdict (the
task's success, published with the sim state) and the dataset's episode count. The
recorder stores the verdict with each episode; training leaves failed ones out by default.
What the collector reports for an episode is the verdict the recorder stored, so the
expert's success rate is the dataset's: read when the cockpit exited, the simulator's could
still change (a can that settles in the tray after the last frame), and on a loaded machine
the two once disagreed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from homie_cli.commands import console
from homie_common.keys import RobotKeys
from homie_policy.recorder.live import LatestStates
from homie_policy.simstack import ROBOT, SimStack, exe

EXPERT_SOURCE = 900
POLICY_SOURCE = 901  # the policy a DAgger round's expert takes over from
NOT_DRIVEN = ("the policy never drove", "the policy succeeded alone")  # a round's episodes the expert left alone


def saved_episodes(out: Path) -> int:
    try:
        return int(json.loads((out / "meta" / "info.json").read_text())["total_episodes"])
    except (OSError, ValueError, KeyError):
        return 0


def stored_verdicts(out: Path, since: int = 0) -> dict[int, bool]:
    """seed -> success, as the recorder stored it with each episode from index `since` on (the
    parts of a split one agree)."""
    from homie_policy.recorder.dataset import episode_rows

    found: dict[int, bool] = {}
    for row in episode_rows(out):
        seed, ok = row.get("homie/seed"), row.get("homie/success")
        if row["episode_index"] >= since and seed is not None and seed >= 0 and ok in (0, 1):
            found[seed] = bool(ok)
    return found


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="homie-policy collect", description=__doc__.splitlines()[0])
    p.add_argument("--task", required=True, choices=("pick-place", "squat-pick"))
    p.add_argument("--episodes", type=int, required=True, metavar="N")
    p.add_argument("--out", type=Path, required=True, help="dataset folder (created, or extended)")
    p.add_argument("--seed", type=int, default=0, help="the first episode's layout; episode i takes seed + i (default 0)")
    p.add_argument("--port", type=int, default=7461, help="local Zenoh port of the processes started (default 7461)")
    p.add_argument("--size", default="320x240", help="camera image size (default 320x240)")
    p.add_argument("--logs", type=Path, help="folder for the processes' logs (default: OUT.logs beside OUT)")
    p.add_argument("--json", type=Path, metavar="FILE", help="write the run's figures as JSON")
    p.add_argument("--policy", type=Path, metavar="CKPT",
                   help="a DAgger round: this π_auto drives each episode first, then the expert takes over")
    p.add_argument("--takeover", type=seconds_range, default=(3.0, 14.0), metavar="A-B",
                   help="with --policy: the expert takes over this long after the robot began to follow the "
                        "policy, drawn per seed (default 3-14 s)")
    return p


def seconds_range(text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition("-")
    try:
        a, b = float(lo), float(hi)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A-B in seconds, got {text!r}") from None
    if not sep or not 0 <= a <= b:
        raise argparse.ArgumentTypeError(f"expected A-B with 0 <= A <= B, got {text!r}")
    return a, b


def takeover_after(seed: int, span: tuple[float, float]) -> float:
    return float(np.random.default_rng([seed, 0xDA]).uniform(*span))


def expert_episode(stack: SimStack, task: str, seed: int) -> int | None:
    """The expert lays the scene out for `seed` and drives it from the start."""
    cockpit = stack.spawn(f"cockpit-{seed}", [
        exe("homie-cockpit"), "--robot", ROBOT, "--connect", stack.endpoint, "--input", "expert", task,
        "--reset-scene", str(seed), "--source-id", str(EXPERT_SOURCE), "--name", "expert", "--rate", "100"])
    return stack.finish(cockpit, 180)


def takeover_episode(stack: SimStack, states: LatestStates, args, seed: int) -> tuple[int | None, str]:
    """The policy lays the scene out and drives; the expert takes over after a while and finishes.
    (the cockpit's exit status, what happened in words)."""
    after = takeover_after(seed, args.takeover)
    policy = stack.spawn(f"policy-{seed}", [
        exe("homie-policy"), "--checkpoint", str(args.policy), "--robot", ROBOT, "--connect", stack.endpoint,
        "--reset-scene", str(seed), "--source-id", str(POLICY_SOURCE), "--duration", str(after + 240)])
    try:
        began, deadline = None, time.monotonic() + 60
        while began is None:
            st = states.latest()
            if st is not None and st.value.mode == "auto" and st.value.lease_holder == POLICY_SOURCE:
                began = time.monotonic()
            elif policy.poll() is not None or time.monotonic() > deadline:
                return None, "the policy never drove"
            else:
                time.sleep(0.02)
        # Started now and told when: its start (session, scene model) took 3-8 s on a busy machine,
        # which a takeover started at the moment added to the policy's time.
        at = time.time() + (began + after - time.monotonic())
        cockpit = stack.spawn(f"cockpit-{seed}", [
            exe("homie-cockpit"), "--robot", ROBOT, "--connect", stack.endpoint, "--input", "expert",
            f"{args.task}:takeover", "--source-id", str(EXPERT_SOURCE), "--name", "expert", "--rate", "100",
            "--take-over-at", f"{at:.3f}"])
        while time.monotonic() < began + after and policy.poll() is None:
            verdict = stack.verdicts.of(seed)
            if verdict is not None and verdict.success:  # nothing to take over: nothing is recorded
                stack.finish(cockpit, 0)
                return None, "the policy succeeded alone"
            time.sleep(0.02)
        return stack.finish(cockpit, 180), f"took over at {after:.1f} s"
    finally:
        stack.finish(policy, 0)  # it stood by since the takeover


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.episodes < 1:
        print("homie-policy collect: error: --episodes must be at least 1", file=sys.stderr)
        return 2
    from homie_sim.tasks import get_task

    task = get_task(args.task)
    stack = SimStack(args.task, args.logs or args.out.parent / f"{args.out.name}.logs", args.port, args.seed, args.size)
    results: list[dict] = []
    t_start = time.monotonic()
    with stack:
        stack.start({"record": [exe("homie-record"), "--out", str(args.out), "--task", task.description,
                                "--size", args.size, "--connect", stack.endpoint]})
        before = saved_episodes(args.out)
        states = LatestStates(stack.session, RobotKeys(ROBOT)) if args.policy is not None else None
        for i in range(args.episodes):
            seed, t0, count = args.seed + i, time.monotonic(), saved_episodes(args.out)
            if states is None:
                rc, how = expert_episode(stack, args.task, seed), ""
            else:
                rc, how = takeover_episode(stack, states, args, seed)
            expert_drove = how not in NOT_DRIVEN
            # the recorder closes the episode once driving has stopped for a while, then writes
            # it (a missing camera frame can cut it in two: then both parts are written)
            wait_until = time.monotonic() + (30 if expert_drove else 0)
            while saved_episodes(args.out) <= count and time.monotonic() < wait_until:
                time.sleep(0.2)
            time.sleep(1.0)
            verdict, stored = stack.verdicts.of(seed), stored_verdicts(args.out, since=count).get(seed)
            ok = expert_drove and (stored if stored is not None else bool(verdict is not None and verdict.success))
            results.append({"seed": seed, "success": ok, "cockpit_rc": rc, "detail": verdict.detail if verdict else None,
                            "wall_s": round(time.monotonic() - t0, 1)})
            if how:
                results[-1]["round"] = how
            done = sum(r["success"] for r in results)
            bar = "#" * round(30 * (i + 1) / args.episodes)
            print(f"[{bar:<30}] {i + 1}/{args.episodes} seed {seed}: {'success' if ok else 'failed':7} "
                  f"expert {done}/{i + 1} ({100 * done / (i + 1):.0f} %), {results[-1]['wall_s']:.0f} s"
                  + (f", {how}" if how else "")
                  + ("" if ok else f" ({results[-1]['detail']})"), flush=True)
        if states is not None:
            states.close()
    saved = saved_episodes(args.out) - before
    n_ok = sum(r["success"] for r in results)
    summary = {"task": args.task, "episodes": len(results), "expert_successes": n_ok,
               "policy_alone": sum(r.get("round") == NOT_DRIVEN[1] for r in results),
               "expert_success_rate": n_ok / max(len(results), 1), "saved_episodes": saved,
               "wall_s": round(time.monotonic() - t_start, 1), "episodes_detail": results}
    print(f"homie-policy collect: {len(results)} episodes of {args.task}, the expert succeeded in {n_ok} "
          f"({100 * n_ok / max(len(results), 1):.0f} %); {saved} saved into {args.out}")
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2))
    return 0


entry = console(main)

if __name__ == "__main__":
    sys.exit(main())
