"""A scripted demonstrator for the task scenes: it knows where the can truly is, and drives.

π_auto learns from demonstrations, and 100 of them per task are more than anyone records
by hand for a test. The expert plays an operator who sees the true scene: it reads the
world's qpos (the robot's sim state), and moves the right arm through a list of phases
(above the can, down, close, lift, carry, lower, open, away, home), each ending at a hand
pose said in world coordinates and turned into arm joints by `reach.solve_arm`, solved
when the phase starts from the robot's pose at that moment, so a squat or a sway between
phases is taken into account; near the can a phase's goal is solved again every 0.1 s
(`Phase.track`), so a sway during the phase is too. Between phase ends the arm joints move
on a minimum-jerk curve; the hand closes and the height command changes the same way. In
Squat Pick the torso also turns a little left, so that the squatting right arm reaches a
can close to the body without its shoulder pressing on the torso (`TURNS_WAIST`).

Each episode's expert varies (`variation` seeded per episode): its phase durations, the
approach's height and yaw, the grip's depth and how far the hand closes, so that no two
demonstrations are the same motion. It returns `TeleopFrame`s, the cockpit's input
currency, so it can stand behind the cockpit's input seam (`--input expert TASK`) and every
demonstration travels the path a human's does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from homie_common.profiles import RobotProfile
from homie_drive.frame import TeleopFrame
from homie_sim.reach import DEX3_GRIP, hand_frame, solve_arm
from homie_sim.scene import build_spec
from homie_sim.tasks import CAN, ROBOT, TRAY, TaskSpec

STAND_HEIGHT = 0.74
SQUAT, REACH = -1.0, -2.0  # Phase.height placeholders: the variation's squat and table heights
TRACK_S = 0.1  # s between two solutions of a phase's goal from the body as it is then (None: once, at the start)
TRACK_ITERATIONS = 40  # each from the last solution, so a few iterations follow the body's drift
WAIST_RAMP_S = 1.5  # s over which the torso turns to the variation's waist yaw, from where it was
# Squat Pick turns the torso left (the variation's waist_yaw): in the deep squat, a can close to the
# body or to the midline pressed the right shoulder's roll link against the torso (30 of 120 layouts
# in-process) and the hand stopped short. Turned, the right shoulder comes forward over the can.
# Seeds 1000-1119 in-process: 107 of 120 straight; held at 0.15, 0.25, 0.40 rad: 110, 111, 107;
# turned right (-0.25): 74; drawn 0.2-0.3 and turned over 1.5 s (this): 114, the layouts with the
# can nearest the robot 27 of 29 (straight: 21). Pick & Place was not tried.
TURNS_WAIST = frozenset({"squat-pick"})


@dataclass(frozen=True)
class Variation:
    """How one episode's demonstration differs from the nominal one."""

    speed: float = 1.0  # phase durations are divided by this
    approach_up: float = 0.10  # m above the grip point before descending
    approach_yaw: float = 0.0  # rad, the fingers' heading off the can's nearest face
    grip_depth: float = -0.015  # m, the grip point below the can's centre (negative: above)
    close: float = 1.0  # fraction of the profile's closed hand
    squat_height: float = 0.42  # m, the height command while picking off the stool
    reach_height: float = 0.59  # m, the height command while working at the table
    waist_yaw: float = 0.25  # rad, the torso turned left (+) while picking off the stool (TURNS_WAIST)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> Variation:
        return cls(speed=float(rng.uniform(0.85, 1.2)), approach_up=float(rng.uniform(0.08, 0.13)),
                   approach_yaw=float(np.radians(rng.uniform(-10.0, 10.0))), grip_depth=float(rng.uniform(-0.025, 0.0)),
                   close=float(rng.uniform(0.85, 1.0)), squat_height=float(rng.uniform(0.40, 0.45)),
                   reach_height=float(rng.uniform(0.57, 0.61)), waist_yaw=float(rng.uniform(0.2, 0.3)))


@dataclass(frozen=True)
class Phase:
    name: str
    duration: float  # s, before the variation's speed
    target: Callable[[ExpertPlan, np.ndarray], np.ndarray | None] | None = None  # grip point from the qpos; None: keep
    hand: float | None = None  # closed fraction at the phase's end; None: keep
    height: float | None = None  # loco height command at the phase's end; None: keep
    home: bool = False  # the arm goes back to the default pose
    aim: bool = False  # the fingers point from the shoulder toward the target (carrying), not along the can
    tolerance: float = 0.04  # m: a phase whose IK ends further from its target gives the episode up
    track: bool = False  # the goal is solved again every TRACK_S from the body as it is then (near the can)
    keep_goal: bool = False  # a phase without a target of its own goes on holding the last one (closing the hand)


