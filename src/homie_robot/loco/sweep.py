"""What a driver feels: each command held, then dropped to zero; pushes while standing and walking.

The random episodes of `evaluate.py` score a policy the way the paper does, and their mean
errors hide dead zones: a policy that never turns in place still scores well on yaw when
most commands ask for turns while walking. Here each command of a fixed list is held for
`hold_s` from a fresh standing start and the speed reached is the mean over the last
`settle_s`, so a command the policy ignores shows as a zero beside it. Then the command
drops to zero, as `hold` does when the link goes, and the robot must stay up for `stop_s`.
Pushes are a force at the pelvis (60 N for 0.2 s by default) from the front, the back and
each side, while standing and while walking at 0.5 m/s.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.controller import gravity_xy
from homie_robot.loco.evaluate import DT, UpperBodySampler, heading_velocity, interpolated
from homie_robot.loco.runner import LocoRunner

AXES = ("vx", "vy", "yaw")
WALK_HEIGHT = 0.74


@dataclass(frozen=True)
class Held:
    axis: str  # which component is swept: vx, vy or yaw
    command: tuple[float, float, float, float]  # C_t = vx, vy, yaw rate, height

    @property
    def value(self) -> float:
        return self.command[AXES.index(self.axis)]


def sweep_commands() -> list[Held]:
    """vx 0.1 ... 1.0 and -0.1 ... -0.5, vy ±0.3, yaw ±0.1 ... ±0.8, and vx 0.3 at 0.64 and 0.55 m."""
    h = WALK_HEIGHT
    out = [Held("vx", (round(v, 2), 0.0, 0.0, h)) for v in np.arange(0.1, 1.01, 0.1)]
    out += [Held("vx", (-round(v, 2), 0.0, 0.0, h)) for v in np.arange(0.1, 0.51, 0.1)]
    out += [Held("vy", (0.0, v, 0.0, h)) for v in (0.3, -0.3)]
    out += [Held("yaw", (0.0, 0.0, s * round(v, 2), h)) for v in np.arange(0.1, 0.81, 0.1) for s in (1, -1)]
    out += [Held("vx", (0.3, 0.0, 0.0, low)) for low in (0.64, 0.55)]
    return out


@dataclass
class HeldResult:
    axis: str
    command: list[float]
    arms: str  # "rest" or "curriculum"
    reached: float  # the swept component, mean over the hold's last settle_s
    survived_hold: bool
    survived_stop: bool  # after the drop to zero (False also if the hold itself fell)


@dataclass
class PushResult:
    condition: str  # "standing" or "walking"
    direction: str  # front, back, left, right: where the force pushes the robot toward
    upright: bool


def lateral_velocity(r) -> float:
    """Sideways speed in the heading frame (left positive)."""
    w, x, y, z = r.imu_quat
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    v = r.base_lin_vel
    return -math.sin(yaw) * v[0] + math.cos(yaw) * v[1]


def _drive(runner: LocoRunner, backend: MujocoBackend, command_at: Callable[[float], np.ndarray], seconds: float,
           upper_at: Callable[[float], np.ndarray] | None = None, force_at: Callable[[float], np.ndarray] | None = None,
           on_step: Callable[[float, object], None] | None = None) -> bool:
    """Run from a fresh reset; True if the robot never fell (|g_xy| > 0.8)."""
    pr = backend.profile
    backend.reset()
    runner.reset()
    q, kp, kd = pr.default_pose.copy(), pr.kp.copy(), pr.kd.copy()
    upper_idx = np.concatenate([[pr.waist_yaw_idx], pr.arm_idx])
    pelvis = backend.robot.pelvis
    r = backend.read()
    for i in range(int(round(seconds / DT))):
        t = i * DT
        if upper_at is not None:
            q[upper_idx] = upper_at(t)
        legs = runner.step(r, command_at(t))
        q[legs.idx], kp[legs.idx], kd[legs.idx] = legs.q, legs.kp, legs.kd
        backend.set_targets(q, kp, kd)
        if force_at is not None:
            backend.data.xfrc_applied[pelvis, :3] = force_at(t)
        backend.step(DT)
        r = backend.read()
        if gravity_xy(r.imu_quat) > 0.8:
            return False
        if on_step is not None:
            on_step(t, r)
    return True


def held(runner: LocoRunner, backend: MujocoBackend, h: Held, hold_s: float, settle_s: float, stop_s: float,
         upper_at: Callable[[float], np.ndarray] | None, arms: str) -> HeldResult:
    cmd = np.array(h.command)
    zero = np.array([0.0, 0.0, 0.0, h.command[3]])
    seen: list[float] = []
    measure = {"vx": lambda r: heading_velocity(r)[0], "vy": lateral_velocity, "yaw": lambda r: heading_velocity(r)[1]}[h.axis]
    through_hold = [False]  # the robot was still up when the command dropped

    def command_at(t: float) -> np.ndarray:
        return cmd if t < hold_s else zero

    def on_step(t: float, r) -> None:
        if hold_s - settle_s <= t < hold_s:
            seen.append(measure(r))
        if t >= hold_s - DT:
            through_hold[0] = True

    survived = _drive(runner, backend, command_at, hold_s + stop_s, upper_at, on_step=on_step)
    reached = float(np.mean(seen)) if len(seen) else float("nan")
    return HeldResult(h.axis, list(h.command), arms, reached, through_hold[0] or survived, survived)


def push(runner: LocoRunner, backend: MujocoBackend, condition: str, direction: str, newton: float = 60.0,
         duration_s: float = 0.2, at_s: float = 3.0, after_s: float = 4.0) -> PushResult:
    vx = 0.5 if condition == "walking" else 0.0
    cmd = np.array([vx, 0.0, 0.0, WALK_HEIGHT])
    unit = {"front": (1, 0), "back": (-1, 0), "left": (0, 1), "right": (0, -1)}[direction]
    force = np.array([unit[0] * newton, unit[1] * newton, 0.0])

    def force_at(t: float) -> np.ndarray:
        # The push in the robot's heading frame at the time it starts: the robot faces +x at reset.
        return force if at_s <= t < at_s + duration_s else np.zeros(3)

    return PushResult(condition, direction, _drive(runner, backend, lambda t: cmd, at_s + after_s, force_at=force_at))


def run_sweep(runner: LocoRunner, backend: MujocoBackend, rng: np.random.Generator, *, hold_s: float = 10.0,
              settle_s: float = 5.0, stop_s: float = 3.0, push_repeats: int = 5,
              progress: Callable[[str], None] | None = None) -> dict:
    """The whole report: every held command with the arms at rest and with curriculum arms, then the pushes."""
    pr = backend.profile
    results: list[HeldResult] = []
    for arms in ("rest", "curriculum"):
        for h in sweep_commands():
            upper_at = None
            if arms == "curriculum":
                upper = UpperBodySampler(pr, rng, 1.0)
                upper_at = interpolated(1.0, upper, pr.default_pose[upper.idx])
            results.append(held(runner, backend, h, hold_s, settle_s, stop_s, upper_at, arms))
            if progress:
                r = results[-1]
                progress(f"{arms} {h.axis} {h.value:+.1f} (h {h.command[3]:.2f}): {r.reached:+.2f}")
    pushes = []
    for _ in range(push_repeats):
        for condition in ("standing", "walking"):
            for direction in ("front", "back", "left", "right"):
                pushes.append(push(runner, backend, condition, direction))
                if progress:
                    progress(f"push {condition} {direction}: {'up' if pushes[-1].upright else 'FELL'}")
    return {"config": {"hold_s": hold_s, "settle_s": settle_s, "stop_s": stop_s, "push_newton": 60.0,
                       "push_s": 0.2, "push_repeats": push_repeats},
            "held": [asdict(r) for r in results], "pushes": [asdict(p) for p in pushes], "checks": checks(results, pushes)}


TOLERANCE = {"vx": 0.1, "vy": 0.1, "yaw": 0.15}


def checks(results: list[HeldResult], pushes: list[PushResult]) -> dict:
    """Issue 21's bars: each tracked within its tolerance, the low walk at >= 0.2 m/s, stops, pushes."""
    def ok(r: HeldResult) -> bool:
        if r.command[3] < WALK_HEIGHT - 0.01:
            return r.survived_hold and r.reached >= 0.2
        return r.survived_hold and abs(r.reached - r.command[AXES.index(r.axis)]) <= TOLERANCE[r.axis]

    tracked = [ok(r) for r in results]
    return {
        "tracked": int(sum(tracked)), "held": len(results),
        "stops_upright": int(sum(r.survived_stop for r in results)),
        "pushes_upright": int(sum(p.upright for p in pushes)), "pushes": len(pushes),
        "missed": [f"{r.arms} {r.axis} {r.command[AXES.index(r.axis)]:+.1f} at {r.command[3]:.2f} m: {r.reached:+.2f}"
                   for r, t in zip(results, tracked) if not t],
    }


