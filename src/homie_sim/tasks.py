"""The paper's two π_auto tasks as simulated scenes: where things start, and what success is.

A task is a one-robot scene (`scene.py`) whose movable props are free bodies, so their
poses travel in the qpos every renderer already gets, plus two things the scene alone does
not say:

- `layout(seed)`: where the object (and the tray, or the stool) start in episode `seed`,
  drawn from the ranges the paper's tasks vary over; the same seed gives the same layout in
  every process, so an evaluation's placements can be named and rerun;
- a `Judge`, fed the true physics state every control period, that says whether the task
  is done: from the simulator's state, never from what a camera or a policy believes.

Pick & Place: a can on a table, anywhere over 20 x 30 cm and +-30 deg of yaw in front of
the right hand (where a G1 reaches palm down without stepping: the workspace map in
docs/pi-auto.md), goes into a
tray that also starts at a random place; success once the can rests inside the tray,
released, for 1 s. Squat Pick: a taller can (20 cm) stands on a 0.3 m stool in front of the
robot, below where a standing G1's hands reach; success once it is held 0.2 m above where it
stood with the robot back up (pelvis 0.65 m above its feet) for 2 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from homie_sim.scene import ContactConfig, Placement, Prop, SceneConfig, yaw_quat

ROBOT = "g1a"  # task scenes hold one robot; its elements are named g1a/...
# The can's top (0.65 m) 5 cm below the fingertips of a standing G1's hanging right hand: on a
# 0.60 m table they touched the can as the robot settled and knocked it over. The expert
# crouches to reach down (expert.py). The table is a slab on four legs, so the knees have room
# under it when the robot crouches.
TABLE_TOP = 0.55  # m
TABLE = (0.25, 0.45, 0.02)  # the slab's half extents
TABLE_AT = (0.38, -0.05)  # its centre; the front edge 0.13 m ahead of the pelvis
CAN = (0.025, 0.025, 0.05)  # half extents: a 5 x 5 x 10 cm can, what a Dex3-1 hand closes around
TRAY = (0.08, 0.08, 0.03)  # inner half extents and wall height
STOOL_TOP = 0.3
# Squat Pick's can is taller, 5 x 5 x 20 cm: gripped 5 cm below its top, as the table's can is, it is
# then 0.45 m above the floor (its top at 0.50 m), out of reach of a standing G1 and in reach of the
# squatting one. The shipped π_loco's squat bottoms out at a 0.49 m pelvis: the 10 cm can's grip point
# (0.35 m) was 6-12 cm beyond the hand in 11 of 20 layouts tried, and with a 16 cm can (0.41 m) the
# expert still gave 14 of 60 layouts up, the hand 4-8 cm short of it; with this one, none of 60.
TALL_CAN = (0.025, 0.025, 0.10)
# The can's and the tray's footprints as circles (half diagonals, the tray with its walls) plus 2 cm
CLEARANCE = math.hypot(CAN[0], CAN[1]) + math.hypot(TRAY[0] + 0.01, TRAY[1] + 0.01) + 0.02


@dataclass(frozen=True)
class Pose2D:
    """A free body's start: (x, y) on its support, yaw about z, its centre `z` above the floor."""

    x: float
    y: float
    z: float
    yaw: float


@dataclass(frozen=True)
class TaskStatus:
    success: bool  # the success condition has held for the task's hold time (latched until reset)
    holding_s: float  # how long the condition has held now (0 when it does not)
    detail: str  # what stands between the state and success, in words

    def to_wire(self) -> dict:
        return {"success": self.success, "holding_s": round(self.holding_s, 3), "detail": self.detail}


@dataclass(frozen=True)
class TaskSpec:
    name: str
    scene: SceneConfig
    object: str
    hold_s: float
    description: str


def _sample(rng: np.random.Generator, x: tuple[float, float], y: tuple[float, float], z: float,
            yaw_deg: float) -> Pose2D:
    return Pose2D(float(rng.uniform(*x)), float(rng.uniform(*y)), z, float(np.radians(rng.uniform(-yaw_deg, yaw_deg))))


