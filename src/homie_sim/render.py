"""Headless MuJoCo rendering of a robot's head camera, from a qpos.

The model is the robot's (or the shared world's) with a camera added where the G1's head
camera sits. Headless rendering uses EGL; on a machine without a GPU that is Mesa's CPU
renderer, where shadows, reflections, the skybox and multisampling cost most of the time
(a 640x480 frame: about 440 ms with them, 75 ms without, on 2 EPYC cores), so they are
off; an operator does not need them to see the hands. The video service's sim source and
`homie-robot rehearse --frames` both render through here.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: choose the headless backend

import cv2  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from homie_common.profiles import RobotProfile  # noqa: E402
from homie_common.state import SimWorld  # noqa: E402
from homie_sim.assets import AssetError, model_path  # noqa: E402
from homie_sim.lowpoly import decimate  # noqa: E402
from homie_sim.scene import build_spec, get_scene, prefix  # noqa: E402

logging.getLogger("OpenGL").setLevel(logging.WARNING)  # PyOpenGL's INFO lines say nothing useful here
log = logging.getLogger("homie.sim")
CAMERA_NAME = "homie_head"


class RenderError(RuntimeError):
    """The camera cannot be built or rendered; the message says why."""


@dataclass(frozen=True)
class CameraMount:
    """Where the head camera sits on the robot (the G1's D455 mount, in `body`'s frame)."""

    body: str = "torso_link"
    pos: tuple[float, float, float] = (0.0576, 0.0175, 0.4299)
    tilt_deg: float = 45.0  # below horizontal: both hands stay in view from arms down to reaching forward
    fovy_deg: float = 70.0


def look_forward_quat(tilt_deg: float) -> np.ndarray:
    """Orientation of a MuJoCo camera (looks along its -z, y up) facing the body's +x, pitched down."""
    th = np.radians(tilt_deg)
    right = np.array([0.0, -1.0, 0.0])
    up = np.array([np.sin(th), 0.0, np.cos(th)])
    back = np.cross(right, up)  # the camera's +z, opposite to where it looks
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([right, up, back]).ravel())
    return quat


def build_model(profile: RobotProfile, width: int, height: int, mount: CameraMount = CameraMount(),
                world: SimWorld | None = None, robot: str | None = None) -> mujoco.MjModel:
    """The robot's model (or the shared `world` it stands in, with the camera on `robot`), the
    head camera added and the expensive rendering features off."""
    try:
        if world is None:
            spec, name = mujoco.MjSpec.from_file(str(model_path(profile))), mount.body
        else:
            if robot not in world.robots:
                raise RenderError(f"robot {robot!r} is not in the {world.scene} world (robots {', '.join(world.robots)})")
            spec, name = build_spec(profile, get_scene(world.scene), list(world.robots)), prefix(robot) + mount.body
    except (AssetError, ValueError) as exc:
        raise RenderError(str(exc)) from None
    body = spec.body(name)  # None when absent
    if body is None:
        raise RenderError(f"the {profile.name} model has no body {name!r} to carry the head camera")
    before, after = decimate(spec, model_path(profile).parent / spec.meshdir)
    if before:
        log.info("camera meshes simplified: %d -> %d triangles", before, after)
    body.add_camera(name=CAMERA_NAME, pos=list(mount.pos), quat=look_forward_quat(mount.tilt_deg), fovy=mount.fovy_deg)
    spec.visual.global_.offwidth = max(width, spec.visual.global_.offwidth)
    spec.visual.global_.offheight = max(height, spec.visual.global_.offheight)
    model = spec.compile()
    model.vis.quality.shadowsize = 0
    model.vis.quality.offsamples = 0  # no multisampling: halves the CPU renderer's time
    model.light_castshadow[:] = 0
    model.mat_reflectance[:] = 0
    return model


def gl_context_class():
    """The OpenGL context for MUJOCO_GL, chosen here rather than when mujoco was imported.

    mujoco picks its default context once, at import; in a process that imported it
    before this module (a test run, a tool) that may be GLFW, which aborts without a
    display. Choosing the class here makes the headless backend hold regardless.
    """
    backend = os.environ.get("MUJOCO_GL", "egl").lower()
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco.glfw import GLContext
    return GLContext


@dataclass(frozen=True)
class OutsideView:
    """A camera beside the robot that follows its pelvis (MuJoCo's tracking camera): the
    operator's view of the robot from outside, in simulation only."""

    body: str  # the tracked body, with its robot's prefix in a shared world
    distance: float = 3.2  # m
    azimuth: float = 150.0  # degrees about world z; 180 looks along +x, at the robot's back
    elevation: float = -18.0  # degrees, looking down


class SimRenderer:
    """Renders one qpos from the head camera (or `outside`) into an offscreen buffer.

    Create and use it on one thread: the GL context is current only there.
    """

    def __init__(self, model: mujoco.MjModel, width: int, height: int, outside: OutsideView | None = None) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.width, self.height = width, height
        self._gl = gl_context_class()(width, height)
        self._gl.make_current()
        self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._scene = mujoco.MjvScene(model, maxgeom=4000)
        off = mujoco.mjtRndFlag
        for flag in (off.mjRND_SHADOW, off.mjRND_REFLECTION, off.mjRND_SKYBOX):
            self._scene.flags[flag] = 0
        self._opt = mujoco.MjvOption()
        self._pert = mujoco.MjvPerturb()
        self._cam = mujoco.MjvCamera()
        if outside is None:
            self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            self._cam.fixedcamid = model.camera(CAMERA_NAME).id
        else:
            self._cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            self._cam.trackbodyid = model.body(outside.body).id
            self._cam.distance, self._cam.azimuth, self._cam.elevation = outside.distance, outside.azimuth, outside.elevation
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.empty((height, width, 3), dtype=np.uint8)

    def _draw(self, qpos: np.ndarray) -> np.ndarray:
        self.data.qpos[:] = qpos
        mujoco.mj_forward(self.model, self.data)
        self._gl.make_current()
        mujoco.mjv_updateScene(
            self.model, self.data, self._opt, self._pert, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        mujoco.mjr_render(self._rect, self._scene, self._con)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        return self._rgb[::-1]  # OpenGL's rows run bottom up

    def render(self, qpos: np.ndarray) -> np.ndarray:
        """BGR uint8 image of the scene at `qpos`."""
        return cv2.cvtColor(self._draw(qpos), cv2.COLOR_RGB2BGR)

    def segment(self, qpos: np.ndarray) -> np.ndarray:
        """Per pixel, the id of the model geom seen there (-1: nothing), to check what is in view."""
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        try:
            rgb = self._draw(qpos).astype(np.int64)
        finally:
            flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
        seg = rgb[..., 0] | (rgb[..., 1] << 8) | (rgb[..., 2] << 16)  # scene geom index + 1
        to_geom = np.full(self._scene.ngeom + 1, -1, dtype=np.int64)
        for i in range(self._scene.ngeom):
            g = self._scene.geoms[i]
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                to_geom[i + 1] = g.objid
        return to_geom[np.clip(seg, 0, self._scene.ngeom)]

    def close(self) -> None:
        self._con.free()
        self._gl.free()
