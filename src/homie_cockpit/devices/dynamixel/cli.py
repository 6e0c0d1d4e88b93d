"""Command-line entry points for the exoskeleton: emulate, setup, calibrate, read.

Each `main_*(argv)` returns an exit status, so `homie-cockpit` can mount them as
subcommands; until then `python -m homie_cockpit.devices.dynamixel.cli NAME ...` runs them.
"""

from __future__ import annotations

import argparse
import random
import signal
import sys
import time
from collections.abc import Sequence

import numpy as np

from homie_cockpit.devices.dynamixel import calibration as cal
from homie_cockpit.devices.dynamixel.angles import JOINT_NAMES, AngleMap
from homie_cockpit.devices.dynamixel.emulator import EmulatorConfig, ServoChainEmulator
from homie_cockpit.devices.dynamixel.errors import ExoError
from homie_cockpit.devices.dynamixel.exo import ExoArms, ExoConfig
from homie_cockpit.devices.dynamixel.motion import HornModel, hold, through_horns, wave
from homie_cockpit.devices.dynamixel.servo_setup import SetupConfig, setup
from homie_cockpit.devices.dynamixel.wire import WireConfig


# ---- emulate --------------------------------------------------------------------------------
def emulate_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="homie-cockpit emulate", description="Emulate the exoskeleton's servo chain on a pty.")
    p.add_argument("--servos", type=int, default=14, help="number of XL330s (default 14)")
    p.add_argument("--first-id", type=int, default=1, help="ID of the first servo (default 1)")
    p.add_argument("--baud", type=int, default=1_000_000, help="the servos' baud (default 1000000)")
    p.add_argument("--return-delay-us", type=int, default=0, help="Return Delay Time in µs (factory 500; default 0)")
    p.add_argument("--firmware", type=int, default=52, help="firmware version (Fast Sync Read needs >= 46)")
    p.add_argument("--wire", action="store_true", help="delay replies as a real bus would (baud, RDT, latency timer)")
    p.add_argument("--latency-ms", type=float, default=1.0, help="USB latency timer for --wire (default 1)")
    p.add_argument("--silent", type=int, nargs="*", default=[], metavar="ID", help="servos that never answer")
    p.add_argument("--link", help="also make this path a symlink to the pty (a stable name, like /dev/serial/by-id)")
    p.add_argument("--pose", choices=("wave", "zero", "reach"), default="wave",
                   help="what the arms do: wave slowly (default), or hold a calibration pose")
    p.add_argument("--period", type=float, default=6.0, help="seconds per wave (default 6)")
    p.add_argument("--horn-seed", type=int, help="mount the horns at random n and s (seeded), to practise calibration")
    return p


def main_emulate_exo(argv: Sequence[str] | None = None) -> int:
    a = emulate_parser().parse_args(argv)
    arms = wave(a.period) if a.pose == "wave" else hold({"zero": cal.POSE_ZERO, "reach": cal.POSE_REACH}[a.pose].q)
    joints = arms if a.servos == 14 else (lambda t: [arms(t)[i % 14] for i in range(a.servos)])
    horns = HornModel.identity(a.servos)
    if a.horn_seed is not None:
        rng = random.Random(a.horn_seed)
        horns = HornModel(tuple(rng.randrange(4) for _ in range(a.servos)), tuple(rng.choice((1, -1)) for _ in range(a.servos)))
    config = EmulatorConfig.chain(
        a.servos, a.first_id, baud=a.baud, return_delay_us=a.return_delay_us, firmware=a.firmware, silent=a.silent,
        wire=WireConfig(a.latency_ms) if a.wire else None, link=a.link,
    )
    emu = ServoChainEmulator(config, through_horns(joints, horns)).open()
    print(emu.pty_path, flush=True)
    timing = f"wire model on, {a.latency_ms:g} ms latency timer" if a.wire else "replies at once"
    print(f"{a.servos} emulated XL330-M288-T, IDs {a.first_id}..{a.first_id + a.servos - 1}, at {a.baud} baud on "
          f"{emu.path} ({timing}); arms: {a.pose}. Ctrl-C stops.", file=sys.stderr, flush=True)
    if a.horn_seed is not None:
        print(f"horns: n={list(horns.n)} s={list(horns.s)}", file=sys.stderr, flush=True)
    signal.signal(signal.SIGTERM, lambda *_: emu.stop())
    try:
        emu.run()
    except KeyboardInterrupt:
        pass
    finally:
        emu.close()
    return 0