def _min_jerk(tau: float) -> float:
    tau = min(max(tau, 0.0), 1.0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


class ExpertPlan:
    """One episode's demonstration, driven by the world's qpos (`qpos_source`) as it goes.

    `takeover`: the last command of whoever drove before (a policy in a DAgger round); the plan
    then starts from its arms and height, without settling, instead of from the rest pose."""

    def __init__(self, task: TaskSpec, profile: RobotProfile, qpos_source: Callable[[], np.ndarray | None],
                 variation: Variation = Variation(), model: mujoco.MjModel | None = None,
                 takeover: TeleopFrame | None = None, track_s: float | None = TRACK_S) -> None:
        self.task, self.profile, self.qpos_source, self.v = task, profile, qpos_source, variation
        self.model = model if model is not None else build_spec(profile, task.scene, [ROBOT]).compile()
        self.data = mujoco.MjData(self.model)
        self.phases = _PHASES[task.name]
        self.arm_idx = profile.arm_idx
        default = profile.default_pose
        self.arms = default[self.arm_idx].copy()  # 14, left then right
        self.hand = 0.0
        self.height = STAND_HEIGHT
        self._waist = (0.0, variation.waist_yaw if task.name in TURNS_WAIST else 0.0)  # from, to
        self._t = 0.0
        if takeover is not None:  # from what the one driving before commanded: no settling, no jump home
            self.phases = tuple(p for p in self.phases if p.name != "settle")
            if takeover.arms is not None:
                self.arms = np.asarray(takeover.arms, dtype=float).copy()
            if takeover.loco is not None:
                self.height = float(takeover.loco[3])
            if takeover.waist_yaw is not None:
                self._waist = (float(takeover.waist_yaw), self._waist[1])
        self._from = (self.arms.copy(), self.hand, self.height)
        self._to = self._from
        self._phase = -1
        self._t_phase = 0.0
        self._ends = np.cumsum([p.duration / variation.speed for p in self.phases])
        self.failed: str | None = None  # why a phase could not be planned (the can out of reach)
        self._heading: float | None = None
        self._qadr: np.ndarray | None = None
        self.track_s = track_s
        self._goal: tuple[np.ndarray, np.ndarray, float] | None = None  # grip point (world), hand frame, tolerance
        self._solved_t = 0.0

    @property
    def duration(self) -> float:
        return float(self._ends[-1])

    @property
    def phase(self) -> str:
        return self.phases[self._phase].name if self._phase >= 0 else "start"

    # ---- world facts -----------------------------------------------------------------------
    def body(self, qpos: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        b = self.data.body(name)
        return b.xpos.copy(), b.xmat.reshape(3, 3).copy()

    def aim(self, qpos: np.ndarray, target: np.ndarray) -> float:
        """The heading from the right shoulder to `target`: where a reaching arm points naturally."""
        shoulder, _ = self.body(qpos, f"{ROBOT}/right_shoulder_pitch_link")
        return float(np.arctan2(target[1] - shoulder[1], target[0] - shoulder[0]))

    def can_headings(self, qpos: np.ndarray, target: np.ndarray) -> list[float]:
        """Headings along the can's faces (a box is 4-fold symmetric), nearest to the arm's aim first."""
        _, rot = self.body(qpos, "can")
        yaw, aim = float(np.arctan2(rot[1, 0], rot[0, 0])), self.aim(qpos, target)
        faces = [yaw + k * np.pi / 2 for k in range(4)]
        off = [abs((f - aim + np.pi) % (2 * np.pi) - np.pi) for f in faces]
        return [aim + (f - aim + np.pi) % (2 * np.pi) - np.pi for _, f in sorted(zip(off, faces))][:2]

    def palm_down(self, heading: float) -> np.ndarray:
        h = heading + self.v.approach_yaw
        return hand_frame((np.cos(h), np.sin(h), 0.0), (0.0, 0.0, -1.0), "right")

    # ---- stepping --------------------------------------------------------------------------
    def read(self, t: float) -> TeleopFrame | None:
        """The frame at `t` s into the episode; None once the plan is over (or could not go on)."""
        if self.failed is not None or t >= self.duration:
            return None
        self._t = t
        k = int(np.searchsorted(self._ends, t, side="right"))
        while self._phase < k:
            self._start(self._phase + 1)
            if self.failed is not None:
                return None
        start = self._ends[k - 1] if k > 0 else 0.0
        if self.track_s is not None and self._goal is not None and t - self._solved_t >= self.track_s:
            self._track(t)
        s = _min_jerk((t - start) / (self._ends[k] - start))
        (a0, h0, z0), (a1, h1, z1) = self._from, self._to
        self.arms, self.hand, self.height = a0 + s * (a1 - a0), h0 + s * (h1 - h0), z0 + s * (z1 - z0)
        return self.frame()

    def frame(self) -> TeleopFrame:
        p = self.profile
        hands = np.concatenate([np.zeros(7), self.hand * np.asarray(p.hand_poses["right_closed"])])
        w0, w1 = self._waist
        return TeleopFrame(loco=np.array([0.0, 0.0, 0.0, self.height]), arms=self.arms.copy(), hands=hands,
                           waist_yaw=w0 + (w1 - w0) * _min_jerk(self._t / WAIST_RAMP_S))

    def _start(self, k: int) -> None:
        self._phase = k
        ph = self.phases[k]
        self._from = self._to
        arms, hand, height = (x.copy() if isinstance(x, np.ndarray) else x for x in self._to)
        if ph.home:
            arms = self.profile.default_pose[self.arm_idx].copy()
        elif ph.target is not None:
            qpos = self.qpos_source()
            if qpos is None:
                self.failed = "no world state to plan from"
                return
            target = ph.target(self, qpos)
            q = qpos.copy()
            q[self._arm_qadr()] = arms  # plan from where the arm is commanded to be
            if ph.aim:  # a can in the hand turns with it; what matters is that the arm reaches
                headings = [self.aim(qpos, target)]
            elif self._heading is None:  # the grasp's heading: along one of the can's faces
                headings = self.can_headings(qpos, target)
            else:
                headings = [self._heading]
            # from the commanded arm and, as a second start, from the rest pose: damped least
            # squares can stall in a folded arm that a fresh start unfolds
            starts = (arms[7:], self.profile.default_pose[self.arm_idx][7:])
            sols = [(solve_arm(self.model, q, f"{ROBOT}/", "right", target, self.palm_down(h), q0=q0), h)
                    for h in headings for q0 in starts]
            sol, heading = min(sols, key=lambda sh: sh[0].position_error)
            if not ph.aim and self._heading is None:
                self._heading = heading
            if sol.position_error > ph.tolerance:
                self.failed = f"{ph.name}: the hand cannot reach {np.round(target, 3)} ({sol.position_error:.3f} m off)"
                return
            arms[7:] = sol.q
            self._goal = (target, self.palm_down(heading), ph.tolerance) if ph.track else None
        elif not ph.keep_goal:
            self._goal = None
        self._solved_t = self._ends[k - 1] if k > 0 else 0.0
        if ph.hand is not None:
            hand = ph.hand * self.v.close if ph.hand > 0 else 0.0
        if ph.height is not None:
            height = {SQUAT: self.v.squat_height, REACH: self.v.reach_height}.get(ph.height, ph.height)
        self._to = (arms, hand, height)

    def _track(self, t: float) -> None:
        """Solve the phase's goal again from the body as it is now: the pelvis still sinks after
        a squat's height command has arrived, and sways while the arm moves, so an arm pose
        solved at the phase's start put the hand up to 12 cm beside the can by its end."""
        qpos = self.qpos_source()
        if qpos is None:
            return
        self._solved_t = t
        target, rotation, tolerance = self._goal
        arms = self._to[0].copy()
        q = qpos.copy()
        q[self._arm_qadr()] = arms
        sol = solve_arm(self.model, q, f"{ROBOT}/", "right", target, rotation, q0=arms[7:], iterations=TRACK_ITERATIONS)
        if sol.position_error < tolerance:  # else keep the pose solved before
            arms[7:] = sol.q
            self._to = (arms, *self._to[1:])

    def _arm_qadr(self) -> np.ndarray:
        if self._qadr is None:
            names = [self.profile.joint_names[i] for i in self.arm_idx]
            self._qadr = np.array([self.model.jnt_qposadr[self.model.joint(f"{ROBOT}/{n}").id] for n in names])
        return self._qadr


# Grip-point targets, from the qpos at the phase's start.
def _grip_point(e: ExpertPlan, q: np.ndarray) -> np.ndarray:
    e.data.qpos[:] = q
    mujoco.mj_kinematics(e.model, e.data)
    wrist = e.data.body(f"{ROBOT}/right_wrist_yaw_link")
    return wrist.xpos + wrist.xmat.reshape(3, 3) @ np.asarray(DEX3_GRIP["right"])


def _hand_up(e: ExpertPlan, q: np.ndarray) -> np.ndarray:
    """Straight up from where the hanging hand's grip point is: clear of the table and the can."""
    return _grip_point(e, q) + (-0.02, 0.0, 0.10)


def _can_grip(e: ExpertPlan, q: np.ndarray) -> np.ndarray:
    """Where the can is gripped before the variation's depth: 5 cm below its top (its centre for the 10 cm can)."""
    half = float(e.model.geom_size[e.model.body("can").geomadr[0]][2])
    return e.body(q, "can")[0] + (0.0, 0.0, half - CAN[2])


def _raise(e: ExpertPlan, q: np.ndarray) -> np.ndarray:
    """Higher above the can than the approach: from the hanging arm to here the fingers pass above it."""
    return _can_grip(e, q) + (0.0, 0.0, e.v.approach_up + 0.03)


def _above_can(e: ExpertPlan, q: np.ndarray) -> np.ndarray:
    return _can_grip(e, q) + (0.0, 0.0, e.v.approach_up)


def _at_can(e: ExpertPlan, q: np.ndarray) -> np.ndarray:
    return _can_grip(e, q) - (0.0, 0.0, e.v.grip_depth)


def _lifted(up: float) -> Callable[[ExpertPlan, np.ndarray], np.ndarray]:
    def target(e: ExpertPlan, q: np.ndarray) -> np.ndarray:
        return _can_grip(e, q) + (0.0, 0.0, up)
    return target


def _over_tray(drop: float) -> Callable[[ExpertPlan, np.ndarray], np.ndarray]:
    """Above the tray's centre: the can's bottom `drop` m above the tray floor."""
    def target(e: ExpertPlan, q: np.ndarray) -> np.ndarray:
        tray, _ = e.body(q, "tray")
        return tray + (0.0, 0.0, 0.005 + CAN[2] + drop - e.v.grip_depth)
    return target


def _back(e: ExpertPlan, q: np.ndarray) -> np.ndarray:
    """Straight up from where the open hand is, out of the tray, the fingers clear of the can and the walls."""
    tray, _ = e.body(q, "tray")
    return np.array([*_grip_point(e, q)[:2], tray[2] + TRAY[2] + CAN[2] * 2 + 0.08])


_PHASES: dict[str, tuple[Phase, ...]] = {
    "pick-place": (
        Phase("settle", 1.0),
        Phase("hand up", 1.0, _hand_up, hand=0.0, aim=True, tolerance=0.05),  # before the crouch lowers it onto the can
        Phase("crouch", 2.0, height=REACH),
        Phase("raise", 1.2, _raise, tolerance=0.05),
        Phase("above", 1.0, _above_can),
        Phase("down", 1.5, _at_can),
        Phase("close", 1.0, hand=1.0),
        Phase("lift", 1.5, _lifted(0.12)),
        Phase("carry", 2.0, _over_tray(0.10), aim=True),
        Phase("lower", 1.2, _over_tray(0.015), aim=True),
        Phase("open", 0.8, hand=0.0),
        Phase("away", 1.2, _back, aim=True, tolerance=0.05),
        # It stays crouched with the hand up: standing up from the crouch is where the shipped
        # π_loco strays (it stepped 0.3-0.8 m away in 2 of 3 trials), and the hanging arm of a
        # crouched robot would sweep the tray. A reset stands the robot up for the next episode.
        Phase("wait", 2.0),
    ),
    "squat-pick": (
        Phase("settle", 1.5),
        Phase("hand up", 1.0, _hand_up, hand=0.0, aim=True, tolerance=0.05),  # before the squat lowers it onto the can
        Phase("squat", 3.0, height=SQUAT),
        Phase("raise", 1.2, _raise, tolerance=0.05),
        Phase("above", 1.2, _above_can, track=True),
        # 4-6 cm short at the down's start is often made up as the squat sinks on: tracked, 6 cm
        # gave up fewer layouts than 4 (in-process, 120 layouts: 107 done, was 105)
        Phase("down", 1.5, _at_can, track=True, tolerance=0.06),
        Phase("close", 1.0, hand=1.0, keep_goal=True),
        Phase("lift", 1.2, _lifted(0.08)),
        Phase("stand", 3.0, height=STAND_HEIGHT),
        Phase("hold", 3.0),
    ),
}
