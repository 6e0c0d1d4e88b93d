"""`homie-cockpit`: drive a robot from an input device over Zenoh."""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

from homie_drive.config import DriveConfig
from homie_cockpit.web.config import WebConfig
from homie_cockpit.inputs import INPUTS, InputError, make_input
from homie_drive.script import shipped_scripts
from homie_drive.lease_client import LeaseError
from homie_cli.commands import Subcommand, console, dispatch, program_parser
from homie_cli.options import add_options, from_args
from homie_common.keys import check_id
from homie_common.links import describe_links, log_link_events, open_session_with_links
from homie_common.profiles import load_profile
from homie_common.session import DEFAULT_ENDPOINT, SessionError, ShutdownSignal, ZenohOptions, add_zenoh_args, open_session

log = logging.getLogger("homie.cockpit")


SUBCOMMANDS = {
    "robots": Subcommand("the robots reachable now, found by name: mode, lease holder, cameras (--json)",
                         "homie_cockpit.robots_cli:main"),
    "lease": Subcommand("the lease by hand: status, acquire, release, transfer, engage, damp, reset, standup",
                        "homie_cockpit.lease_cli:main"),
    "devices": Subcommand("list the cockpit devices found on serial ports (or --emulate them)", "homie_cockpit.cli:devices_main"),
    "emulate": Subcommand("run byte-exact device emulators on pseudo-terminals: all, or `emulate exo`",
                          "homie_cockpit.cli:emulate_main"),
    "setup": Subcommand("set up the exoskeleton's servos (ids, baud rate): `setup exo`", "homie_cockpit.cli:setup_main"),
    "calibrate": Subcommand("calibrate a device: `calibrate exo|gloves|pedals`", "homie_cockpit.cli:calibrate_main"),
    "read": Subcommand("print a device's readings: `read exo|gloves|pedals`", "homie_cockpit.cli:read_main"),
}


def build_parser() -> argparse.ArgumentParser:
    p = program_parser("homie-cockpit", "Drive a homie robot from an input device.", SUBCOMMANDS)
    p.add_argument(
        "--input",
        nargs="+",
        metavar=("NAME", "ARG"),
        default=["keyboard"],
        help=f"input device: {' | '.join(INPUTS)}; `script FILE|NAME` replays a script, a file or a shipped one "
             f"({', '.join(shipped_scripts())}) (default keyboard)",
    )
    add_options(p, DriveConfig)
    p.add_argument(
        "--emulate", action="store_true",
        help="emulate every device (exoskeleton, gloves, pedals) on ptys and drive from them (replaces --input)",
    )
    p.add_argument("--emulate-script", metavar="FILE", help="motion script for --emulate (default: a looping demo)")
    p.add_argument("--web", metavar="HOST:PORT", help="serve the operator's web page (FPV, status, controls)")
    p.add_argument("--reset-scene", type=int, metavar="SEED",
                   help="a simulated task scene: once holding the lease, start a new episode laid out for SEED "
                        "(-1: the next seed)")
    p.add_argument("--camera", default="head", help="video camera shown on the web page (default head)")
    add_options(p.add_argument_group("operator page (--web)"), WebConfig)
    p.add_argument("--json", type=Path, metavar="FILE",
                   help="write a JSON summary of what was sent on exit")
    p.add_argument("-v", "--verbose", action="store_true")
    add_zenoh_args(p, role_default=DEFAULT_ENDPOINT)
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
    name, *rest = args.input
    if len(rest) > 1:
        print(f"homie-cockpit: error: --input {name} takes at most one argument", file=sys.stderr)
        return 2
    try:
        cfg = from_args(DriveConfig, args)
        web_cfg = from_args(WebConfig, args)
        check_id("robot", cfg.robot)
        profile = load_profile(cfg.profile)
        device = _emulated_input(args, profile) if args.emulate else make_input(name, rest[0] if rest else None, profile)
        zopts = ZenohOptions.from_args(args, default_connect=DEFAULT_ENDPOINT)
        shutdown = ShutdownSignal().install()
        session = open_session_with_links(zopts)
        log_link_events(session, log)
    except (InputError, SessionError, ValueError) as exc:
        print(f"homie-cockpit: error: {exc}", file=sys.stderr)
        return 2
    from homie_drive.driver import Driver
    from homie_drive.status import StatusLine

    if hasattr(device, "attach"):
        device.attach(session, cfg.robot)
    cockpit = Driver(cfg, profile, device, session, shutdown, StatusLine(),
                     open_session=lambda: open_session(zopts.second_session()))
    if hasattr(device, "attach"):  # its own subscriptions follow a half-open move
        cockpit.on_moved.append(lambda fresh: device.attach(fresh, cockpit.cfg.robot))
    web = None
    try:
        if args.web:
            web = _start_web(args, web_cfg, cockpit)
        if cfg.take_over_at is not None and not _wait_until(cfg.take_over_at, shutdown):
            log.info("interrupted before taking the lease")
            return 0
        cockpit.take_control()
        if args.reset_scene is not None:
            reply = cockpit.reset_scene(None if args.reset_scene < 0 else args.reset_scene)
            if reply is None or not reply.ok:
                raise RuntimeError(f"scene reset refused: {'no answer' if reply is None else reply.reason}")
        stats = cockpit.run()
        links = describe_links(session)  # which link each stream rode, for --json
        if web is not None and not shutdown.is_set():
            log.info("input ended; the operator page stays up until Ctrl-C")
            shutdown.wait()
    except (LeaseError, ValueError, RuntimeError) as exc:
        print(f"homie-cockpit: error: {exc}", file=sys.stderr)
        return 3 if isinstance(exc, LeaseError) else 2
    finally:
        if web is not None:
            web.stop()
            for receiver in (web.video, web.outside):  # those of the robot the page watched last
                if receiver is not None:
                    receiver.close()
        cockpit.close()
        session.close()
    log.info(
        "sent %d packets in %.2f s (%.1f Hz, %d overruns), ended by %s",
        stats.sent, stats.duration_s, stats.sent / max(stats.duration_s, 1e-9), stats.overruns, stats.ended_by,
    )
    if args.json:
        report = {**stats.to_dict(), "links": links, "command_path": cockpit.stages.summary()}
        args.json.write_text(json.dumps(report, indent=2))
    return 0