# The robot stands at the origin facing +x. Object ranges are what its right hand reaches.
PICK_PLACE = TaskSpec(
    name="pick-place",
    scene=SceneConfig(
        name="pick-place",
        placements=(Placement(0.0, 0.0, 0.0),),
        props=(
            Prop("table", "box", TABLE, (*TABLE_AT, TABLE_TOP - TABLE[2]), (0.55, 0.42, 0.3, 1.0)),
            *(Prop(f"table_leg_{i}", "box", (0.02, 0.02, (TABLE_TOP - 2 * TABLE[2]) / 2),
                   (TABLE_AT[0] + sx * (TABLE[0] - 0.02), TABLE_AT[1] + sy * (TABLE[1] - 0.02), (TABLE_TOP - 2 * TABLE[2]) / 2),
                   (0.45, 0.34, 0.24, 1.0)) for i, (sx, sy) in enumerate(((-1, -1), (-1, 1), (1, -1), (1, 1)))),
            Prop("tray", "tray", TRAY, (0.3, 0.0, TABLE_TOP + 0.006), (0.2, 0.35, 0.75, 1.0), mass=0.8),
            Prop("can", "box", CAN, (0.3, -0.2, TABLE_TOP + CAN[2]), (0.85, 0.15, 0.1, 1.0), mass=0.12, friction=1.5),
        ),
        description="a can on a table and a tray to put it in, both placed at random",
        contact=ContactConfig(cone="elliptic", impratio=10.0),  # grasping friction, as in the handover
    ),
    object="can",
    hold_s=1.0,
    description="pick the can up and put it in the tray",
)

SQUAT_PICK = TaskSpec(
    name="squat-pick",
    scene=SceneConfig(
        name="squat-pick",
        placements=(Placement(0.0, 0.0, 0.0),),
        props=(
            Prop("stool", "box", (0.12, 0.12, STOOL_TOP / 2), (0.35, -0.2, STOOL_TOP / 2), (0.45, 0.45, 0.5, 1.0),
                 mass=6.0),
            Prop("can", "box", TALL_CAN, (0.35, -0.2, STOOL_TOP + TALL_CAN[2]), (0.85, 0.15, 0.1, 1.0), mass=0.15,
                 friction=1.5),
        ),
        description="a can on a low stool in front of the robot, reachable only by squatting",
        contact=ContactConfig(cone="elliptic", impratio=10.0),
    ),
    object="can",
    hold_s=2.0,
    description="squat, pick the can off the stool, and stand back up holding it",
)

TASKS: dict[str, TaskSpec] = {t.name: t for t in (PICK_PLACE, SQUAT_PICK)}


def get_task(name: str) -> TaskSpec:
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r} (available: {', '.join(TASKS)})") from None


def layout(task: TaskSpec, seed: int) -> dict[str, Pose2D]:
    """Where each free prop starts in episode `seed`."""
    rng = np.random.default_rng([seed, 0x7A5C])
    if task.name == "pick-place":
        can = _sample(rng, (0.22, 0.42), (-0.33, -0.03), TABLE_TOP + CAN[2], 30.0)
        while True:  # the tray anywhere the right hand reaches that leaves the can standing clear of it
            tray = _sample(rng, (0.20, 0.36), (-0.30, 0.06), TABLE_TOP + 0.006, 30.0)
            if math.hypot(tray.x - can.x, tray.y - can.y) > CLEARANCE:
                return {"can": can, "tray": tray}
    # where the squatting robot's right hand reaches palm down (20 layouts of the wider 0.30-0.44 x
    # -0.30-0.00 m tried: none beyond 0.40 m ahead, and few left of -0.20 m)
    stool = _sample(rng, (0.30, 0.40), (-0.30, -0.12), STOOL_TOP / 2, 30.0)
    can_yaw = stool.yaw + float(np.radians(rng.uniform(-15.0, 15.0)))
    return {"stool": stool, "can": Pose2D(stool.x, stool.y, STOOL_TOP + TALL_CAN[2], can_yaw)}