# ---- shared bus arguments ----------------------------------------------------------------------------
def _add_bus_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", action="append", required=True,
                   help="the U2D2's device (give it twice for one bus per arm: left, then right)")
    p.add_argument("--baud", type=int, default=1_000_000, help="bus baud (default 1000000; 4000000 supported)")
    p.add_argument("--latency-ms", type=float, help="the adapter's latency timer for timeouts (default: read sysfs, else 16)")
    p.add_argument("--method", choices=("auto", "fast", "sync"), default="auto", help="group read (default auto)")
    p.add_argument("--serial", help="device serial for the calibration file (needed on a pty)")


def _exo_config(a: argparse.Namespace) -> ExoConfig:
    kw = {"baud": a.baud, "latency_timer_ms": a.latency_ms, "method": a.method, "serial": a.serial}
    if len(a.port) == 1:
        return ExoConfig.one_bus(a.port[0], **kw)
    if len(a.port) == 2:
        return ExoConfig.two_buses(a.port[0], a.port[1], **kw)
    raise SystemExit("give --port once (one bus) or twice (left arm, right arm)")


# ---- setup -------------------------------------------------------------------------------------
def main_setup_exo(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="homie-cockpit setup-exo", description="Return Delay Time 0 and a fast baud on every servo.")
    p.add_argument("--port", required=True)
    p.add_argument("--ids", type=int, nargs="+", default=list(range(1, 15)), help="servo IDs (default 1..14)")
    p.add_argument("--baud-now", type=int, default=57_600, help="the servos' current baud (factory 57600)")
    p.add_argument("--baud", type=int, default=1_000_000, help="the new baud (default 1000000)")
    p.add_argument("--return-delay-us", type=int, default=0)
    p.add_argument("--latency-ms", type=float)
    a = p.parse_args(argv)
    try:
        setup(SetupConfig(a.port, tuple(a.ids), a.baud_now, a.baud, a.return_delay_us, a.latency_ms))
    except (ExoError, ValueError, OSError) as e:
        print(f"setup failed: {e}", file=sys.stderr)
        return 1
    return 0


# ---- calibrate -------------------------------------------------------------------------------------
def main_calibrate_exo(argv: Sequence[str] | None = None, prompt=input) -> int:
    p = argparse.ArgumentParser(prog="homie-cockpit calibrate-exo", description="Solve the exoskeleton's n and s from two poses.")
    _add_bus_args(p)
    p.add_argument("--dir", help="calibration folder (default ~/.config/homie/calibration)")
    p.add_argument("--file", help="write the calibration to this file instead")
    a = p.parse_args(argv)
    try:
        with ExoArms(_exo_config(a)) as arms:
            result, path = cal.calibrate_exo(arms, wait=lambda msg: prompt(msg + " "), directory=a.dir, path=a.file)
    except ExoError as e:
        print(f"calibration failed: {e}", file=sys.stderr)
        return 1
    for j in result.joints:
        print(f"  {j.name:28s} n={j.n:+d} s={j.s:+d}")
    print(f"saved {path}")
    return 0


# ---- read -----------------------------------------------------------------------------------------
def main_read_exo(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="homie-cockpit read-exo", description="Print the exoskeleton's joint angles.")
    _add_bus_args(p)
    p.add_argument("--dir", help="calibration folder (default ~/.config/homie/calibration)")
    p.add_argument("--file", help="calibration file (default: the one for this device's serial)")
    p.add_argument("--raw", action="store_true", help="no calibration: servo angles as read")
    p.add_argument("--duration", type=float, default=5.0)
    a = p.parse_args(argv)
    config = _exo_config(a)
    try:
        if a.raw:
            angles = AngleMap.identity()
        else:
            probe = ExoArms(config)
            angles = (cal.load(a.file) if a.file else cal.load(cal.calibration_path(probe.device_serial(), a.dir))).angle_map()
        with ExoArms(config, angles) as arms:
            end = time.monotonic() + a.duration
            while time.monotonic() < end:
                r = arms.read()
                if r is not None:
                    deg = " ".join(f"{v:+6.1f}" for v in np.degrees(r.q))
                    rates = "/".join(f"{x:.0f}" for x in r.rates_hz)
                    print(f"{'ok ' if r.valid else 'BAD'} {rates} Hz  {deg}", flush=True)
                time.sleep(0.1)
    except ExoError as e:
        print(f"exoskeleton: {e}", file=sys.stderr)
        return 1
    return 0


COMMANDS = {"emulate": main_emulate_exo, "setup": main_setup_exo, "calibrate": main_calibrate_exo, "read": main_read_exo}


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        print(f"usage: python -m homie_cockpit.devices.dynamixel.cli {{{','.join(COMMANDS)}}} ...", file=sys.stderr)
        print("joints (G1 arm order): " + ", ".join(JOINT_NAMES), file=sys.stderr)
        return 2
    return COMMANDS[argv[0]](argv[1:])


if __name__ == "__main__":
    sys.exit(main())