def _wait_until(unix_s: float, shutdown) -> bool:
    """Everything ready, hold off taking the lease until `unix_s`; False: Ctrl-C ended the wait."""
    left = unix_s - time.time()
    if left > 0:
        log.info("ready; taking the lease in %.1f s", left)
        return not shutdown.wait(left)
    log.info("ready %.1f s after the moment asked to take the lease: taking it now", -left)
    return not shutdown.is_set()


DEVICES = ("exo", "gloves", "pedals")


def devices_main(argv: list[str]) -> int:
    return _device_command(["devices", *argv])


def emulate_main(argv: list[str]) -> int:
    return _device_command(["emulate", *argv])


def setup_main(argv: list[str]) -> int:
    return _device_command(["setup", *argv])


def calibrate_main(argv: list[str]) -> int:
    return _device_command(["calibrate", *argv])


def read_main(argv: list[str]) -> int:
    return _device_command(["read", *argv])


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


def page_cameras(cockpit, camera: str, outside_camera: str):
    """robot -> (its FPV receiver, its outside-view receiver), opened on the driver's session as it
    is then: a half-open move gives the driver a new one, and the page reopens them there."""
    from homie_common.video import VideoReceiver

    def cameras(robot: str):
        # Both go to the page as received: nothing here needs their pixels (the browser decodes
        # them; the header still says whether a frame is a JPEG of its size). Decoding the FPV
        # here too cost this process about 3 ms of CPU a frame, on a machine the camera fills.
        return (VideoReceiver(cockpit.session, robot, camera, decode=False),
                VideoReceiver(cockpit.session, robot, outside_camera, decode=False))
    return cameras


def _start_web(args, web_cfg: WebConfig, cockpit):
    """The page, its FPV receiver and its outside-view receiver; prints the page's address."""
    from homie_cockpit.web.server import WebCockpit, parse_host_port

    host, port = parse_host_port(args.web)
    cameras = page_cameras(cockpit, args.camera, web_cfg.outside_camera)
    video, outside = cameras(cockpit.cfg.robot)
    web = WebCockpit(cockpit, video, host, port, web_cfg, outside, cameras=cameras)
    cockpit.on_moved.append(lambda _fresh: web.reopen())
    web.start()
    print(f"homie-cockpit: operator page: {web.address}", file=sys.stderr, flush=True)
    return web


entry = console(main)  # the console script: exits as soon as main returns (homie_cli.commands.exit_now)

if __name__ == "__main__":
    sys.exit(main())
