"""`homie-robot`: run one robot (simulated or real), or the robots of a shared simulated world, as a Zenoh process."""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from homie_cli.commands import Subcommand, console, dispatch, program_parser
from homie_cli.options import add_options, from_args
from homie_common.keys import RobotKeys, check_id
from homie_common.profiles import RobotProfile, load_profile
from homie_common.session import (
    DEFAULT_ENDPOINT, SessionError, ShutdownSignal, ZenohOptions, add_zenoh_args, build_config, open_session,
)
from homie_sim.assets import AssetError
from homie_sim.scene import all_scenes, get_scene
from homie_sim.tasks import TASKS
from homie_robot.backends import BackendOptions, make_backend
from homie_robot.config import RobotServiceConfig
from homie_robot.g1dds.config import DdsConfig
from homie_robot.loco.shipped import resolve_policy
from homie_robot.supervisor import SafetyConfig

if TYPE_CHECKING:
    from homie_robot.loco.runner import LocoRunner

log = logging.getLogger("homie.robot")


SUBCOMMANDS = {
    "eval-loco": Subcommand("score a π_loco checkpoint in MuJoCo (survival, tracking, squat sweep)",
                            "homie_robot.loco.eval_cli:main"),
    "rehearse": Subcommand("play cockpit scripts in a scene through the robot's target shaping, no services",
                           "homie_robot.rehearse_cli:main"),
}


def build_parser() -> argparse.ArgumentParser:
    p = program_parser("homie-robot", "Run a homie robot service (the MuJoCo G1 with --sim).", SUBCOMMANDS)
    p.add_argument("--sim", action="store_true", help="drive the MuJoCo G1 instead of hardware (= --backend sim)")
    p.add_argument("--backend", choices=("sim", "unitree", "kinematic"),
                   help="sim: MuJoCo G1; unitree: the real G1 over DDS; kinematic: no physics, joints follow their "
                        "targets (network scale tests only)")
    p.add_argument("--dds", action="store_true",
                   help="with --sim: be a G1 on DDS (rt/lowstate out, rt/lowcmd in, 500 Hz) for any program that "
                   "drives one, instead of a homie robot service (no Zenoh, no π_loco)")
    p.add_argument(
        "--robot", action="append", metavar="ID",
        help="robot id, the key prefix homie/<robot>/ (default g1a); with --scene, once per robot (default g1a, g1b)",
    )
    p.add_argument(
        "--scene", choices=sorted(all_scenes()),
        help="sim: a world with props (handover: two G1s facing each other, an apple on a pedestal beside them; "
        "the π_auto tasks pick-place and squat-pick: one G1 on π_loco, props placed at random per episode)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="N",
                   help="task scenes: the first episode's layout; each reset without a seed takes the next (default 0)")
    p.add_argument(
        "--policy", metavar="CKPT|none",
        help="π_loco checkpoint (.npz weights, .onnx; .pt TorchScript with --allow-torchscript) the legs run; "
        "default in sim: the one homie ships (trained with "
        "homie-train-loco), with --scene or on hardware: none; none: legs hold the default pose",
    )
    p.add_argument("--policy-profile", metavar="NAME|TOML", help="policy layout (default: CKPT's .toml, else homie_g1)")
    p.add_argument(
        "--harness",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="sim: elastic band holding the pelvis up (default: on only with --policy none)",
    )
    add_options(p, RobotServiceConfig)
    add_options(p.add_argument_group("safety"), SafetyConfig)
    add_options(p.add_argument_group("the G1 over DDS (--backend unitree, --sim --dds)"), DdsConfig)
    p.add_argument("-v", "--verbose", action="store_true")
    add_zenoh_args(p, role_default=f"listen on {DEFAULT_ENDPOINT}")
    return p


def main(argv: list[str] | None = None) -> int:
    return dispatch(sys.argv[1:] if argv is None else argv, SUBCOMMANDS, run)


