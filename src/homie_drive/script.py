"""Scripted input: timed key poses, linearly interpolated, so anyone can drive without hardware.

Format (one key pose per line; `#` starts a comment)::

    # time_s  field=value ...
    0.0  height=0.74 left_arm=0,0,0,0,0,0,0 left_hand=open
    2.0  left_arm=-0.5,0.3,0.2,1.0,0.3,0.2,-0.2 left_hand=closed
    4.0  vx=0.3 yaw_rate=0.1
    6.0

Fields: `vx vy yaw_rate height` (m/s, rad/s, m), `left_arm right_arm` (7 rad each, G1
order: shoulder pitch, roll, yaw, elbow, wrist roll, pitch, yaw), `left_hand right_hand`
(7 rad in Dex3-1 packet order, or a pose name from the robot profile: `open`, `closed`),
`waist_yaw` (rad), `estop=1` (sets the ESTOP flag from that time on). Each field is
interpolated between the times that mention it and held before its first and after its
last key; a line with only a time extends the script. A group never mentioned is sent
with its VALID bit clear, so the robot keeps its own target for it. The script ends at
its last time.

A script is a file, or the name of one shipped with homie (`wave`, `meet`, `handover_a`,
`handover_b`: `homie_drive/scripts/`), so `--input script wave` works from any folder.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from homie_cli.named import resolve_named, shipped_names
from homie_drive.frame import InputError, TeleopFrame
from homie_common.profiles import RobotProfile

LOCO_FIELDS = ("vx", "vy", "yaw_rate", "height")
ARM_FIELDS = ("left_arm", "right_arm")
HAND_FIELDS = ("left_hand", "right_hand")
SCALAR_FIELDS = (*LOCO_FIELDS, "waist_yaw")
ALL_FIELDS = (*SCALAR_FIELDS, *ARM_FIELDS, *HAND_FIELDS, "estop")


class ScriptError(InputError):
    def __init__(self, path: str, line: int, message: str) -> None:
        super().__init__(f"{path}:{line}: {message}")
        self.path, self.line = path, line


@dataclass
class Track:
    """Key times and values of one field."""

    times: list[float] = field(default_factory=list)
    values: list[np.ndarray] = field(default_factory=list)

    def add(self, t: float, v: np.ndarray) -> None:
        if self.times and self.times[-1] == t:
            self.values[-1] = v
        else:
            self.times.append(t)
            self.values.append(v)

    def at(self, t: float) -> np.ndarray:
        """Linear interpolation between keys, held flat outside them."""
        ts = self.times
        i = bisect.bisect_right(ts, t)
        if i == 0:
            return self.values[0]
        if i == len(ts):
            return self.values[-1]
        w = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
        return (1.0 - w) * self.values[i - 1] + w * self.values[i]


def _parse_value(name: str, text: str, profile: RobotProfile) -> np.ndarray:
    if name in HAND_FIELDS and text.isidentifier():
        key = f"{name.split('_')[0]}_{text}"
        if key not in profile.hand_poses:
            names = sorted({k.split("_", 1)[1] for k in profile.hand_poses})
            raise ValueError(f"unknown hand pose {text!r} (profile {profile.name} has: {', '.join(names)})")
        return np.array(profile.hand_poses[key])
    try:
        values = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise ValueError(f"{name}={text}: not a number list") from None
    want = 7 if name in ARM_FIELDS or name in HAND_FIELDS else 1
    if values.size != want:
        raise ValueError(f"{name} needs {want} value{'s' if want > 1 else ''}, got {values.size}")
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{name}: values must be finite")
    return values


def parse_script(text: str, profile: RobotProfile, path: str = "<script>") -> dict[str, Track]:
    """Parse script text into one track per mentioned field, plus the `_end` time track."""
    tracks: dict[str, Track] = {}
    last_t = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        head, *pairs = line.split()
        try:
            t = float(head)
        except ValueError:
            raise ScriptError(path, lineno, f"line must start with a time in seconds, got {head!r}") from None
        if not np.isfinite(t) or t < 0:
            raise ScriptError(path, lineno, f"time must be finite and >= 0, got {head}")
        if last_t is not None and t < last_t:
            raise ScriptError(path, lineno, f"time {t:g} goes back before {last_t:g}")
        last_t = t
        for pair in pairs:
            name, sep, value = pair.partition("=")
            if not sep or not value:
                raise ScriptError(path, lineno, f"expected field=value, got {pair!r}")
            if name not in ALL_FIELDS:
                raise ScriptError(path, lineno, f"unknown field {name!r} (fields: {', '.join(ALL_FIELDS)})")
            try:
                v = _parse_value(name, value, profile)
            except ValueError as exc:
                raise ScriptError(path, lineno, str(exc)) from None
            tracks.setdefault(name, Track()).add(t, v)
    if last_t is None:
        raise ScriptError(path, 1, "script has no key poses")
    tracks["_end"] = Track([last_t], [np.zeros(1)])
    return tracks


class ScriptInput:
    name = "script"

    def __init__(self, tracks: dict[str, Track], profile: RobotProfile) -> None:
        self.tracks = tracks
        self.profile = profile
        self.duration = tracks["_end"].times[0]
        arm_default = profile.default_pose[profile.arm_idx]
        hand_default = profile.default_pose[profile.hand_idx]
        self._defaults = {
            "vx": np.zeros(1),
            "vy": np.zeros(1),
            "yaw_rate": np.zeros(1),
            "height": np.array([profile.loco.default_height]),
            "left_arm": arm_default[:7],
            "right_arm": arm_default[7:],
            "left_hand": hand_default[:7],
            "right_hand": hand_default[7:],
        }

    @classmethod
    def load(cls, path: str | Path, profile: RobotProfile) -> "ScriptInput":
        path = resolve_script(path)
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot read script {path}: {exc}") from None
        return cls(parse_script(text, profile, str(path)), profile)

    def _value(self, name: str, t: float) -> np.ndarray:
        track = self.tracks.get(name)
        return track.at(t) if track is not None else self._defaults[name]

    def _group(self, names: tuple[str, ...], t: float) -> np.ndarray | None:
        if not any(n in self.tracks for n in names):
            return None
        return np.concatenate([self._value(n, t) for n in names])

    def start(self) -> None:
        pass

    def read(self, t: float) -> TeleopFrame | None:
        if t > self.duration:
            return None
        waist = self.tracks.get("waist_yaw")
        estop = self.tracks.get("estop")
        return TeleopFrame(
            loco=self._group(LOCO_FIELDS, t),
            arms=self._group(ARM_FIELDS, t),
            hands=self._group(HAND_FIELDS, t),
            waist_yaw=float(waist.at(t)[0]) if waist is not None else None,
            estop=bool(estop is not None and any(tk <= t and v[0] for tk, v in zip(estop.times, estop.values))),
        )

    def close(self) -> None:
        pass


SHIPPED_DIR = Path(__file__).with_name("scripts")


def shipped_scripts() -> list[str]:
    """The names of the scripts that ship with homie."""
    return shipped_names(SHIPPED_DIR, ".txt")


def resolve_script(path: str | Path) -> Path:
    """`path` if it names a file; else the shipped script of that name (`wave`, `wave.txt`)."""
    try:
        return resolve_named(path, SHIPPED_DIR, ".txt", "script")
    except FileNotFoundError as exc:
        raise InputError(str(exc)) from None
