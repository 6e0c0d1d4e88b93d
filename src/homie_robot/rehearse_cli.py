"""`homie-robot rehearse`: play cockpit scripts in a simulated scene and say where its props end up.

Before two operators (or two scripted cockpits) are started, this answers "does my
script pick the apple up?" in a few seconds: the scripts go through the robot's own
target shaping into the shared world, with no Zenoh and no services, faster than real time.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from homie_drive.frame import InputError
from homie_drive.script import ScriptInput
from homie_common.profiles import load_profile
from homie_sim.scene import all_scenes, get_scene
from homie_robot.backends.shared_world import SharedWorld
from homie_robot.rehearse import Rehearsal, rehearse


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="homie-robot rehearse", description=__doc__.splitlines()[0])
    p.add_argument("--scene", required=True, choices=sorted(all_scenes()))
    p.add_argument("--script", action="append", default=[], metavar="ROBOT=FILE",
                   help="a cockpit script for one robot of the scene (repeat per robot)")
    p.add_argument("--start", action="append", default=[], metavar="ROBOT=SECONDS",
                   help="start that robot's script this much later (an operator who is not quite in time)")
    p.add_argument("--duration", type=float, help="how long to run (default: the longest script plus 2 s)")
    p.add_argument("--every", type=float, default=2.0, help="print the props every this many seconds (default 2)")
    p.add_argument("--frames", type=Path, metavar="PNG",
                   help="also write every robot's head-camera view at each reported time: a row per robot")
    p.add_argument("--robot", action="append", metavar="ID",
                   help="robot ids in the scene's order, as given to homie-robot --scene (default g1a, g1b, ...)")
    p.add_argument("--profile", default="g1", help="robot profile (default g1)")
    return p


def pairs(items: list[str], what: str) -> dict[str, str]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key or not value:
            raise ValueError(f"{what} must look like ROBOT=VALUE, got {item!r}")
        if key in out:
            raise ValueError(f"{what} for {key} given twice")
        out[key] = value
    return out


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        profile = load_profile(args.profile)
        scene = get_scene(args.scene)
        robots = args.robot or [f"g1{chr(ord('a') + i)}" for i in range(len(scene.placements))]
        files = pairs(args.script, "--script")
        scripts = {r: ScriptInput.load(Path(f), profile) for r, f in files.items()}
        starts = {r: seconds_of(f"--start {r}", s) for r, s in pairs(args.start, "--start").items()}
        for r in (*scripts, *starts):
            if r not in robots:
                raise ValueError(f"scene {scene.name} holds robots {', '.join(robots)}, not {r!r}")
        if not scripts:
            raise ValueError("give at least one --script ROBOT=FILE")
        seconds = args.duration if args.duration is not None else \
            max(s.duration + starts.get(r, 0.0) for r, s in scripts.items()) + 2.0
        if not seconds > 0 or not args.every > 0:
            raise ValueError("--duration and --every must be positive")
    except (InputError, ValueError, OSError) as exc:
        print(f"homie-robot rehearse: error: {exc}", file=sys.stderr)
        return 2
    props = tuple(p.name for p in scene.props if p.mass > 0)
    try:
        world = SharedWorld(profile, scene, robots)
    except ValueError as exc:
        print(f"homie-robot rehearse: error: {exc}", file=sys.stderr)
        return 2
    seen = rehearse(world, scripts, seconds, start_s=starts, track=props, record_every_s=args.every)
    who = [f"{r}: {files[r]}" + (f" from {starts[r]:+g} s" if starts.get(r) else "") if r in scripts else f"{r}: at rest"
           for r in robots]
    print(f"scene {scene.name}, {seconds:g} s of physics; " + "; ".join(who))
    print("t (s)  " + "  ".join(f"{n + ' x, y, z (m)':>24}" for n in props))
    for i, t in enumerate(seen.times):
        print(f"{t:5.1f}  " + "  ".join(f"{fmt(seen.bodies[n][i]):>24}" for n in props))
    for n in props:
        touching = sorted(world.touching(n))
        print(f"{n} ends at {fmt(world.data.body(n).xpos)}, touching {', '.join(touching) or 'nothing'}")
    world.close()
    if args.frames is not None:
        from homie_sim.render import RenderError

        try:
            write_frames(args.frames, profile, scene.name, robots, seen)
        except (RenderError, OSError) as exc:
            print(f"homie-robot rehearse: error: {exc}", file=sys.stderr)
            return 2
        print(f"wrote {args.frames}")
    return 0


def write_frames(path: Path, profile, scene: str, robots: list[str], seen: Rehearsal,
                 width: int = 320, height: int = 240) -> None:
    """A PNG grid: one row per robot, its head-camera view at each recorded time left to right."""
    import cv2

    from homie_common.state import SimWorld
    from homie_sim.render import SimRenderer, build_model

    world = SimWorld(scene, tuple(robots))
    columns = []
    for robot in robots:
        renderer = SimRenderer(build_model(profile, width, height, world=world, robot=robot), width, height)
        try:
            columns.append([renderer.render(q).copy() for q in seen.qpos])
        finally:
            renderer.close()
    for robot, col in zip(robots, columns):
        for t, tile in zip(seen.times, col):
            cv2.putText(tile, f"{robot} {t:.1f} s", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    grid = np.vstack([np.hstack(col) for col in columns])
    if not cv2.imwrite(str(path), grid):
        raise OSError(f"cannot write {path}")


def seconds_of(what: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{what}={text}: not a number of seconds") from None


def fmt(v: np.ndarray) -> str:
    return ", ".join(f"{x:.3f}" for x in v)
