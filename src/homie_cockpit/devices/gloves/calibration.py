"""Glove calibration: open hand, fist and spread -> each channel's open and closed reading.

Three poses, because a yaw channel does not move in a fist (docs/devices.md §4.3):

1. `open`: hand flat, fingers together, thumb alongside the index: every channel's r_open;
2. `fist`: a tight fist with the thumb over the fingers: r_close of every tip and pad;
3. `spread`: hand flat, fingers spread wide, thumb out: r_close of every yaw;
4. optionally `half`: every joint bent half way, which fits the curve's bend κ per tip
   and pad channel (docs/devices.md §4.3); without it κ keeps its default.

A channel that moved less than `min_span` counts between its poses is refused by name (a
sensor unplugged, or a pose not held). The file is a versioned JSON per glove, keyed by
the board's USB serial (a pty gets a configured key), beside the exoskeleton's.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from homie_cockpit.devices.gloves.channels import CHANNEL_NAMES, CHANNELS, N_CHANNELS, YAW_CHANNELS
from homie_cockpit.devices.gloves.curve import DEFAULT_KAPPA, ChannelCurve, fit_kappa
from homie_cockpit.devices.stored import check_format, device_file, load_json, save_json

FORMAT = "homie-glove-calibration"
VERSION = 1
SIDES = ("left", "right")


class GloveCalibrationError(RuntimeError):
    """The poses did not give a usable calibration; the message names the channels."""


@dataclass(frozen=True)
class GlovePose:
    name: str
    description: str
    channels: tuple[int, ...]  # the channels whose closed reading this pose gives (none: open)


POSE_OPEN = GlovePose("open", "hand flat, fingers straight and together, thumb alongside the index finger", ())
POSE_FIST = GlovePose("fist", "a tight fist, thumb folded over the fingers",
                      tuple(i for i in range(N_CHANNELS) if i not in YAW_CHANNELS))
POSE_SPREAD = GlovePose("spread", "hand flat, fingers spread as wide as they go, thumb stretched out", YAW_CHANNELS)
POSES = (POSE_OPEN, POSE_FIST, POSE_SPREAD)
# Optional: the curve's bend κ per tip and pad channel, from every joint at half its range.
POSE_HALF = GlovePose("half", "every finger joint bent half way (tips and pads at half of a fist: a jig helps), "
                      "fingers together", POSE_FIST.channels)
HALF_FRACTION = 0.5


@dataclass(frozen=True)
class ChannelCalibration:
    name: str
    r_open: float
    r_close: float
    kappa: float = DEFAULT_KAPPA


@dataclass(frozen=True)
class GloveCalibration:
    side: str
    serial: str
    channels: tuple[ChannelCalibration, ...]
    created: str = ""

    def curves(self) -> tuple[ChannelCurve, ...]:
        return tuple(ChannelCurve(c.r_open, c.r_close, spec.range_rad, c.kappa) for c, spec in zip(self.channels, CHANNELS))

    def to_json(self) -> dict:
        return {
            "format": FORMAT,
            "version": VERSION,
            "side": self.side,
            "serial": self.serial,
            "created": self.created,
            "curve": "t = clamp((r - r_open)/(r_close - r_open), 0, 1); angle = range * (exp(kappa t) - 1)/(exp(kappa) - 1)",
            "channels": [{"name": c.name, "r_open": c.r_open, "r_close": c.r_close, "kappa": c.kappa,
                          "range_deg": spec.range_deg} for c, spec in zip(self.channels, CHANNELS)],
        }

    @classmethod
    def from_json(cls, d: dict, source: str = "calibration") -> GloveCalibration:
        check_format(d, FORMAT, VERSION, "a glove calibration", GloveCalibrationError, source)
        try:
            chans = tuple(ChannelCalibration(c["name"], float(c["r_open"]), float(c["r_close"]),
                                             float(c.get("kappa", DEFAULT_KAPPA))) for c in d["channels"])
            side = str(d["side"])
        except (KeyError, TypeError, ValueError) as e:
            raise GloveCalibrationError(f"{source}: malformed ({e})") from None
        if tuple(c.name for c in chans) != CHANNEL_NAMES:
            raise GloveCalibrationError(f"{source}: needs the {N_CHANNELS} glove channels in frame order")
        if side not in SIDES or any(c.r_open == c.r_close for c in chans):
            raise GloveCalibrationError(f"{source}: bad side or a channel with r_open == r_close")
        return cls(side, str(d.get("serial", "")), chans, str(d.get("created", "")))


def solve(side: str, serial: str, readings: dict[str, np.ndarray], min_span: float = 100.0,
          kappa: float = DEFAULT_KAPPA) -> GloveCalibration:
    """A calibration from the median readings of each pose (`readings[pose name]`, 15 counts).

    With a `half` reading too, κ is fitted per tip and pad channel (the yaws keep `kappa`).
    """
    r_open = np.asarray(readings[POSE_OPEN.name], float)
    r_close = r_open.copy()
    for pose in POSES[1:]:
        r = np.asarray(readings[pose.name], float)
        r_close[list(pose.channels)] = r[list(pose.channels)]
    weak = [f"{CHANNEL_NAMES[i]} ({abs(r_close[i] - r_open[i]):.0f})" for i in range(N_CHANNELS)
            if abs(r_close[i] - r_open[i]) < min_span]
    if weak:
        raise GloveCalibrationError(
            f"{side} glove: these channels moved less than {min_span:g} counts between their poses: "
            + ", ".join(weak) + ". Check the sensors and hold each pose fully.")
    kappas = np.full(N_CHANNELS, float(kappa))
    if POSE_HALF.name in readings:
        half = np.asarray(readings[POSE_HALF.name], float)
        bad = []
        for i in POSE_HALF.channels:
            t_mid = (half[i] - r_open[i]) / (r_close[i] - r_open[i])
            try:
                kappas[i] = fit_kappa(float(t_mid), HALF_FRACTION)
            except ValueError:
                bad.append(CHANNEL_NAMES[i])
        if bad:
            raise GloveCalibrationError(f"{side} glove: the half-bent pose did not lie between open and fist for "
                                        + ", ".join(bad))
    chans = tuple(ChannelCalibration(n, float(o), float(c), float(k))
                  for n, o, c, k in zip(CHANNEL_NAMES, r_open, r_close, kappas))
    return GloveCalibration(side, serial, chans, datetime.now(UTC).isoformat(timespec="seconds"))


def rezero(cal: GloveCalibration, r_open_now: np.ndarray) -> GloveCalibration:
    """Correct offset drift from a fresh open-hand reading: both ends shift, the spans stay.

    Hall sensors drift with temperature and the glove's fit, which moves every reading of a
    channel by about the same amount (docs/devices.md §4.3: re-run the open pose each session).
    """
    chans = tuple(ChannelCalibration(c.name, float(o), float(c.r_close + (o - c.r_open)), c.kappa)
                  for c, o in zip(cal.channels, np.asarray(r_open_now, float)))
    return GloveCalibration(cal.side, cal.serial, chans, datetime.now(UTC).isoformat(timespec="seconds"))


# ---- storing ------------------------------------------------------------------------------
def calibration_path(side: str, serial: str, directory: str | Path | None = None) -> Path:
    return device_file(f"glove-{side}", serial, directory)


def save(cal: GloveCalibration, path: Path) -> Path:
    return save_json(path, cal.to_json())


def load(path: str | Path) -> GloveCalibration:
    data = load_json(path, GloveCalibrationError, "glove calibration (run `homie-cockpit calibrate gloves`)")
    return GloveCalibration.from_json(data, str(path))


# ---- capturing ------------------------------------------------------------------------------
Sampler = Callable[[], tuple[np.ndarray, float] | None]  # the latest (15 counts, arrival time)


def capture(sample: Sampler, samples: int = 30, timeout_s: float = 3.0, max_spread: float = 60.0) -> np.ndarray:
    """Median counts of `samples` frames that arrive after this call; refuses if the hand moved."""
    rows: list[np.ndarray] = []
    last_t = time.monotonic()
    deadline = last_t + timeout_s
    while len(rows) < samples:
        got = sample()
        if got is not None and got[1] > last_t:
            rows.append(np.asarray(got[0], float))
            last_t = got[1]
        else:
            time.sleep(0.001)
        if time.monotonic() > deadline:
            raise GloveCalibrationError(f"only {len(rows)} of {samples} glove frames in {timeout_s:g} s: is it streaming?")
    a = np.array(rows)
    moving = [CHANNEL_NAMES[i] for i in np.flatnonzero(a.max(axis=0) - a.min(axis=0) > max_spread)]
    if moving:
        raise GloveCalibrationError(f"hold still: {', '.join(moving)} moved during the capture")
    return np.median(a, axis=0)


def calibrate(side: str, serial: str, sample: Sampler, wait: Callable[[str], None],
              poses: Sequence[GlovePose] = POSES, directory: str | Path | None = None,
              path: str | Path | None = None) -> tuple[GloveCalibration, Path]:
    """Prompt through the poses with `wait(prompt)`, solve, store; returns (calibration, file)."""
    readings = {}
    for k, pose in enumerate(poses, 1):
        wait(f"{side} glove, pose {k} of {len(poses)} ({pose.name}): {pose.description}; press Enter")
        readings[pose.name] = capture(sample)
    cal = solve(side, serial, readings)
    return cal, save(cal, Path(path) if path else calibration_path(side, serial, directory))
