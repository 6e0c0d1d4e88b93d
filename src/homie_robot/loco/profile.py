"""A policy profile: what a locomotion checkpoint sees and drives, as data.

Lives beside the checkpoint (`walk.onnx` -> `walk.toml`) or is named with
`--policy-profile`; another observation layout is a new profile, not new code. A shipped
profile may `extends` another and set only top-level keys (`homie_g1_gait`: a gait clock on
top of `homie_g1_squat`); an exported one is written out whole (`resolved_text`).
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from homie_robot.loco.reference import SquatReference

FRAME_FIXED = 4 + 3 + 3  # command, angular velocity, projected gravity


@dataclass(frozen=True)
class PolicyProfile:
    name: str
    input: str
    output: str
    history: int
    joints: tuple[str, ...]
    actions: tuple[str, ...]
    held: dict[str, float]
    command_scale: np.ndarray
    ang_vel_scale: float
    gravity_scale: float
    dof_pos_scale: float
    dof_vel_scale: float
    action_scale: float
    action_clip: float
    height_offset: float
    default_pose: dict[str, float]
    kp: np.ndarray
    kd: np.ndarray
    squat_reference: SquatReference | None = None  # leg-target offsets that follow the height command
    network: str = "him"  # the architecture a weights-only (.npz) checkpoint is run with (loco/networks.py)
    # A gait clock (observation.py): each frame ends with sin and cos of a phase that runs
    # through one stride every this many seconds; 0: none (HOMIE's layout).
    gait_period_s: float = 0.0

    @property
    def frame_size(self) -> int:
        return FRAME_FIXED + 2 * len(self.joints) + len(self.actions) + (2 if self.gait_period_s > 0 else 0)

    @property
    def obs_size(self) -> int:
        return self.history * self.frame_size

    def defaults(self, names: tuple[str, ...] | list[str]) -> np.ndarray:
        return np.array([self.default_pose.get(n, 0.0) for n in names])


def _shipped_text(name: str) -> str:
    try:
        return resources.files("homie_robot.loco").joinpath(f"profiles/{name}.toml").read_text()
    except FileNotFoundError:
        raise ValueError(f"no policy profile named {name!r}") from None


def resolved_text(text: str, where: str) -> str:
    """A profile's text with its `extends` written out: the base's text, this file's keys
    put right after the base's name line (which they may replace). Only top-level keys may
    extend, so the result is one flat, valid TOML that needs no other file."""
    raw = tomllib.loads(text)
    base = raw.pop("extends", None)
    if base is None:
        return text
    if any(isinstance(v, dict) for v in raw.values()):
        raise ValueError(f"policy profile {where}: a profile that extends another sets top-level keys only")
    lines = resolved_text(_shipped_text(str(base)), str(base)).splitlines()
    own = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("extends")]
    first_table = next((i for i, ln in enumerate(lines) if ln.startswith("[")), len(lines))

    def replaced(i: int, ln: str) -> bool:  # a top-level key of the base that this file sets again
        return i < first_table and "=" in ln and not ln.startswith(("#", " ")) and ln.split("=")[0].strip() in raw

    at = next(i for i, ln in enumerate(lines) if ln.startswith("name"))  # no key comes before it
    kept = [ln for i, ln in enumerate(lines) if not replaced(i, ln)]
    return "\n".join([*kept[:at], *own, *kept[at:]]) + "\n"


def _parse(text: str, where: str) -> PolicyProfile:
    raw = tomllib.loads(resolved_text(text, where))
    try:
        sc = raw["scales"]
        p = PolicyProfile(
            name=raw["name"],
            input=raw.get("input", "input"),
            output=raw.get("output", "output"),
            history=int(raw["history"]),
            joints=tuple(raw["joints"]),
            actions=tuple(raw["actions"]),
            held={k: float(v) for k, v in raw.get("held", {}).items()},
            command_scale=np.array(sc["command"], dtype=np.float64),
            ang_vel_scale=float(sc["ang_vel"]),
            gravity_scale=float(sc.get("gravity", 1.0)),
            dof_pos_scale=float(sc.get("dof_pos", 1.0)),
            dof_vel_scale=float(sc["dof_vel"]),
            action_scale=float(raw["action_scale"]),
            action_clip=float(raw["action_clip"]),
            height_offset=float(raw.get("height_offset", 0.0)),
            default_pose={k: float(v) for k, v in raw.get("default_pose", {}).items()},
            kp=np.array(raw["gains"]["kp"], dtype=np.float64),
            kd=np.array(raw["gains"]["kd"], dtype=np.float64),
            network=str(raw.get("network", "him")),
            gait_period_s=float(raw.get("gait_period_s", 0.0)),
        )
    except KeyError as exc:
        raise ValueError(f"policy profile {where}: missing {exc.args[0]!r}") from None
    except (TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f"policy profile {where}: a value has the wrong type ({exc})") from None
    if len(p.command_scale) != 4:
        raise ValueError(f"policy profile {where}: scales.command needs 4 values")
    if len(p.kp) != len(p.actions) or len(p.kd) != len(p.actions):
        raise ValueError(f"policy profile {where}: gains need one kp and kd per action joint ({len(p.actions)})")
    if "squat_reference" in raw:
        ref = SquatReference.from_table(raw["squat_reference"], len(p.actions), where)
        p = dataclasses.replace(p, squat_reference=ref)
    return p


def load_policy_profile(name_or_path: str | Path) -> PolicyProfile:
    path = Path(name_or_path)
    if path.suffix == ".toml":
        try:
            return _parse(path.read_text(), str(path))
        except OSError as exc:
            raise ValueError(f"policy profile {path}: {exc}") from None
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"policy profile {path}: not TOML ({exc})") from None
    return _parse(_shipped_text(str(name_or_path)), str(name_or_path))


def profile_for_checkpoint(checkpoint: Path, explicit: str | None) -> PolicyProfile:
    """The explicit profile, else `<checkpoint>.toml` beside it, else the HOMIE G1 layout."""
    if explicit:
        return load_policy_profile(explicit)
    beside = checkpoint.with_suffix(".toml")
    return load_policy_profile(beside if beside.is_file() else "homie_g1")
