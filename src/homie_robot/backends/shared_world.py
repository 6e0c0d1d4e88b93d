"""Several simulated robots in one MuJoCo world, each behind its own backend.

Each robot service keeps its own control loop and sees only a `WorldRobotView`: the same
seam as a robot alone (`RobotBackend`), so the controller, the supervisor and the lease
cannot tell. The physics is one model and one data: an apple handed from one robot to
the other really touches both, and the robots can bump into each other.

Stepping: every view calls `step` once per control period, from its own thread; the
world advances when all of them have (a barrier), so each robot's reading after `step` is
the state after the same physics interval. If one robot stops stepping, the others do
not wait forever: after `stall_timeout_s` their `step` raises, which stops their service.
"""

from __future__ import annotations

import threading

import mujoco
import numpy as np

from homie_common.profiles import RobotProfile
from homie_common.state import SimTask, SimWorld
from homie_sim.scene import SceneConfig, build_spec, prefix
from homie_sim.tasks import Judge, TaskSpec, layout, place_props
from homie_robot.backends import BackendReading
from homie_robot.backends.mujoco_sim import HarnessConfig, RobotBinding, SubstepHook, advance, set_physics_rate, substeps


class WorldClosed(RuntimeError):
    """The shared world was closed while a robot was stepping it (shutdown)."""


