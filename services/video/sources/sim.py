"""The G1 head camera, rendered from the simulator state the robot publishes.

`homie-robot --sim` publishes its full qpos on `homie/<robot>/sim/state` at 50 Hz; this
source keeps only the newest message (RingChannel(1)) and renders it with MuJoCo from a
camera added where the G1's head camera sits. It renders only when a state newer than
the last frame has arrived, so a robot that stops publishing stops the video instead of
repeating a stale image under fresh timestamps.

Headless rendering uses EGL; on a machine without a GPU that is Mesa's CPU renderer,
where shadows, reflections, the skybox and multisampling cost most of the time (a
640x480 frame: about 440 ms with them, 75 ms without, on 2 EPYC cores), so they are
off; an operator does not need them to see the hands.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: choose the headless backend

import cv2  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import zenoh  # noqa: E402

from homie_common.keys import RobotKeys  # noqa: E402
from homie_common.profiles import RobotProfile, load_profile  # noqa: E402
from homie_common.state import SimWorld, unpack_sim_state  # noqa: E402
from homie_common.assets import AssetError, model_path  # noqa: E402
from homie_common.scene import build_spec, get_scene, prefix  # noqa: E402
from homie_video.sources.base import Frame, SourceError  # noqa: E402

log = logging.getLogger("homie.video")
SILENCE_S = 3.0  # no usable sim state this long: say so once
logging.getLogger("OpenGL").setLevel(logging.WARNING)  # PyOpenGL's INFO lines say nothing useful here
CAMERA_NAME = "homie_head"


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
                raise SourceError(f"robot {robot!r} is not in the {world.scene} world (robots {', '.join(world.robots)})")
            spec, name = build_spec(profile, get_scene(world.scene), list(world.robots)), prefix(robot) + mount.body
    except (AssetError, ValueError) as exc:
        raise SourceError(str(exc)) from None
    body = spec.body(name)  # None when absent
    if body is None:
        raise SourceError(f"the {profile.name} model has no body {name!r} to carry the head camera")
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


class SimRenderer:
    """Renders one qpos from the head camera into an offscreen buffer.

    Create and use it on one thread: the GL context is current only there.
    """

    def __init__(self, model: mujoco.MjModel, width: int, height: int) -> None:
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
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = model.camera(CAMERA_NAME).id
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


class SimCameraSource:
    name = "sim"
    continuous = False  # renders on demand from the newest state: nothing goes stale unread

    def __init__(self, session: zenoh.Session, robot: str, width: int, height: int, profile: str = "g1") -> None:
        self.session = session
        self.robot = robot
        self.key = RobotKeys(robot).sim_state
        self.width, self.height = width, height
        self.profile = load_profile(profile)
        self._renderer: SimRenderer | None = None
        self._world: SimWorld | None = None  # the world the renderer's model shows (None: the robot alone)
        self._sub: zenoh.Subscriber | None = None
        self._last_t_ns: int | None = None
        self._last_state_s: float | None = None
        self._silence_logged = False
        self.bad_states = 0

    def open(self) -> None:
        if self._renderer is None:
            self._use_world(self._world)
        if self._sub is None:
            self._sub = self.session.declare_subscriber(self.key, zenoh.handlers.RingChannel(1))
            self._last_state_s = time.monotonic()

    def _use_world(self, world: SimWorld | None) -> None:
        """(Re)build the renderer for the world the robot says it is in."""
        model = build_model(self.profile, self.width, self.height, world=world, robot=self.robot)
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        try:
            self._renderer = SimRenderer(model, self.width, self.height)
        except Exception as exc:  # no EGL, no display: say which backend was tried
            gl = os.environ.get("MUJOCO_GL")
            raise SourceError(f"cannot render headless with MUJOCO_GL={gl}: {exc}") from exc
        self._world = world
        if world is not None:
            log.info("rendering %s's head camera in the shared world %s (%s)", self.robot, world.scene, ", ".join(world.robots))

    def _newest_state(self) -> tuple[int, np.ndarray] | None:
        sample = None
        while (s := self._sub.try_recv()) is not None:
            sample = s
        if sample is None:
            return None
        try:
            t_ns, _sim_time, qpos, world = unpack_sim_state(sample.payload.to_bytes())
        except ValueError as exc:
            self._bad(f"undecodable sim state on {self.key}: {exc}")
            return None
        if world != self._world:
            try:
                self._use_world(world)
            except SourceError as exc:
                self._bad(f"sim state on {self.key} names a world this source cannot build: {exc}")
                return None
        nq = self._renderer.model.nq
        if qpos.shape != (nq,):
            self._bad(f"sim state on {self.key} has {qpos.size} qpos values, the model has {nq}")
            return None
        return t_ns, qpos

    def _bad(self, why: str) -> None:
        if self.bad_states == 0:
            log.warning("%s (counting further ones silently)", why)
        self.bad_states += 1

    def _note_silence(self) -> None:
        if not self._silence_logged and time.monotonic() - self._last_state_s > SILENCE_S:
            log.warning("no usable sim state on %s for %g s: is homie-robot --sim running and connected?", self.key, SILENCE_S)
            self._silence_logged = True

    def read(self) -> Frame | None:
        if self._renderer is None or self._sub is None:
            self.open()
        state = self._newest_state()
        if state is None:
            self._note_silence()
            return None
        self._last_state_s = time.monotonic()
        if self._silence_logged:
            log.info("sim state on %s is back", self.key)
            self._silence_logged = False
        t_state_ns, qpos = state
        if self._last_t_ns is not None and t_state_ns <= self._last_t_ns:
            return None
        self._last_t_ns = t_state_ns
        t_capture_ns = time.time_ns()  # the moment the state is sampled; rendering is the "readout"
        return Frame(self._renderer.render(qpos), t_capture_ns, t_source_ns=t_state_ns)

    def close(self) -> None:
        sub, self._sub = self._sub, None
        if sub is not None:
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass  # the session is already closed
        renderer, self._renderer = self._renderer, None
        if renderer is not None:
            renderer.close()
