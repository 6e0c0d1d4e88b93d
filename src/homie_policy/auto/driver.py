"""π_auto behind the cockpit's input seam: the cockpit's sender, lease (as SOURCE_AUTO)
and status do the rest, so a policy drives exactly as an operator does and an operator
can always take the robot back.

An inference thread runs at the dataset's rate (10 Hz): the newest state and camera frame
in, a chunk of actions out (the next second). The sender asks for a frame at its own rate
and gets, for that instant, the average of what every chunk still covering it predicted,
each read between its two nearest steps, the older chunks weighted more (ACT's temporal
ensembling: weight exp(k i) for the i-th newest, k = 0.1): a chunk alone jumps where the next one
starts, and a jump in the height command makes π_loco step. No fresh state or image: no
groups valid, and the robot holds. A clocked checkpoint (`time_input`, model.py) also reads
the seconds since the robot began to follow the policy, counted as a recording counts them.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque

import cv2
import numpy as np
import torch
import zenoh

from homie_drive.frame import TeleopFrame
from homie_common.keys import RobotKeys
from homie_common.profiles import RobotProfile
from homie_common.rate import RateLoop
from homie_policy.auto.lerobot_policy import is_lerobot_checkpoint, load_lerobot
from homie_policy.auto.train import load_policy
from homie_policy.recorder.frames import FrameBuilder
from homie_policy.recorder.live import LatestStates
from homie_common.video import VideoReceiver

log = logging.getLogger("homie.policy")
FRESH_S = 0.5
ENSEMBLE_K = 0.1  # per chunk of age: how much more an older chunk's say weighs
FOLLOWING = ("auto", "teleop")  # the robot's modes in which it follows its lease holder's packets


def ensemble(chunks: list[tuple[float, np.ndarray]], now: float, fps: float, k: float) -> np.ndarray:
    """The action for `now` from chunks [(t0, [chunk, A])], oldest first: each read linearly
    between its steps, the ones covering `now` averaged with weights exp(k * age rank)."""
    values, weights = [], []
    for rank, (t0, actions) in enumerate(reversed(chunks)):  # rank 0: the newest
        x = (now - t0) * fps
        if x > len(actions) - 1 and rank > 0:
            continue  # this chunk no longer covers `now`
        x = min(max(x, 0.0), len(actions) - 1)
        i = min(int(x), len(actions) - 2) if len(actions) > 1 else 0
        f = x - i if len(actions) > 1 else 0.0
        values.append(actions[i] * (1 - f) + actions[min(i + 1, len(actions) - 1)] * f)
        weights.append(np.exp(k * rank))
    w = np.asarray(weights) / np.sum(weights)
    return np.tensordot(w, np.asarray(values), axes=1)


class PolicyInput:
    name = "pi_auto"

    def __init__(self, checkpoint, session: zenoh.Session, robot: str, profile: RobotProfile,
                 device: str = "cpu", threads: int | None = 1, ensemble_k: float = ENSEMBLE_K) -> None:
        self.ensemble_k = ensemble_k
        if device == "cpu" and threads:
            torch.set_num_threads(threads)  # two threads on a busy 2-core machine ran 10x slower here
        if is_lerobot_checkpoint(checkpoint):  # LeRobot's own (ACT, Diffusion, ...), trained on a homie dataset
            self.model, meta = load_lerobot(checkpoint, device)
        else:
            self.model, meta = load_policy(checkpoint, device)
        self.device = device
        self.fps = int(meta["fps"])
        self.frames = FrameBuilder(profile)
        if meta["state_names"] != self.frames.state_names or meta["action_names"] != self.frames.action_names:
            raise ValueError("the checkpoint was trained on another joint layout than this robot profile's")
        self.camera = meta["camera_key"].rsplit(".", 1)[-1]
        self.size = (self.model.cfg.width, self.model.cfg.height)
        self.profile = profile
        self.states: LatestStates | None = None
        self.video: VideoReceiver | None = None
        self.attach(session, robot)
        self._chunks: deque[tuple[float, np.ndarray]] = deque(maxlen=max(1, self.model.cfg.chunk))
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pi_auto", daemon=True)
        self.inferences = 0
        self.infer_ms: list[float] = []
        self.image_age_ms: list[float] = []  # how old each inference's camera frame was (capture to inference)
        self.loop: RateLoop | None = None  # the inference loop, on an absolute 10 Hz schedule (its overruns)
        self.clocked = bool(getattr(self.model.cfg, "time_input", False))
        # The policy's clock (a clocked checkpoint's input) starts when the robot first follows
        # it, as a recorded episode starts when the robot follows its operator; 0 until then.
        self.t_begin: float | None = None

    def attach(self, session: zenoh.Session, robot: str) -> None:
        """The state and the camera from `session`: the one given, then the driver's new one after
        a half-open move (the old receivers closed), or the policy would see nothing fresh and hold."""
        old = (self.states, self.video)
        self.states, self.video = LatestStates(session, RobotKeys(robot)), VideoReceiver(session, robot, self.camera)
        for receiver in old:
            if receiver is not None:
                receiver.close()

    def start(self) -> None:
        self._thread.start()

    def _observe(self) -> tuple[np.ndarray, np.ndarray, str, int] | None:
        st, img = self.states.latest(), self.video.latest()
        now = time.monotonic()
        if st is None or now - st.t_mono > FRESH_S or img is None or img.image is None \
                or time.time_ns() - img.t_received_ns > FRESH_S * 1e9:
            return None
        q = np.asarray(st.value.q, dtype=np.float32)
        rgb = cv2.cvtColor(cv2.resize(img.image, self.size, interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB)
        return rgb, q[self.frames.upper], st.value.mode, img.t_capture_ns

    def _run(self) -> None:
        loop = self.loop = RateLoop(self.fps, self._stop)
        while loop.wait():
            obs = self._observe()
            if obs is None:
                with self._lock:
                    self._chunks.clear()
                continue
            t0 = time.monotonic()
            rgb, state, mode, captured_ns = obs
            self.image_age_ms.append((time.time_ns() - captured_ns) / 1e6)
            if self.t_begin is None and mode in FOLLOWING:
                self.t_begin = t0
            args = [torch.from_numpy(rgb[None]).to(self.device), torch.from_numpy(state[None]).to(self.device)]
            if self.clocked:
                args.append(torch.tensor([0.0 if self.t_begin is None else t0 - self.t_begin], device=self.device))
            chunk = self.model.act(*args)[0].cpu().numpy()
            with self._lock:
                self._chunks.append((t0, chunk))
            self.inferences += 1
            self.infer_ms.append((time.monotonic() - t0) * 1e3)

    def read(self, t: float) -> TeleopFrame:
        with self._lock:
            chunks = list(self._chunks)
        now = time.monotonic()
        if not chunks or now - chunks[-1][0] > FRESH_S:
            return TeleopFrame()  # nothing valid: the robot holds
        a = ensemble(chunks, now, self.fps, self.ensemble_k)
        n_arm, n_hand = len(self.profile.arm_idx), len(self.profile.hand_idx)
        return TeleopFrame(
            arms=a[:n_arm].astype(float), hands=a[n_arm:n_arm + n_hand].astype(float),
            waist_yaw=float(a[n_arm + n_hand]), loco=a[n_arm + n_hand + 1:].astype(float),
            t_sample_ns=time.time_ns() - int((now - chunks[-1][0]) * 1e9),
        )

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self.video.close()
        self.states.close()
        if self.infer_ms:
            log.info("π_auto: %d inferences, p50 %.1f ms, p99 %.1f ms, %d loop overruns; camera frame %.0f ms old "
                     "at inference (p50, p99 %.0f)", self.inferences, float(np.median(self.infer_ms)),
                     float(np.percentile(self.infer_ms, 99)), self.overruns, float(np.median(self.image_age_ms)),
                     float(np.percentile(self.image_age_ms, 99)))

    @property
    def overruns(self) -> int:
        return 0 if self.loop is None else self.loop.stats.overruns