def sweep_table(report: dict) -> str:
    rows = ["| arms | axis | height m | command | reached | stop |", "|---|---|---|---|---|---|"]
    for r in report["held"]:
        value = r["command"][AXES.index(r["axis"])]
        stop = "up" if r["survived_stop"] else "FELL"
        rows.append(f"| {r['arms']} | {r['axis']} | {r['command'][3]:.2f} | {value:+.2f} | {r['reached']:+.3f} | {stop} |")
    c = report["checks"]
    rows.append("")
    rows.append(f"tracked {c['tracked']}/{c['held']}, upright after the stop {c['stops_upright']}/{c['held']}, "
                f"after a push {c['pushes_upright']}/{c['pushes']}")
    return "\n".join(rows)


def plot_sweep(report: dict, path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    for ax, axis, unit in zip(axes, AXES, ("m/s", "m/s", "rad/s")):
        for arms, marker in (("rest", "o"), ("curriculum", "x")):
            pts = [(r["command"][AXES.index(axis)], r["reached"]) for r in report["held"]
                   if r["axis"] == axis and r["arms"] == arms and r["command"][3] >= WALK_HEIGHT - 0.01]
            if pts:
                x, y = zip(*pts)
                ax.plot(x, y, marker, label=f"arms {arms}")
        lim = [-1.0, 1.0]
        ax.plot(lim, lim, "k--", lw=0.8, label="reached = command")
        ax.fill_between(lim, np.array(lim) - TOLERANCE[axis], np.array(lim) + TOLERANCE[axis], color="0.9")
        ax.set_xlabel(f"{axis} command ({unit})")
        ax.set_ylabel(f"{axis} reached, last 5 s ({unit})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
