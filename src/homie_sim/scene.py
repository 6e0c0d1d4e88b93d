"""Simulated worlds with several robots and props in one physics.

A scene is typed data (where each robot stands, which props lie about); `build_spec`
turns it into a MuJoCo spec. The robot service compiles it to step the physics and the
video service compiles the very same spec to render a robot's head camera, so the qpos a
robot publishes fits the renderer's model exactly. Robot `g1a`'s joints, bodies, sites,
actuators and sensors are named `g1a/<name>`.

The robot model comes from the profile's scene file (floor, lights, sky and the robot);
the robot is taken out of it and attached once per placement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco

from homie_sim.assets import model_path
from homie_common.profiles import RobotProfile


@dataclass(frozen=True)
class Placement:
    """Where one robot starts: on the floor at (x, y), facing `yaw` (rad, 0 = +x)."""

    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class Prop:
    """A box, sphere or tray: a free body when `mass` > 0 (it can be picked up), else fixed."""

    name: str
    # "box" (size = half extents), "sphere" (size = (radius,)) or "tray" (size = inner half
    # extents x, y and the wall height: a floor 1 cm thick with four 1 cm walls around it)
    shape: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    mass: float = 0.0
    friction: float = 1.0


@dataclass(frozen=True)
class ContactConfig:
    """The world's friction model. MuJoCo's default (pyramidal cones, impratio 1) lets a
    pinched object creep out of a hand; elliptic cones with a high impratio make static
    friction hold, which grasping needs (MuJoCo's own advice for manipulation)."""

    cone: str = "pyramidal"  # or "elliptic"
    impratio: float = 1.0


@dataclass(frozen=True)
class SceneConfig:
    name: str
    placements: tuple[Placement, ...]  # one per robot, in the order robots are given
    props: tuple[Prop, ...] = field(default_factory=tuple)
    description: str = ""
    contact: ContactConfig = field(default_factory=ContactConfig)


# Two G1s facing each other 0.9 m apart, a pedestal at the first robot's right hand with an
# apple on it. Reaching forward (shoulder pitch about -1.2) the two robots' hands meet
# midway: the paper's robot-to-robot handover (Fig. 1b), one operator per robot.
HANDOVER = SceneConfig(
    name="handover",
    placements=(Placement(-0.45, 0.0, 0.0), Placement(0.45, 0.0, math.pi)),
    props=(
        Prop("pedestal", "box", (0.08, 0.08, 0.375), (-0.08, -0.32, 0.375), (0.55, 0.45, 0.35, 1.0)),
        Prop("apple", "sphere", (0.03,), (-0.08, -0.32, 0.781), (0.8, 0.1, 0.1, 1.0), mass=0.15, friction=1.5),
    ),
    description="two robots facing each other across a pedestal with an apple on it",
    # Grasping friction: rehearsing homie_drive/scripts/handover_{a,b}.txt with g1b's start moved
    # from -1.5 to +1.5 s in steps of 0.25 s, the apple ends in g1b's hand 10 of 13 times with
    # these settings (every start from -1.0 to +1.25 s) and 0 of 13 with MuJoCo's defaults
    # (the scripts were solved and tuned with these settings; earlier hand-made grasps under
    # the defaults also lost the apple within seconds, squeezed out of the closing fingers).
    contact=ContactConfig(cone="elliptic", impratio=10.0),
)

SCENES: dict[str, SceneConfig] = {s.name: s for s in (HANDOVER,)}


def all_scenes() -> dict[str, SceneConfig]:
    """These scenes and the task scenes (tasks.py, which builds on this module)."""
    from homie_sim.tasks import TASKS

    return {**SCENES, **{t.name: t.scene for t in TASKS.values()}}


def get_scene(name: str) -> SceneConfig:
    scenes = all_scenes()
    try:
        return scenes[name]
    except KeyError:
        raise ValueError(f"unknown scene {name!r} (available: {', '.join(scenes)})") from None


def prefix(robot: str) -> str:
    """The name prefix of one robot's elements in a shared world."""
    return f"{robot}/"


def yaw_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def build_spec(profile: RobotProfile, scene: SceneConfig, robots: list[str]) -> mujoco.MjSpec:
    """The scene's spec with `robots[i]` at `scene.placements[i]`; raises ValueError on a mismatch."""
    if len(robots) != len(scene.placements):
        raise ValueError(f"scene {scene.name!r} holds {len(scene.placements)} robots, got {len(robots)}: {robots}")
    if len(set(robots)) != len(robots):
        raise ValueError(f"robot ids must differ, got {robots}")
    path = str(model_path(profile))
    spec = mujoco.MjSpec.from_file(path)
    root = spec.body(profile.pelvis_body)
    if root is None:
        raise ValueError(f"{path} has no body {profile.pelvis_body!r} to place")
    spec.delete(root)
    for robot, place in zip(robots, scene.placements):
        one = mujoco.MjSpec.from_file(path)
        frame = spec.worldbody.add_frame(pos=[place.x, place.y, 0.0], quat=yaw_quat(place.yaw))
        frame.attach_body(one.body(profile.pelvis_body), prefix(robot), "")
    for p in scene.props:
        _add_prop(spec, p)
    _set_contact(spec, scene.contact)
    return spec


def _set_contact(spec: mujoco.MjSpec, c: ContactConfig) -> None:
    cones = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
    if c.cone not in cones:
        raise ValueError(f"contact cone must be one of {', '.join(cones)}, got {c.cone!r}")
    if not c.impratio >= 1.0:
        raise ValueError(f"contact impratio must be >= 1, got {c.impratio}")
    spec.option.cone = cones[c.cone]
    spec.option.impratio = c.impratio


def _tray_parts(hx: float, hy: float, wall: float, t: float = 0.005) -> list[tuple[list[float], list[float]]]:
    """(half extents, centre) of a tray's floor and walls, around its floor's centre."""
    return [([hx + 2 * t, hy + 2 * t, t], [0.0, 0.0, 0.0]),
            ([t, hy + 2 * t, wall / 2], [hx + t, 0.0, wall / 2]), ([t, hy + 2 * t, wall / 2], [-hx - t, 0.0, wall / 2]),
            ([hx, t, wall / 2], [0.0, hy + t, wall / 2]), ([hx, t, wall / 2], [0.0, -hy - t, wall / 2])]


def _add_prop(spec: mujoco.MjSpec, p: Prop) -> None:
    shapes = {"box": mujoco.mjtGeom.mjGEOM_BOX, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE}
    if p.shape == "tray":
        if p.mass <= 0 or len(p.size) != 3:
            raise ValueError(f"prop {p.name!r}: a tray is a free body (mass > 0) of size (x, y, wall height)")
        body = spec.worldbody.add_body(name=p.name, pos=list(p.pos))
        body.add_freejoint(name=f"{p.name}_free")
        parts = _tray_parts(*p.size)
        for i, (size, pos) in enumerate(parts):
            body.add_geom(name=f"{p.name}_{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=pos, rgba=list(p.rgba),
                          mass=p.mass / len(parts), friction=[p.friction, 0.01, 0.002], condim=6 if i == 0 else 3)
        return
    if p.shape not in shapes:
        raise ValueError(f"prop {p.name!r}: shape must be one of box, sphere, tray, got {p.shape!r}")
    size = list(p.size) + [0.0] * (3 - len(p.size))
    # torsional and rolling friction as well (condim 6 below): a nudged apple stops, it does not
    # roll off the pedestal on a frictionless pivot, and a pinched one does not spin out
    geom = dict(type=shapes[p.shape], size=size, rgba=list(p.rgba), friction=[p.friction, 0.01, 0.002])
    if p.mass > 0:
        body = spec.worldbody.add_body(name=p.name, pos=list(p.pos))
        body.add_freejoint(name=f"{p.name}_free")
        body.add_geom(name=p.name, mass=p.mass, condim=6, **geom)
    else:
        spec.worldbody.add_geom(name=p.name, pos=list(p.pos), **geom)