def free_qpos_adr(model: mujoco.MjModel, body: str) -> tuple[int, int]:
    """(qpos address, dof address) of a free body's joint."""
    b = model.body(body)
    j = int(model.body_jntadr[b.id])
    if j < 0 or model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
        raise ValueError(f"body {body!r} is not a free body")
    return int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])


def place_props(model: mujoco.MjModel, data: mujoco.MjData, poses: dict[str, Pose2D]) -> None:
    for name, p in poses.items():
        a, v = free_qpos_adr(model, name)
        data.qpos[a:a + 3] = (p.x, p.y, p.z)
        data.qpos[a + 3:a + 7] = yaw_quat(p.yaw)
        data.qvel[v:v + 6] = 0.0


@dataclass
class Judge:
    """Success from the true state, updated once per control period with the world's time."""

    task: TaskSpec
    robot: str = ROBOT
    pelvis: str = "pelvis"  # the profile's pelvis and foot bodies (RobotProfile.pelvis_body, foot_bodies)
    feet: tuple[str, ...] = ("left_ankle_roll_link", "right_ankle_roll_link")
    start: dict[str, np.ndarray] = field(default_factory=dict)
    since: float | None = None
    success: bool = False
    detail: str = "not started"

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.start = {self.task.object: data.body(self.task.object).xpos.copy()}
        self.since, self.success, self.detail = None, False, "not started"

    def update(self, model: mujoco.MjModel, data: mujoco.MjData) -> TaskStatus:
        ok, detail = (_in_tray if self.task.name == "pick-place" else _lifted)(self, model, data)
        t = float(data.time)
        if ok:
            self.since = t if self.since is None else self.since
        else:
            self.since = None
        holding = 0.0 if self.since is None else t - self.since
        if holding >= self.task.hold_s:
            self.success = True
        self.detail = "done" if self.success else detail
        return TaskStatus(self.success, holding, self.detail)


def touching(model: mujoco.MjModel, data: mujoco.MjData, body: str) -> set[str]:
    me = model.body(body).id
    out = set()
    for c in data.contact[: data.ncon]:
        a, b = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
        if me in (a, b):
            out.add(model.body(int(b if a == me else a)).name)
    return out


def _speed(model: mujoco.MjModel, data: mujoco.MjData, body: str) -> float:
    _, v = free_qpos_adr(model, body)
    return float(np.linalg.norm(data.qvel[v:v + 3]))


def _in_tray(j: Judge, model: mujoco.MjModel, data: mujoco.MjData) -> tuple[bool, str]:
    can, tray = data.body("can"), data.body("tray")
    rel = tray.xmat.reshape(3, 3).T @ (can.xpos - tray.xpos)  # the can in the tray's frame
    inside = abs(rel[0]) < TRAY[0] - 0.01 and abs(rel[1]) < TRAY[1] - 0.01 and rel[2] < CAN[2] + 0.03
    if not inside:
        return False, f"can not in the tray ({math.hypot(rel[0], rel[1]):.2f} m from its centre)"
    if any(n.startswith(f"{j.robot}/") for n in touching(model, data, "can")):
        return False, "can in the tray, still in the hand"
    if _speed(model, data, "can") > 0.05:
        return False, "can in the tray, still moving"
    return True, "can resting in the tray"


def _lifted(j: Judge, model: mujoco.MjModel, data: mujoco.MjData) -> tuple[bool, str]:
    rise = float(data.body("can").xpos[2] - j.start["can"][2])
    pelvis = data.body(f"{j.robot}/{j.pelvis}")
    feet = np.mean([data.body(f"{j.robot}/{f}").xpos[2] for f in j.feet])
    height = float(pelvis.xpos[2] - feet)
    if rise < 0.2:
        return False, f"can {rise:+.2f} m from where it stood (0.20 needed)"
    if not any(n.startswith(f"{j.robot}/") for n in touching(model, data, "can")):
        return False, "can up but not in the hand"
    if height < 0.65:
        return False, f"can held, robot still low (pelvis {height:.2f} m above the feet, 0.65 needed)"
    return True, "can held up, robot standing"
