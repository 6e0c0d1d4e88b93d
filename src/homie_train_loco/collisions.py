"""The evaluation model's hands and self-collisions, carried into the feet-only training model.

eval-loco scores policies on the Menagerie G1 with Dex3-1 hands, where every link collides
with every other but its parent. The feet-only model has no hands (0.53 kg less at each
wrist) and lets the arms pass through the torso and the thighs, so a policy trained on it
never feels a hand on a thigh or a knee on a knee. (They were not what made iteration 4 200
fall more in eval-loco than in training: that was the simulator's target clip, docs/research-log.md.)
Both models share their body frames, so the Menagerie's collision meshes copy over as they
are, each body pair as explicit `<pair>`s: the feet-only model's contact bits stay off, and
MuJoCo tests only the listed pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from homie_sim.assets import model_path
from homie_common.profiles import load_profile

HAND_ROOTS = ("left_wrist_yaw_link", "right_wrist_yaw_link")
# The soles keep the feet-only model's boxes and foot pairs; the rest of each leg collides.
SOLE_BODIES = ("left_ankle_roll_link", "right_ankle_roll_link")
# Links that can reach the floor in a deep squat or a stumble, besides the soles.
FLOOR_BODIES = ("left_knee_link", "right_knee_link", *HAND_ROOTS, "left_elbow_link", "right_elbow_link")
# Hulls cut to this many vertices (qhull keeps a subset of the extreme points). Uncut, the
# hulls have up to 10 000 vertices and collisions took 40 of the 118 us of a physics step.
MAX_HULL_VERTICES = 64


@dataclass
class CollisionGeom:
    body: str  # the training model's body the geom hangs on
    type: int  # mjtGeom
    size: np.ndarray  # primitives' size (unused for meshes)
    pos: np.ndarray  # geom frame in the body's frame
    quat: np.ndarray
    vertices: np.ndarray | None = None  # [V, 3] in the geom's frame, for meshes


@dataclass
class HandInertia:
    body: str
    mass: float
    ipos: np.ndarray  # centre of mass in the body frame
    inertia: np.ndarray  # [3, 3] about the centre of mass, in the body frame


def reference_model(robot_profile: str = "g1") -> mujoco.MjModel:
    """The model eval-loco scores on (the robot profile's Menagerie scene)."""
    return mujoco.MjModel.from_xml_path(str(model_path(load_profile(robot_profile))))


def _ancestor(m: mujoco.MjModel, body: int, names: tuple[str, ...]) -> str | None:
    while body > 0:
        if m.body(body).name in names:
            return m.body(body).name
        body = int(m.body_parentid[body])
    return None


def _relative(d: mujoco.MjData, body: int, pos: np.ndarray, mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A world pose (pos, 3x3 mat) expressed in `body`'s frame."""
    rot = d.xmat[body].reshape(3, 3)
    local = rot.T @ mat.reshape(3, 3)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, local.ravel())
    return rot.T @ (pos - d.xpos[body]), quat


def hull_vertices(m: mujoco.MjModel, mesh: int) -> np.ndarray:
    """The vertices of a mesh's convex hull (what MuJoCo collides), from the compiled hull graph.

    The graph is [numvert, numface, vert_edgeadr[numvert], vert_globalid[numvert], ...].
    """
    start, adr = m.mesh_vertadr[mesh], m.mesh_graphadr[mesh]
    if adr < 0:
        return m.mesh_vert[start:start + m.mesh_vertnum[mesh]].astype(float)
    numvert = int(m.mesh_graph[adr])
    ids = m.mesh_graph[adr + 2 + numvert:adr + 2 + 2 * numvert]
    return m.mesh_vert[start + ids].astype(float)


def collision_geoms(ref: mujoco.MjModel) -> list[CollisionGeom]:
    """The reference model's colliding geoms, each hand (palm and fingers) as one convex mesh.

    The training model has no finger joints: a hand is its links at the reference's rest
    pose, where eval-loco holds them, and one hull instead of nine keeps the pair count down.
    """
    d = mujoco.MjData(ref)
    mujoco.mj_forward(ref, d)
    out: list[CollisionGeom] = []
    hands: dict[str, list[np.ndarray]] = {name: [] for name in HAND_ROOTS}
    for g in range(ref.ngeom):
        if not (ref.geom_contype[g] or ref.geom_conaffinity[g]) or ref.geom_bodyid[g] == 0:
            continue
        body = int(ref.geom_bodyid[g])
        hand = _ancestor(ref, body, HAND_ROOTS)
        owner = hand or ref.body(body).name
        if owner in SOLE_BODIES:
            continue
        pos, quat = _relative(d, ref.body(owner).id, d.geom_xpos[g], d.geom_xmat[g])
        kind = int(ref.geom_type[g])
        vertices = None
        if kind == mujoco.mjtGeom.mjGEOM_MESH:
            vertices = hull_vertices(ref, int(ref.geom_dataid[g]))
        if hand is not None:
            if kind == mujoco.mjtGeom.mjGEOM_BOX:
                vertices = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * ref.geom_size[g]
            if vertices is None:
                raise ValueError(f"geom {g} on {ref.body(body).name}: only meshes and boxes join a hand's hull")
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, quat)
            hands[hand].append(pos + vertices @ rot.reshape(3, 3).T)
            continue
        out.append(CollisionGeom(owner, kind, ref.geom_size[g].copy(), pos, quat, vertices))
    for name, parts in hands.items():
        if parts:
            out.append(CollisionGeom(name, int(mujoco.mjtGeom.mjGEOM_MESH), np.zeros(3), np.zeros(3),
                                     np.array([1.0, 0, 0, 0]), np.concatenate(parts)))
    return out