class SharedWorld:
    def __init__(self, profile: RobotProfile, scene: SceneConfig, robots: list[str], *, harness: bool = True,
                 harness_cfg: HarnessConfig | None = None, stall_timeout_s: float = 2.0,
                 task: TaskSpec | None = None, seed: int = 0, physics_hz: float | None = None) -> None:
        """`task`: a task scene (its scene is `scene`), laid out by `seed` and judged every period;
        `physics_hz`: physics steps per second (None: the model's own timestep)."""
        if task is not None and (task.scene is not scene or len(robots) != 1):
            raise ValueError(f"task {task.name!r} runs in its own scene with one robot")
        self.profile, self.scene, self.robots = profile, scene, list(robots)
        self.task = task
        self.judge = Judge(task, robots[0], profile.pelvis_body, tuple(profile.foot_bodies)) if task else None
        self.seed, self.episode = seed, 0
        self.status = None
        self.model = build_spec(profile, scene, self.robots).compile()
        set_physics_rate(self.model, physics_hz)
        self.data = mujoco.MjData(self.model)
        self.bindings = {r: RobotBinding(self.model, profile, prefix(r), p) for r, p in zip(self.robots, scene.placements)}
        self.harness = harness
        self.harness_cfg = harness_cfg or HarnessConfig()
        self.stall_timeout_s = stall_timeout_s
        self._lock = threading.Lock()  # targets and readings never interleave with a physics step
        self._barrier = threading.Barrier(len(self.robots), action=self._advance)
        self._dt = 0.0
        self._hooks: dict[str, SubstepHook | None] = {}  # each robot's, for the period being stepped
        self.closed = False
        self.advances = 0
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Everyone back at their placement; a task scene's props laid out for `seed` (None: the next one)."""
        with self._lock:
            mujoco.mj_resetData(self.model, self.data)
            for b in self.bindings.values():
                b.place(self.data)
                b.set_targets(self.model, self.data, self.profile.default_pose, self.profile.kp, self.profile.kd)
            if self.task is not None:
                if self.advances or self.episode:  # not the first layout: a new episode
                    self.seed, self.episode = (self.seed + 1 if seed is None else seed), self.episode + 1
                place_props(self.model, self.data, layout(self.task, self.seed))
            mujoco.mj_forward(self.model, self.data)
            if self.judge is not None:
                self.judge.reset(self.model, self.data)
                self.status = self.judge.update(self.model, self.data)

    def task_status(self) -> SimTask | None:
        with self._lock:
            s = self.status
            if s is None:
                return None
            return SimTask(self.task.name, self.seed, self.episode, s.success, s.holding_s, s.detail)

    def view(self, robot: str) -> WorldRobotView:
        if robot not in self.bindings:
            raise ValueError(f"robot {robot!r} is not in this world (it holds {', '.join(self.robots)})")
        return WorldRobotView(self, robot)

    def _advance(self) -> None:
        """Run by the last robot to arrive: one control period of physics for everyone."""
        with self._lock:
            advance(self.model, self.data, list(self.bindings.values()), self._dt, self.harness_cfg, self.harness,
                    [self._hooks.get(r) for r in self.bindings])
            if self.judge is not None:
                self.status = self.judge.update(self.model, self.data)
        self.advances += 1

    def step_all(self, dt: float) -> None:
        """One period for everyone from a single thread (tools and tests that drive every robot)."""
        self._dt = dt
        self._advance()

    def step(self, dt: float, robot: str | None = None, between: SubstepHook | None = None) -> None:
        """One robot's step: waits for the others, then the physics has advanced one period.
        `between` runs in whichever robot's thread advances the world, while this one waits."""
        self._dt = dt
        if robot is not None:
            self._hooks[robot] = between
        try:
            self._barrier.wait(timeout=self.stall_timeout_s)
        except threading.BrokenBarrierError:
            if self.closed:
                raise WorldClosed("the shared world was closed") from None
            raise RuntimeError(
                f"shared world {self.scene.name!r}: not every robot stepped within {self.stall_timeout_s:g} s "
                f"(robots: {', '.join(self.robots)})"
            ) from None

    def stand_up(self, robot: str, lift_s: float) -> None:
        """One robot back on its feet (see `RobotBinding.stand_up`); the props stay where they are."""
        with self._lock:
            self.bindings[robot].stand_up(self.data, int(round(lift_s / self.model.opt.timestep)),
                                          "placement" if self.harness else "here")
            mujoco.mj_forward(self.model, self.data)

    def set_targets(self, robot: str, q: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> None:
        with self._lock:
            self.bindings[robot].set_targets(self.model, self.data, q, kp, kd)

    def read(self, robot: str) -> BackendReading:
        with self._lock:
            return self.bindings[robot].read(self.data)

    def qpos(self) -> np.ndarray:
        with self._lock:
            return self.data.qpos.copy()

    def touching(self, body: str) -> set[str]:
        """Names of the bodies `body` is in contact with now ("world" for the floor)."""
        with self._lock:
            me = self.model.body(body).id
            out = set()
            for c in self.data.contact[: self.data.ncon]:
                a, b = self.model.geom_bodyid[c.geom1], self.model.geom_bodyid[c.geom2]
                if me in (a, b):
                    out.add(self.model.body(b if a == me else a).name)
            return out

    def close(self) -> None:
        """Releases every robot waiting in `step` (each gets WorldClosed)."""
        self.closed = True
        self._barrier.abort()


class WorldRobotView:
    """One robot of a `SharedWorld`, as a `RobotBackend`."""

    def __init__(self, world: SharedWorld, robot: str) -> None:
        self.world, self.robot = world, robot
        self.profile = world.profile
        self.sim_world = SimWorld(world.scene.name, tuple(world.robots))  # published with the qpos

    def set_targets(self, q_target: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> None:
        self.world.set_targets(self.robot, q_target, kp, kd)

    def substeps(self, dt: float) -> int:
        return substeps(self.world.model, dt)

    def step(self, dt: float, between: SubstepHook | None = None) -> None:
        self.world.step(dt, self.robot, between)

    def stand_up(self, lift_s: float) -> None:
        self.world.stand_up(self.robot, lift_s)

    def read(self) -> BackendReading:
        return self.world.read(self.robot)

    def qpos(self) -> np.ndarray:
        """The whole world's qpos: the video service renders every robot and prop from it."""
        return self.world.qpos()

    def task_status(self) -> SimTask | None:
        return self.world.task_status()

    def reset_episode(self, seed: int | None) -> SimTask:
        """A task scene's next episode (the robot service asks, for the lease holder)."""
        if self.world.task is None:
            raise ValueError(f"scene {self.world.scene.name!r} has no task to reset")
        self.world.reset(seed)
        return self.world.task_status()

    def close(self) -> None:
        self.world.close()