def run(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    backend_name = "sim" if args.sim else args.backend
    if backend_name is None:
        print("homie-robot: error: choose --sim (MuJoCo G1) or --backend unitree (the real G1)", file=sys.stderr)
        return 2
    if args.dds:
        return run_dds_sim(args, backend_name)
    mark, phases = time.monotonic(), {}  # where start-up time goes (bench/bench_startup.py)

    def phase(name: str) -> None:
        nonlocal mark
        now = time.monotonic()
        phases[name], mark = now - mark, now

    try:
        robots = robot_ids(args, backend_name)
        zopts = ZenohOptions.from_args(args, default_listen=DEFAULT_ENDPOINT)
        build_config(zopts)  # a missing config file or a bad endpoint is said now, not after loading the model
        cfgs = [service_config(args, robot, backend_name) for robot in robots]
        cfg = cfgs[0]
        profile = load_profile(cfg.profile)
        phase("config")
        locomotion = {c.robot: load_locomotion(c, profile) for c in cfgs}
        phase("pi_loco")
        world = None
        if args.scene:
            from homie_robot.backends.shared_world import SharedWorld

            task = TASKS.get(args.scene)
            world = SharedWorld(profile, get_scene(args.scene), robots, harness=cfg.harness, task=task, seed=args.seed,
                                physics_hz=cfg.physics_hz)
            backends = {r: world.view(r) for r in robots}
        else:
            opts = BackendOptions(harness=cfg.harness, physics_hz=cfg.physics_hz, dds=from_args(DdsConfig, args))
            backends = {cfg.robot: make_backend(cfg.backend, profile, opts)}
        phase("backend")
        shutdown = ShutdownSignal().install()
        session = open_session(zopts)
        phase("zenoh")
        taken = [r for r in robots if already_alive(session, r)]
        phase("id_check")
        if taken:
            session.close()
            raise ValueError(f"robot {', '.join(taken)} is already running on this network "
                             "(two services for one id would both answer for it): choose another --robot")
    except (AssetError, SessionError, ValueError, RuntimeError) as exc:
        print(f"homie-robot: error: {exc}", file=sys.stderr)
        return 2
    from homie_robot.service import RobotService

    failed: list[str] = []
    try:
        log.info(
            "%s: %s backend%s, %s, %.0f Hz control x%.2g speed, harness %s, legs: %s",
            ", ".join(robots), cfg.backend, f" (scene {args.scene}, one world)" if args.scene else "",
            ", ".join(zopts.listen) or "config endpoints", cfg.control_hz, cfg.speed,
            "on" if cfg.harness else "off", cfg.policy or "default pose (no policy)",
        )
        log.info("start-up: %s", ", ".join(f"{k} {v:.2f} s" for k, v in phases.items()))
        if cfg.accept_unauthenticated:
            log.warning("accepting plain v1 command packets: anyone who can publish on the command key can drive")
        services = {c.robot: RobotService(c, profile, backends[c.robot], session, shutdown, locomotion[c.robot]) for c in cfgs}
        if world is None:
            services[cfg.robot].run()
        else:
            from homie_robot.together import run_together

            failed = run_together(services, world, shutdown)
    finally:
        session.close()
        for b in backends.values():
            b.close()
    log.info("%s: stopped", ", ".join(robots))
    return 1 if failed else 0


def run_dds_sim(args: argparse.Namespace, backend: str) -> int:
    """`--sim --dds`: the MuJoCo G1 behind the G1's DDS topics until Ctrl-C."""
    from homie_robot.g1dds.simg1 import SimG1
    from homie_robot.g1dds.transport import DdsNode, SdkMissing

    try:
        if backend != "sim" or args.scene:
            raise ValueError("--dds makes the simulated G1 a DDS robot: use it with --sim and without --scene")
        cfg = from_args(DdsConfig, args)
        profile = load_profile(from_args(RobotServiceConfig, args).profile)
        sim = SimG1(profile, DdsNode(cfg.domain, cfg.interface), cfg, harness_always=bool(args.harness))
    except (AssetError, SdkMissing, ValueError, RuntimeError) as exc:
        print(f"homie-robot: error: {exc}", file=sys.stderr)
        return 2
    shutdown = ShutdownSignal().install()
    log.info("simulated G1 on DDS domain %d, interface %s: publishing rt/lowstate at %.0f Hz, obeying rt/lowcmd; "
             "in the harness %s", cfg.domain, cfg.interface or "chosen by CycloneDDS", 1.0 / sim.dt,
             "always" if sim.harness_always else f"until commanded for {cfg.hang_s:g} s")
    try:
        sim.run(shutdown)
    finally:
        sim.close()
    if cfg.json:
        Path(cfg.json).write_text(json.dumps(sim.summary(), indent=1))
    c = sim.counters
    log.info("stopped: %d steps, rt/lowcmd %d taken, %d bad CRC, %d not G1 samples, %d overruns",
             c.steps, c.commands, c.bad_crc, c.bad_samples, c.overruns)
    return 0


def already_alive(session, robot: str, timeout_s: float = 1.0) -> bool:
    """True if a robot service with this id holds its liveliness token on the network now."""
    key = RobotKeys(robot).alive("robot", robot)
    return any(reply.ok is not None for reply in session.liveliness().get(key, timeout=timeout_s))


def robot_ids(args: argparse.Namespace, backend: str) -> list[str]:
    """The robots this process runs: one, or one per place in the scene."""
    if args.scene is None:
        if args.robot and len(args.robot) > 1:
            raise ValueError("several --robot ids run in one process only in a shared world: add --scene handover")
        robots = args.robot or ["g1a"]
    else:
        if backend != "sim":
            raise ValueError("--scene is a simulated world: use it with --sim")
        n = len(get_scene(args.scene).placements)
        robots = args.robot or [f"g1{chr(ord('a') + i)}" for i in range(n)]
        if len(robots) != n:
            raise ValueError(f"scene {args.scene} holds {n} robots: give --robot {n} times (or not at all), got {len(robots)}")
    for r in robots:
        check_id("robot", r)
    return robots


def service_config(args: argparse.Namespace, robot: str, backend: str) -> RobotServiceConfig:
    policy = resolve_policy(args.policy, backend, args.scene)
    return from_args(
        RobotServiceConfig, args,
        robot=robot,
        backend=backend,
        safety=from_args(SafetyConfig, args),
        harness=args.harness if args.harness is not None else policy is None,
        policy=policy,
        policy_profile=args.policy_profile,
    )


def load_locomotion(cfg: RobotServiceConfig, profile: RobotProfile) -> LocoRunner | None:
    """Each robot its own π_loco instance: the runner keeps per-robot history."""
    if cfg.policy is None:
        return None
    from homie_robot.loco.runner import LocoRunner

    return LocoRunner.from_checkpoint(cfg.policy, profile, cfg.policy_profile, cfg.allow_torchscript)


entry = console(main)  # the console script: exits as soon as main returns (homie_cli.commands.exit_now)

if __name__ == "__main__":
    sys.exit(main())
