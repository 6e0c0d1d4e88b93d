"""Exoskeleton calibration: n and s per joint from two known poses, stored per device.

The operator holds pose 1 (the G1 zero pose), then pose 2 (every joint moved by a known
amount from it). For each joint, with p the servo angle and q the known joint angle:

- s = sign(Δp·Δq): which way the servo turns when the joint moves;
- n = round((s·(q − τ) − p) / (π/2)), taken over both poses: the horn's quarter turns.

The π/2 grid tolerates an operator who is up to 45° off a pose; pose 2 moves each joint
45° so the sign is clear and a joint that did not move is caught. The result is a
versioned JSON file keyed by the adapters' USB serials (a pty gets a configured one),
and its pose 1 becomes the start pose `ExoArms` checks at every start.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from homie_cockpit.devices.dynamixel.angles import JOINT_NAMES, N_JOINTS, QUARTER, RAD_PER_COUNT, AngleMap
from homie_cockpit.devices.dynamixel.errors import CalibrationError
from homie_cockpit.devices.dynamixel.exo import ExoArms
from homie_cockpit.devices.stored import check_format, device_file, load_json, save_json

FORMAT = "homie-exo-calibration"
VERSION = 1


@dataclass(frozen=True)
class CalibrationPose:
    name: str
    description: str  # what the operator is told to do
    q: tuple[float, ...]  # 14 rad, G1 arm order


_Q = math.pi / 4
POSE_ZERO = CalibrationPose(
    "zero",
    "upper arms hanging straight down at your sides, elbows bent 90° so the forearms point straight "
    "ahead, palms facing each other, hands straight",
    (0.0,) * N_JOINTS,
)
# From the zero pose, every joint by 45° (π/4), mirrored on the right arm where the G1's
# axes make "outward" negative: shoulder roll and yaw, wrist roll and yaw.
POSE_REACH = CalibrationPose(
    "reach",
    "from pose 1: upper arms 45° forward and 45° out to the side, forearms turned 45° outward and "
    "raised 45° above horizontal, palms rolled 45° toward the floor, hands bent 45° down and 45° outward",
    (-_Q, _Q, _Q, -_Q, _Q, _Q, _Q, -_Q, -_Q, -_Q, -_Q, -_Q, _Q, -_Q),
)
DEFAULT_POSES = (POSE_ZERO, POSE_REACH)


@dataclass(frozen=True)
class JointCalibration:
    name: str
    n: int
    s: int
    tau: float = 0.0


@dataclass(frozen=True)
class ExoCalibration:
    serial: str
    joints: tuple[JointCalibration, ...]
    start_pose: tuple[float, ...]
    created: str = ""
    captured: tuple[tuple[str, tuple[float, ...], tuple[int, ...]], ...] = ()  # (pose, q, counts) it came from

    def angle_map(self) -> AngleMap:
        return AngleMap(
            tuple(j.n for j in self.joints), tuple(j.s for j in self.joints),
            tuple(j.tau for j in self.joints), self.start_pose,
        )

    def to_json(self) -> dict:
        return {
            "format": FORMAT,
            "version": VERSION,
            "serial": self.serial,
            "created": self.created,
            "formula": "q = s * (p + n * pi/2) + tau, p = int32(present_position) * 2*pi/4096",
            "start_pose": list(self.start_pose),
            "joints": [{"name": j.name, "n": j.n, "s": j.s, "tau": j.tau} for j in self.joints],
            "captured": [{"pose": name, "q": list(q), "counts": list(c)} for name, q, c in self.captured],
        }

    @classmethod
    def from_json(cls, d: dict, source: str = "calibration") -> ExoCalibration:
        check_format(d, FORMAT, VERSION, "an exoskeleton calibration", CalibrationError, source)
        try:
            joints = tuple(JointCalibration(j["name"], int(j["n"]), int(j["s"]), float(j.get("tau", 0.0))) for j in d["joints"])
            start = tuple(float(x) for x in d["start_pose"])
            captured = tuple((c["pose"], tuple(c["q"]), tuple(c["counts"])) for c in d.get("captured", ()))
        except (KeyError, TypeError, ValueError) as e:
            raise CalibrationError(f"{source}: malformed ({e})") from None
        if tuple(j.name for j in joints) != JOINT_NAMES or len(start) != N_JOINTS:
            raise CalibrationError(f"{source}: needs the {N_JOINTS} arm joints in G1 order")
        if any(j.s not in (1, -1) for j in joints):
            raise CalibrationError(f"{source}: every s must be +1 or -1")
        return cls(str(d.get("serial", "")), joints, start, str(d.get("created", "")), captured)


# ---- solving ----------------------------------------------------------------------------------
def solve(pose1: Sequence[float], counts1: Sequence[int], pose2: Sequence[float], counts2: Sequence[int],
          names: Sequence[str] = JOINT_NAMES, min_move: float = 0.4) -> list[JointCalibration]:
    """n and s per joint; raises CalibrationError naming every joint that did not move as expected.

    A joint must move at least `min_move` of its expected amount between the poses, and its
    two readings must agree on one n.
    """
    q1, q2 = np.asarray(pose1, float), np.asarray(pose2, float)
    p1 = np.asarray(counts1, float) * RAD_PER_COUNT
    p2 = np.asarray(counts2, float) * RAD_PER_COUNT
    out, problems = [], []
    for i, name in enumerate(names):
        dq, dp = q2[i] - q1[i], p2[i] - p1[i]
        if abs(dq) < 0.2:
            raise CalibrationError(f"pose 2 must move {name} by at least 0.2 rad from pose 1")
        if abs(dp) < min_move * abs(dq) or abs(dp) > abs(dq) + QUARTER / 2:
            problems.append(f"{name} moved {math.degrees(abs(dp)):.0f}°, expected {math.degrees(abs(dq)):.0f}°")
            continue
        s = 1 if dp * dq > 0 else -1
        k1, k2 = (s * q1[i] - p1[i]) / QUARTER, (s * q2[i] - p2[i]) / QUARTER
        n1, n2 = round(k1), round(k2)
        if n1 != n2:
            problems.append(f"{name}: the two poses disagree on the horn offset ({n1} vs {n2} quarter turns)")
            continue
        out.append(JointCalibration(name, int(n1), s))
    if problems:
        raise CalibrationError("the poses do not fit: " + "; ".join(problems) + ". Hold each pose as described and retry.")
    return out


# ---- storing ----------------------------------------------------------------------------------
def calibration_path(serial: str, directory: str | Path | None = None) -> Path:
    return device_file("exo", serial, directory)


def save(cal: ExoCalibration, path: Path) -> Path:
    return save_json(path, cal.to_json())


def load(path: str | Path) -> ExoCalibration:
    data = load_json(path, CalibrationError, "exoskeleton calibration (run the calibration first)")
    return ExoCalibration.from_json(data, str(path))


def load_for(arms: ExoArms, directory: str | Path | None = None) -> ExoCalibration:
    """The stored calibration of the exoskeleton `arms` reads (by its device serial)."""
    return load(calibration_path(arms.device_serial(), directory))


# ---- capturing --------------------------------------------------------------------------------
def capture(arms: ExoArms, samples: int = 25, timeout_s: float = 3.0, max_spread: int = 40) -> np.ndarray:
    """Median raw counts of `samples` readings taken after this call; refuses if the operator moved."""
    rows = []
    last_t = time.monotonic()  # nothing read before the operator said "holding"
    deadline = last_t + timeout_s
    while len(rows) < samples:
        r = arms.wait_valid(max(0.05, deadline - time.monotonic()))
        if r.t_request > last_t:
            rows.append(r.counts.copy())
            last_t = r.t
        else:
            time.sleep(0.001)
        if time.monotonic() > deadline and len(rows) < samples:
            raise CalibrationError(f"only {len(rows)} of {samples} readings in {timeout_s:g} s")
    a = np.array(rows)
    spread = a.max(axis=0) - a.min(axis=0)
    moving = [JOINT_NAMES[i] for i in np.flatnonzero(spread > max_spread)]
    if moving:
        raise CalibrationError(f"hold still: {', '.join(moving)} moved during the capture")
    return np.median(a, axis=0).round().astype(np.int64)


def calibrate_exo(arms: ExoArms, wait: Callable[[str], None], poses: Sequence[CalibrationPose] = DEFAULT_POSES,
                  serial: str | None = None, directory: str | Path | None = None, path: str | Path | None = None,
                  samples: int = 25) -> tuple[ExoCalibration, Path]:
    """Prompt through the two poses with `wait(prompt)`, solve, store; returns (calibration, file).

    `wait` returns once the operator holds the pose (the interactive wrapper waits for
    Enter; a test moves the emulated arms). `arms` must be started; its angle map is ignored.
    The file is `path` if given, else `exo-<serial>.json` in `directory` (default
    `~/.config/homie/calibration`, or under `$XDG_CONFIG_HOME`).
    """
    if len(poses) != 2:
        raise ValueError("calibration needs exactly two poses")
    serial = serial or arms.device_serial()
    counts = []
    for k, pose in enumerate(poses, 1):
        wait(f"hold pose {k} ({pose.name}): {pose.description}; press Enter")
        counts.append(capture(arms, samples))
    joints = solve(poses[0].q, counts[0], poses[1].q, counts[1])
    cal = ExoCalibration(
        serial=serial,
        joints=tuple(joints),
        start_pose=tuple(poses[0].q),
        created=datetime.now(UTC).isoformat(timespec="seconds"),
        captured=tuple((pose.name, tuple(pose.q), tuple(int(x) for x in c)) for pose, c in zip(poses, counts)),
    )
    return cal, save(cal, Path(path) if path else calibration_path(serial, directory))
