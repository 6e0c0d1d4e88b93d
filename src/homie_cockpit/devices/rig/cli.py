"""Entry points: `homie-cockpit emulate` (every device), `devices`, `calibrate|read gloves|pedals`.

Each `main_*(argv)` returns an exit status; `homie_cockpit.cli` mounts them.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from homie_cockpit.devices.boards.framing import TYPE_PEDALS
from homie_cockpit.devices.boards.reader import DEFAULT_BAUD, BoardConfig, BoardReader
from homie_cockpit.devices.dynamixel import calibration as exo_cal
from homie_cockpit.devices.dynamixel.angles import JOINT_NAMES
from homie_cockpit.devices.dynamixel.calibration import ExoCalibration, JointCalibration
from homie_cockpit.devices.gloves import calibration as glove_cal
from homie_cockpit.devices.gloves.gloves import FRAME_TYPES, GLOVE_PAYLOAD
from homie_cockpit.devices.pedals import calibration as pedal_cal
from homie_cockpit.devices.pedals.pedals import PEDAL_PAYLOAD
from homie_cockpit.devices.rig import motion
from homie_cockpit.devices.rig.emulated import EmulatedRig, EmulatedRigConfig
from homie_drive.frame import InputError
from homie_common.profiles import load_profile

EMULATED_SERIAL = "emulated"


# ---- emulate (every device) -------------------------------------------------------------------
def add_emulation_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--script", help="motion script for the emulated devices (default: a built-in looping demo)")
    p.add_argument("--link-dir", help="also make <dir>/exo, glove_left, glove_right, pedals symlinks to the ptys")
    p.add_argument("--exo-wire-ms", type=float, help="delay the servos' replies as a real bus would, with this latency timer")
    p.add_argument("--flip-every", type=int, default=0, help="boards: flip one bit in every Nth frame")
    p.add_argument("--garbage-every", type=int, default=0, help="boards: garbage (with fake syncs) before every Mth frame")
    p.add_argument("--seed", type=int, default=0, help="seed of the emulated gloves' sensor offsets and noise")


def emulated_rig(a: argparse.Namespace) -> EmulatedRig:
    script = motion.load(a.script) if a.script else motion.parse(motion.DEMO, "demo")
    return EmulatedRig(script, EmulatedRigConfig(
        link_dir=a.link_dir, exo_wire_latency_ms=a.exo_wire_ms, flip_every=a.flip_every,
        garbage_every=a.garbage_every, seed=a.seed,
    ))


def write_rig_files(rig: EmulatedRig, rig_file: Path, cal_dir: Path) -> None:
    """A rig config pointing at the emulated devices, and their calibrations under `cal_dir`."""
    paths = rig.paths()
    cal_dir.mkdir(parents=True, exist_ok=True)
    identity = ExoCalibration(EMULATED_SERIAL, tuple(JointCalibration(n, 0, 1) for n in JOINT_NAMES),
                              (0.0,) * len(JOINT_NAMES), "factory (emulator)")
    exo_cal.save(identity, exo_cal.calibration_path(EMULATED_SERIAL, cal_dir))
    for side, cal in rig.glove_calibrations().items():
        glove_cal.save(cal, glove_cal.calibration_path(side, f"{EMULATED_SERIAL}-{side}", cal_dir))
    pedal_cal.save(rig.pedal_calibration(), EMULATED_SERIAL, pedal_cal.calibration_path(EMULATED_SERIAL, cal_dir))
    rig_file.write_text(
        f'[exo]\nports = ["{paths["exo"]}"]\nbaud = {rig.config.exo_baud}\nserial = "{EMULATED_SERIAL}"\n\n'
        f'[gloves]\nleft = "{paths["glove_left"]}"\nright = "{paths["glove_right"]}"\nhand = "dex3_1"\n'
        f'left_serial = "{EMULATED_SERIAL}-left"\nright_serial = "{EMULATED_SERIAL}-right"\n\n'
        f'[pedals]\nport = "{paths["pedals"]}"\nserial = "{EMULATED_SERIAL}"\n\n'
        f'[calibration]\ndir = "{cal_dir}"\n'
    )


def main_emulate_all(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="homie-cockpit emulate",
        description="Emulate every cockpit device on ptys: 14 XL330 servos, two gloves, the pedal box. "
                    "`homie-cockpit emulate exo --help`: the servo chain alone, with more options.")
    add_emulation_args(p)
    p.add_argument("--write-rig", type=Path, help="write a rig config for `--input rig FILE` (and the devices' calibrations)")
    p.add_argument("--calibration-dir", type=Path, help="where --write-rig puts the calibrations (default: beside it)")
    a = p.parse_args(argv)
    try:
        rig = emulated_rig(a).start()
    except (motion.MotionScriptError, OSError, RuntimeError) as e:
        print(f"homie-cockpit emulate: {e}", file=sys.stderr)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        if a.write_rig:
            write_rig_files(rig, a.write_rig, a.calibration_dir or a.write_rig.parent / "calibration")
        print(json.dumps(rig.paths()), flush=True)
        for name, path in rig.paths().items():
            print(f"  {name:12s} {path}", file=sys.stderr)
        print(f"servos at {rig.config.exo_baud} baud, gloves {rig.config.glove_rate_hz:g} Hz and pedals "
              f"{rig.config.pedal_rate_hz:g} Hz at {DEFAULT_BAUD} baud. Ctrl-C stops.", file=sys.stderr, flush=True)
        while not stop.wait(0.5):
            if rig.exo is None or not rig.exo._proc or not rig.exo._proc.is_alive() or not rig.boards.alive():
                print("homie-cockpit emulate: an emulator process died", file=sys.stderr)
                return 1
    except KeyboardInterrupt:
        pass
    finally:
        rig.stop()
    return 0


# ---- devices --json -----------------------------------------------------------------------------
def main_devices(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="homie-cockpit devices", description="Live readings and rates of every cockpit device.")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--rig", type=Path, help="the rig config of the real devices")
    src.add_argument("--emulate", action="store_true", help="start emulated devices and read those")
    add_emulation_args(p)
    p.add_argument("--profile", default="g1")
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    p.add_argument("--duration", type=float, default=3.0, help="how long to watch (default 3; 0: one report)")
    p.add_argument("--every", type=float, default=1.0, help="seconds between reports (default 1)")
    a = p.parse_args(argv)
    from homie_cockpit.devices.rig import build
    from homie_cockpit.devices.rig.config import RigConfig, RigConfigError

    profile = load_profile(a.profile)
    try:
        if a.emulate:
            inp = build.from_emulated(emulated_rig(a).start(), profile)
        else:
            inp = build.from_config(RigConfig.load(a.rig), profile)
        inp.start()
    except (InputError, RigConfigError, motion.MotionScriptError) as e:
        print(f"homie-cockpit devices: {e}", file=sys.stderr)
        return 1
    try:
        t0 = time.monotonic()
        while True:
            time.sleep(min(a.every, max(a.duration, 0.0)) if a.duration else 0.3)
            inp.read(time.monotonic() - t0)
            st = inp.status()
            st["t"] = round(time.monotonic() - t0, 2)
            print(json.dumps(st) if a.json else _human(st), flush=True)
            if time.monotonic() - t0 >= a.duration:
                break
    except KeyboardInterrupt:
        pass
    finally:
        inp.close()
    return 0


def _human(st: dict) -> str:
    lines = [f"t={st['t']:.1f} s"]
    for name, d in st.items():
        if not isinstance(d, dict) or "healthy" not in d:
            continue
        rate = d["rate_hz"] if not isinstance(d["rate_hz"], list) else "/".join(map(str, d["rate_hz"]))
        extra = ""
        if "decoder" in d:
            dec = d["decoder"]
            extra = f" frames {dec['frames']} dropped {sum(dec['dropped'].values())} lost {dec['lost']}"
        lines.append(f"  {name:12s} {'ok  ' if d['healthy'] else 'DOWN'} {rate} Hz{extra}  {d.get('error') or ''}")
    return "\n".join(lines)


# ---- calibrate / read gloves and pedals ----------------------------------------------------------------
def _board(port: str, name: str, frame_type: int, payload: int, baud: int) -> BoardReader:
    return BoardReader(BoardConfig(port, name, baud, ((frame_type, payload),))).start()


def main_calibrate_gloves(argv: Sequence[str] | None = None, prompt=input) -> int:
    p = argparse.ArgumentParser(prog="homie-cockpit calibrate gloves",
                                description="Open hand, fist, spread: each glove channel's open and closed reading.")
    p.add_argument("--left", help="the left glove's serial device")
    p.add_argument("--right", help="the right glove's serial device")
    p.add_argument("--left-serial", help="calibration key of the left glove where it has no USB serial")
    p.add_argument("--right-serial", help="calibration key of the right glove")
    p.add_argument("--baud", type=int, default=DEFAULT_BAUD)
    p.add_argument("--dir", help="calibration folder (default ~/.config/homie/calibration)")
    p.add_argument("--fit-curve", action="store_true", help="a fourth pose, every joint half bent, fits the curve per channel")
    p.add_argument("--open-only", action="store_true",
                   help="session start: only the open hand, to correct the stored calibration's offset drift")
    a = p.parse_args(argv)
    from homie_cockpit.devices.rig.config import RigConfigError, device_key

    poses = (*glove_cal.POSES, glove_cal.POSE_HALF) if a.fit_curve else glove_cal.POSES
    sides = [(s, port, key) for s, port, key in (("left", a.left, a.left_serial), ("right", a.right, a.right_serial)) if port]
    if not sides:
        print("give --left and/or --right", file=sys.stderr)
        return 2
    for side, port, key in sides:
        reader = _board(port, f"{side} glove", FRAME_TYPES[side], GLOVE_PAYLOAD, a.baud)
        try:
            serial = device_key(port, key, f"{side} glove")

            def sample(r=reader, side=side):
                got = r.latest(FRAME_TYPES[side])
                return None if got is None else (np.asarray(got[0].values, float), got[1])

            if a.open_only:
                path = glove_cal.calibration_path(side, serial, a.dir)
                stored = glove_cal.load(path)
                prompt(f"{side} glove: {glove_cal.POSE_OPEN.description}; press Enter ")
                cal = glove_cal.rezero(stored, glove_cal.capture(sample))
                glove_cal.save(cal, path)
            else:
                cal, path = glove_cal.calibrate(side, serial, sample, wait=lambda msg: prompt(msg + " "), poses=poses,
                                                directory=a.dir)
        except (glove_cal.GloveCalibrationError, RigConfigError) as e:
            print(f"calibration failed: {e}", file=sys.stderr)
            return 1
        finally:
            reader.stop()
        for c in cal.channels:
            print(f"  {side:5s} {c.name:12s} open {c.r_open:6.0f}  closed {c.r_close:6.0f}  kappa {c.kappa:+.2f}")
        print(f"saved {path}")
    return 0


def main_calibrate_pedals(argv: Sequence[str] | None = None, prompt=input) -> int:
    p = argparse.ArgumentParser(prog="homie-cockpit calibrate pedals", description="Rest and full press of each pedal.")
    p.add_argument("--port", required=True)
    p.add_argument("--serial", help="calibration key where the board has no USB serial")
    p.add_argument("--baud", type=int, default=DEFAULT_BAUD)
    p.add_argument("--dir", help="calibration folder (default ~/.config/homie/calibration)")
    a = p.parse_args(argv)
    from homie_cockpit.devices.rig.config import RigConfigError, device_key

    reader = _board(a.port, "pedals", TYPE_PEDALS, PEDAL_PAYLOAD, a.baud)
    try:
        serial = device_key(a.port, a.serial, "pedal box")

        def sample():
            got = reader.latest(TYPE_PEDALS)
            return None if got is None else (np.asarray(got[0].values[:3], float), got[1])

        readings = []
        for name, description in pedal_cal.POSES:
            prompt(f"pedals, {name}: {description}; press Enter ")
            readings.append(glove_cal.capture(sample, max_spread=40.0))
        cal = pedal_cal.solve(*readings)
        path = pedal_cal.save(cal, serial, pedal_cal.calibration_path(serial, a.dir))
    except (pedal_cal.PedalCalibrationError, glove_cal.GloveCalibrationError, RigConfigError) as e:
        print(f"calibration failed: {e}", file=sys.stderr)
        return 1
    finally:
        reader.stop()
    print(f"rest {cal.rest}  full {cal.full}\nsaved {path}")
    return 0


def main_read_boards(device: str, argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog=f"homie-cockpit read {device}", description=f"Print the {device}' raw frames and rates.")
    p.add_argument("--port", action="append", required=True, help="serial device (gloves: give it twice, left then right)")
    p.add_argument("--baud", type=int, default=DEFAULT_BAUD)
    p.add_argument("--duration", type=float, default=5.0)
    a = p.parse_args(argv)
    if device == "gloves":
        kinds = [(f"{s} glove", FRAME_TYPES[s], GLOVE_PAYLOAD) for s in ("left", "right")][: len(a.port)]
    else:
        kinds = [("pedals", TYPE_PEDALS, PEDAL_PAYLOAD)]
    readers = [_board(port, name, t, n, a.baud) for port, (name, t, n) in zip(a.port, kinds)]
    try:
        end = time.monotonic() + a.duration
        while time.monotonic() < end:
            time.sleep(0.2)
            for r, (_, t, _) in zip(readers, kinds):
                got, s = r.latest(t), r.status()
                vals = " ".join(f"{v:4d}" for v in got[0].values) if got else "-"
                print(f"{s['name']:11s} {s['state']:6s} {s['rate_hz']:6.1f} Hz  {vals}", flush=True)
    finally:
        for r in readers:
            r.stop()
    return 0