def hand_inertias(ref: mujoco.MjModel) -> list[HandInertia]:
    """Each wrist-yaw link with its Dex3-1 hand as one rigid body (fingers at rest)."""
    d = mujoco.MjData(ref)
    mujoco.mj_forward(ref, d)
    out = []
    for name in HAND_ROOTS:
        root = ref.body(name).id
        bodies = [b for b in range(ref.nbody) if _ancestor(ref, b, (name,)) == name]
        mass = float(sum(ref.body_mass[b] for b in bodies))
        com = sum(ref.body_mass[b] * d.xipos[b] for b in bodies) / mass
        inertia = np.zeros((3, 3))
        for b in bodies:
            rot = d.ximat[b].reshape(3, 3)
            r = d.xipos[b] - com
            inertia += rot @ np.diag(ref.body_inertia[b]) @ rot.T + ref.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
        frame = d.xmat[root].reshape(3, 3)
        out.append(HandInertia(name, mass, frame.T @ (com - d.xpos[root]), frame.T @ inertia @ frame))
    return out


def principal_axes(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments and the quaternion of their axes, the form a body's inertial takes."""
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, axes.ravel())
    return moments, quat


def add_hands(spec: mujoco.MjSpec, ref: mujoco.MjModel) -> None:
    """Give the training model's wrists the mass and inertia of the Dex3-1 hands."""
    for hand in hand_inertias(ref):
        body = spec.body(hand.body)
        body.mass, body.ipos = hand.mass, hand.ipos
        body.inertia, body.iquat = principal_axes(hand.inertia)
        body.explicitinertial = True


def add_self_collisions(spec: mujoco.MjSpec, ref: mujoco.MjModel) -> int:
    """Copy the reference's collision meshes and pair every two bodies MuJoCo would let touch.

    MuJoCo skips contacts between a body and its parent; explicit pairs are not filtered,
    so the same rule is applied here. Returns the number of pairs added.
    """
    parent = {spec.bodies[i].name: (spec.bodies[i].parent.name if spec.bodies[i].parent else "")
              for i in range(len(spec.bodies))}
    geoms: dict[str, list[str]] = {}
    for k, geom in enumerate(collision_geoms(ref)):
        name = f"self_{geom.body}_{k}"
        extra = {}
        if geom.vertices is not None:
            spec.add_mesh(name=f"{name}_mesh", uservert=geom.vertices.ravel().tolist(), maxhullvert=MAX_HULL_VERTICES)
            extra["meshname"] = f"{name}_mesh"
        else:
            extra["size"] = geom.size
        spec.body(geom.body).add_geom(name=name, type=mujoco.mjtGeom(geom.type), pos=geom.pos, quat=geom.quat,
                                      contype=0, conaffinity=0, group=3, mass=0.0, **extra)
        geoms.setdefault(geom.body, []).append(name)
    bodies = sorted(geoms)
    count = 0
    for i, a in enumerate(bodies):
        for b in bodies[i + 1:]:
            if parent[a] == b or parent[b] == a:
                continue
            for ga in geoms[a]:
                for gb in geoms[b]:
                    spec.add_pair(name=f"{ga}__{gb}", geomname1=ga, geomname2=gb, condim=3)
                    count += 1
    for body in FLOOR_BODIES:
        for g in geoms.get(body, []):
            spec.add_pair(name=f"floor__{g}", geomname1="floor", geomname2=g, condim=3)
            count += 1
    return count
