"""`homie-cockpit`: drive a robot from an input device over Zenoh."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from homie_cockpit.config import CockpitConfig
from homie_cockpit.inputs import INPUTS, InputError, make_input
from homie_cockpit.lease_client import LeaseError
from homie_common.keys import check_id
from homie_common.links import describe_links, log_link_events, open_session_with_links
from homie_common.profiles import load_profile
from homie_common.session import DEFAULT_ENDPOINT, SessionError, ShutdownSignal, ZenohOptions, add_zenoh_args

log = logging.getLogger("homie.cockpit")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="homie-cockpit",
        description="Drive a homie robot from an input device. `homie-cockpit lease --help`: the lease by hand.",
    )
    p.add_argument("--robot", default="g1a", help="robot id to drive (default g1a)")
    p.add_argument(
        "--input",
        nargs="+",
        metavar=("NAME", "ARG"),
        default=["keyboard"],
        help=f"input device: {' | '.join(INPUTS)}; `script FILE` replays a script (default keyboard)",
    )
    p.add_argument("--rate", type=float, default=250.0, help="packets per second (default 250)")
    p.add_argument("--copies", type=int, default=1,
                   help="put each packet N times (default 1); 2 on a lossy UDP link: the robot keeps the first "
                        "copy and counts the rest as repeats")
    p.add_argument("--source-id", type=int, help="this cockpit's source id, 0..65535 (default random)")
    p.add_argument("--name", default="cockpit", help="name shown to other operators")
    p.add_argument("--profile", default="g1", help="robot profile name or TOML path (default g1)")
    p.add_argument("--lease-wait", type=float, default=10.0, help="seconds to wait for the robot (default 10)")
    p.add_argument(
        "--rt-priority", type=int, default=10,
        help="SCHED_FIFO priority of the sender and Zenoh threads, 0 to disable (default 10)",
    )
    p.add_argument("--wait-for-lease", action="store_true", help="wait in line while another source holds the lease")
    p.add_argument(
        "--auto", action="store_true",
        help="send as an autonomous source (SOURCE_AUTO), as a policy does; an operator may take over",
    )
    p.add_argument(
        "--emulate", action="store_true",
        help="emulate every device (exoskeleton, gloves, pedals) on ptys and drive from them (replaces --input)",
    )
    p.add_argument("--emulate-script", metavar="FILE", help="motion script for --emulate (default: a looping demo)")
    p.add_argument("--web", metavar="HOST:PORT", help="serve the operator's web page (FPV, status, controls)")
    p.add_argument("--camera", default="head", help="video camera shown on the web page (default head)")
    p.add_argument("--stats-json", type=Path, help="write a JSON summary of what was sent on exit")
    p.add_argument("-v", "--verbose", action="store_true")
    add_zenoh_args(p, role_default=DEFAULT_ENDPOINT)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["lease"]:
        from homie_cockpit.lease_cli import main as lease_main

        return lease_main(argv[1:])
    if argv[:1] and argv[0] in DEVICE_COMMANDS:
        return _device_command(argv)
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    name, *rest = args.input
    if len(rest) > 1:
        print(f"homie-cockpit: error: --input {name} takes at most one argument", file=sys.stderr)
        return 2
    try:
        check_id("robot", args.robot)
        cfg_kwargs = {} if args.source_id is None else {"source_id": args.source_id}
        cfg = CockpitConfig(
            robot=args.robot,
            profile=args.profile,
            rate_hz=args.rate,
            copies=args.copies,
            name=args.name,
            lease_wait_s=args.lease_wait,
            rt_priority=args.rt_priority,
            auto=args.auto,
            queue_for_lease=args.wait_for_lease,
            **cfg_kwargs,
        )
        profile = load_profile(cfg.profile)
        device = _emulated_input(args, profile) if args.emulate else make_input(name, rest[0] if rest else None, profile)
        zopts = ZenohOptions.from_args(args, default_connect=DEFAULT_ENDPOINT)
        shutdown = ShutdownSignal().install()
        session = open_session_with_links(zopts)
        log_link_events(session, log)
    except (InputError, SessionError, ValueError) as exc:
        print(f"homie-cockpit: error: {exc}", file=sys.stderr)
        return 2
    from homie_cockpit.cockpit import Cockpit
    from homie_cockpit.status import StatusLine

    cockpit = Cockpit(cfg, profile, device, session, shutdown, StatusLine())
    web = video = None
    try:
        if args.web:
            web, video = _start_web(args, cockpit, session)
        cockpit.take_control()
        stats = cockpit.run()
        links = describe_links(session)  # which link each stream rode, for --stats-json
        if web is not None and not shutdown.is_set():
            log.info("input ended; the operator page stays up until Ctrl-C")
            shutdown.wait()
    except (LeaseError, ValueError, RuntimeError) as exc:
        print(f"homie-cockpit: error: {exc}", file=sys.stderr)
        return 3 if isinstance(exc, LeaseError) else 2
    finally:
        if web is not None:
            web.stop()
        if video is not None:
            video.close()
        cockpit.close()
        session.close()
    log.info(
        "sent %d packets in %.2f s (%.1f Hz, %d overruns), ended by %s",
        stats.sent, stats.duration_s, stats.sent / max(stats.duration_s, 1e-9), stats.overruns, stats.ended_by,
    )
    if args.stats_json:
        report = {**stats.to_dict(), "links": links, "command_path": cockpit.stages.summary()}
        args.stats_json.write_text(json.dumps(report, indent=2))
    return 0


DEVICE_COMMANDS = ("emulate", "setup", "calibrate", "read", "devices")
DEVICES = ("exo", "gloves", "pedals")


def _device_command(argv: list[str]) -> int:
    """`homie-cockpit emulate [exo]`, `devices`, `setup exo`, `calibrate|read exo|gloves|pedals`."""
    from homie_cockpit.devices.rig import cli as rig_cli

    command, device = argv[0], argv[1] if len(argv) > 1 else None
    if command == "devices":
        return rig_cli.main_devices(argv[1:])
    if command == "emulate" and (device is None or device.startswith("-") or device == "all"):
        return rig_cli.main_emulate_all(argv[2:] if device == "all" else argv[1:])
    supported = {"setup": ("exo",)}.get(command, DEVICES)
    if device not in supported:
        print(f"homie-cockpit {command}: choose a device: {', '.join(supported)}", file=sys.stderr)
        return 2
    if device == "exo":
        from homie_cockpit.devices.dynamixel.cli import COMMANDS

        return COMMANDS[command](argv[2:])
    if command == "calibrate":
        return (rig_cli.main_calibrate_gloves if device == "gloves" else rig_cli.main_calibrate_pedals)(argv[2:])
    if command == "read":
        return rig_cli.main_read_boards(device, argv[2:])
    print(f"homie-cockpit {command} {device}: not a command (gloves and pedals stream: emulate them all with "
          "`homie-cockpit emulate`)", file=sys.stderr)
    return 2


def _emulated_input(args, profile):
    """`--emulate`: every device's emulator in its own process, and the rig input reading them."""
    from homie_cockpit.devices.rig import build, motion
    from homie_cockpit.devices.rig.emulated import EmulatedRig

    try:
        script = motion.load(args.emulate_script) if args.emulate_script else None
    except motion.MotionScriptError as e:
        raise InputError(str(e)) from None
    rig = EmulatedRig(script).start()
    paths = rig.paths()
    log.info("emulated devices: %s", ", ".join(f"{k} {v}" for k, v in paths.items()))
    return build.from_emulated(rig, profile)


def _start_web(args, cockpit, session):
    from homie_cockpit.web.server import WebCockpit, parse_host_port

    host, port = parse_host_port(args.web)
    try:
        from homie_common.video import VideoReceiver
    except ImportError:
        log.warning("homie_video is not installed: the page shows no video")
        video = None
    else:
        video = VideoReceiver(session, args.robot, args.camera)
    web = WebCockpit(cockpit, video, host, port)
    web.start()
    return web, video


if __name__ == "__main__":
    sys.exit(main())
