"""The G1 head camera (or a view of the robot from outside), rendered from the simulator
state the robot publishes.

`homie-robot --sim` publishes its full qpos on `homie/<robot>/sim/state` at 50 Hz; this
source keeps only the newest message (RingChannel(1)) and renders it with MuJoCo from a
camera added where the G1's head camera sits. It renders only when a state newer than
the last frame has arrived, so a robot that stops publishing stops the video instead of
repeating a stale image under fresh timestamps.

`--source sim:outside` renders a camera beside the robot that follows it instead (publish
it as `--camera outside`: the operator page shows it beside the FPV). The renderer itself
(`homie_sim.render`) is shared with `homie-robot rehearse`.
"""

from __future__ import annotations

import logging
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: choose the headless backend

import numpy as np  # noqa: E402
import zenoh  # noqa: E402

from homie_common.keys import RobotKeys  # noqa: E402
from homie_common.profiles import load_profile  # noqa: E402
from homie_common.state import SimWorld, unpack_sim_state  # noqa: E402
from homie_sim.render import OutsideView, RenderError, SimRenderer, build_model  # noqa: E402
from homie_sim.scene import prefix  # noqa: E402
from homie_video.sources.base import Frame, SourceError  # noqa: E402

log = logging.getLogger("homie.video")
SILENCE_S = 3.0  # no usable sim state this long: say so once
VIEWS = ("head", "outside")


class SimCameraSource:
    name = "sim"
    continuous = False  # renders on demand from the newest state: nothing goes stale unread

    def __init__(self, session: zenoh.Session, robot: str, width: int, height: int, profile: str = "g1",
                 view: str = "head") -> None:
        if view not in VIEWS:
            raise SourceError(f"--source sim:{view}: no such view (sim, sim:head or sim:outside)")
        self.view = view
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
        try:
            model = build_model(self.profile, self.width, self.height, world=world, robot=self.robot)
        except RenderError as exc:
            raise SourceError(str(exc)) from None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        outside = None
        if self.view == "outside":
            outside = OutsideView((prefix(self.robot) if world is not None else "") + self.profile.pelvis_body)
        try:
            self._renderer = SimRenderer(model, self.width, self.height, outside)
        except Exception as exc:  # no EGL, no display: say which backend was tried
            gl = os.environ.get("MUJOCO_GL")
            raise SourceError(f"cannot render headless with MUJOCO_GL={gl}: {exc}") from exc
        self._world = world
        if world is not None:
            log.info("rendering %s's %s view in the shared world %s (%s)", self.robot, self.view, world.scene,
                     ", ".join(world.robots))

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
