"""`--input expert TASK`: the task scenes' scripted demonstrator, as a cockpit input.

The demonstrator (`homie_sim.expert`) needs the true scene: it reads the robot's sim state
(`homie/<robot>/sim/state`, the world's qpos and the task episode), so this input is
attached to the cockpit's Zenoh session once it is open. It plays one episode, the one
the scene is in when the cockpit starts driving (`--reset-scene SEED` starts a fresh one),
with the variation drawn from that episode's seed, and ends when its phases are over (or,
where the scene's success condition is holding short of its time then, once the scene has
judged it, `VERDICT_WAIT_S` at most): the cockpit then releases the lease, the recorder
closes the episode, and a collector (`homie-policy collect`) starts the next cockpit.

`--input expert TASK:takeover` is the expert as the operator of a DAgger round: it takes the
robot over from whoever drives it (a policy that went astray), so it plans from what the
robot applies now (its arm targets and C_t, from the robot's state), not from the rest pose,
skips the settling at the start, and finishes the task from wherever the robot and the can
are. What it drives from there is recorded as an intervention.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np
import zenoh

from homie_common.keys import RobotKeys
from homie_common.profiles import RobotProfile
from homie_common.state import RobotState, SimTask, unpack_sim_state, unpack_sim_task
from homie_drive.frame import InputError, TeleopFrame

log = logging.getLogger("homie.cockpit")
WAIT_FOR_SCENE_S = 10.0
# The plan is over while the scene's success condition holds but has not held long enough
# yet (its clock is the simulator's, and a simulator behind real time is behind the plan's):
# the expert goes on holding its last pose this long at most, so the verdict comes while
# the episode is still recorded.
VERDICT_WAIT_S = 5.0


class ExpertInput:
    name = "expert"

    def __init__(self, task: str, profile: RobotProfile) -> None:
        from homie_sim.tasks import get_task

        task, sep, mode = task.partition(":")
        if sep and mode != "takeover":
            raise InputError(f"--input expert {task}:{mode}: the only mode is 'takeover'")
        try:
            self.task = get_task(task)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        self.profile = profile
        self.takeover = bool(sep)
        self._lock = threading.Lock()
        self._latest: tuple[float, np.ndarray, SimTask | None] | None = None
        self._robot_state: RobotState | None = None  # read for a takeover: what the robot applies now
        self._sub = None
        self._state_sub = None
        self._model = None  # the scene's model, compiled when attached
        self.plan = None
        self.episode: SimTask | None = None
        self._frame: TeleopFrame | None = None  # the plan's newest frame, from its thread
        self._done = False
        self._asked_t = 0.0  # the episode time the sender asked for last
        self._plan_over_t: float | None = None  # the episode time the plan ended at (VERDICT_WAIT_S)
        self._worker: threading.Thread | None = None
        self._stop = threading.Event()

    def attach(self, session: zenoh.Session, robot: str) -> None:
        """Listen to the robot's sim state (the cockpit calls this once its session is open, and
        again with the new one after a half-open move: the old subscriptions are dropped)."""
        from homie_sim.scene import build_spec
        from homie_sim.tasks import ROBOT

        # compiled now, before the cockpit takes the lease: it takes a second or two, and a
        # holder that sends nothing for one loses the lease again
        if self._model is None:
            self._model = build_spec(self.profile, self.task.scene, [ROBOT]).compile()
        old = (self._sub, self._state_sub)
        self._sub = session.declare_subscriber(RobotKeys(robot).sim_state, self._on_sim)
        if self.takeover:
            self._state_sub = session.declare_subscriber(RobotKeys(robot).state, self._on_state)
        for sub in old:
            if sub is not None:
                sub.undeclare()

    def _on_state(self, sample: zenoh.Sample) -> None:
        try:
            state = RobotState.from_bytes(sample.payload.to_bytes())
        except (ValueError, KeyError, TypeError):
            return
        with self._lock:
            self._robot_state = state

    def _on_sim(self, sample: zenoh.Sample) -> None:
        raw = sample.payload.to_bytes()
        try:
            qpos, task = unpack_sim_state(raw)[2], unpack_sim_task(raw)
        except ValueError:
            return
        with self._lock:
            self._latest = (time.monotonic(), qpos, task)

    def qpos(self) -> np.ndarray | None:
        with self._lock:
            return None if self._latest is None else self._latest[1]

    def start(self) -> None:
        """Plan the episode from the first sim state after now (after any reset the cockpit made)."""
        from homie_sim.expert import ExpertPlan, Variation

        if self._sub is None:
            raise InputError("the expert input needs the cockpit's session (attach) before it starts")
        t0, deadline = time.monotonic(), time.monotonic() + WAIT_FOR_SCENE_S
        while True:
            with self._lock:
                latest = self._latest
            if latest is not None and latest[0] > t0:
                break
            if time.monotonic() > deadline:
                raise InputError(f"no sim state from the robot within {WAIT_FOR_SCENE_S:g} s: is it "
                                 f"`homie-robot --sim --scene {self.task.name}`?")
            time.sleep(0.01)
        _, _, task = latest
        if task is None or task.name != self.task.name:
            raise InputError(f"the robot runs {'no task' if task is None else 'task ' + task.name}, not {self.task.name}")
        self.episode = task
        variation = Variation.draw(np.random.default_rng([task.seed, 0xE4]))
        self.plan = ExpertPlan(self.task, self.profile, self.qpos, variation, model=self._model,
                               takeover=self._applied() if self.takeover else None)
        log.info("expert: %s episode %d, seed %d, %.1f s%s (%s)", task.name, task.episode, task.seed,
                 self.plan.duration, ", taking over" if self.takeover else "", variation)

    def _applied(self) -> TeleopFrame:
        """The robot's arm and waist targets and C_t as its state says it applies them now."""
        deadline = time.monotonic() + WAIT_FOR_SCENE_S
        while True:
            with self._lock:
                st = self._robot_state
            if st is not None and len(st.q_target) == len(self.profile.joint_names):
                q = np.asarray(st.q_target, dtype=float)
                return TeleopFrame(arms=q[self.profile.arm_idx], loco=np.asarray(st.loco, dtype=float),
                                   waist_yaw=float(q[self.profile.waist_yaw_idx]))
            if time.monotonic() > deadline:
                raise InputError(f"no robot state within {WAIT_FOR_SCENE_S:g} s to take over from")
            time.sleep(0.01)

    def read(self, t: float) -> TeleopFrame | None:
        """The newest planned frame. The plan is followed on a thread of its own: a phase that
        starts with inverse kinematics can take longer than the robot's 100 ms watchdog on a
        busy machine, and meanwhile the cockpit goes on sending the pose it has."""
        if self.plan is None:
            return None
        with self._lock:
            self._asked_t = max(t, 0.0)
            frame, done = self._frame, self._done
        if self._worker is None:  # the first frame is planned here, before anything was sent
            frame = self._follow(self._asked_t)
            self._worker = threading.Thread(target=self._run, name="expert", daemon=True)
            self._worker.start()
            return frame
        return None if done else frame

    def _follow(self, t: float) -> TeleopFrame | None:
        frame = self.plan.read(t)
        if frame is None and not self.plan.failed:
            frame = self._await_verdict(t)
        with self._lock:
            self._frame, self._done = frame, frame is None
        if frame is None and self.plan.failed:
            log.warning("expert: gave the episode up: %s", self.plan.failed)
        return frame

    def _await_verdict(self, t: float) -> TeleopFrame | None:
        """The last frame again while the success condition holds short of its time, else None."""
        with self._lock:
            task, last = (None if self._latest is None else self._latest[2]), self._frame
        if last is None or task is None or task.success or task.holding_s <= 0:
            return None
        if self._plan_over_t is None:
            self._plan_over_t = t
            log.info("expert: plan over, the scene's success condition held %.1f s: holding until it "
                     "judges (%g s at most)", task.holding_s, VERDICT_WAIT_S)
        return last if t - self._plan_over_t < VERDICT_WAIT_S else None

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                t, done = self._asked_t, self._done
            if done:
                return
            self._follow(t)
            self._stop.wait(0.002)

    def close(self) -> None:
        self._stop.set()
        if self._worker is not None:
            self._worker.join(5.0)
        for sub in (self._sub, self._state_sub):
            if sub is not None:
                sub.undeclare()
        self._sub = self._state_sub = None
