"""The recording loop: a snapshot every 1/fps s, cut into episodes, written as they end."""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field

import zenoh

from homie_cli.options import opt
from homie_common.keys import RobotKeys
from homie_common.profiles import RobotProfile
from homie_common.rate import RateLoop
from homie_policy.recorder.dataset import DatasetSpec, LeRobotWriter
from homie_policy.recorder.episodes import SegmentConfig, Segmenter, TaskEpisodes
from homie_policy.recorder.frames import FrameBuilder
from homie_policy.recorder.live import LatestCommands, LatestStates, LatestTask
from homie_common.video import VideoReceiver

log = logging.getLogger("homie.record")


@dataclass(frozen=True)
class RecorderConfig:
    robot: str = field(default="g1a", metadata=opt("robot id", metavar="ID"))
    task: str = field(default="teleoperation", metadata=opt("what the operator is doing, stored per episode"))
    fps: int = field(default=10, metadata=opt("frames per second (the paper's π_auto data rate)", unit="Hz"))
    camera: str = field(default="head", metadata=opt("camera id"))
    size: tuple[int, int] = (640, 480)  # width, height stored; frames of another size are resized (--size)
    video_codec: str = field(default="h264", metadata=opt("episode video codec: h264 or av1"))
    fresh_s: float = 0.25  # state and command older than this: the tick is skipped
    frame_fresh_s: float = 0.5  # and a camera frame older than this
    episodes: int | None = field(default=None, metadata=opt("stop after this many saved episodes", metavar="N"))
    segment: SegmentConfig = SegmentConfig()

    def video_key(self) -> str:
        return f"observation.images.{self.camera}"


@dataclass
class RecorderStats:
    ticks: int = 0
    frames: int = 0
    skipped_stale: int = 0  # driving, but state, command or image was missing or old
    cut_at_gaps: int = 0  # episodes cut where frames were missing (episodes.py)
    saved_episodes: int = 0
    saved_frames: int = 0
    robot_seen: bool = False  # a fresh state from the robot arrived at least once
    successes: int = 0  # saved episodes a task scene judged successful


class Recorder:
    def __init__(self, cfg: RecorderConfig, profile: RobotProfile, session: zenoh.Session, root) -> None:
        self.cfg, self.profile = cfg, profile
        keys = RobotKeys(cfg.robot)
        self.frames = FrameBuilder(profile)
        w, h = cfg.size
        spec = DatasetSpec(cfg.fps, profile.name, self.frames.vectors(), {cfg.video_key(): (h, w)}, cfg.video_codec)
        self.writer = LeRobotWriter(root, spec)
        if self.writer.removed_orphans:
            log.warning("removed %d files of an episode that was being written when the recorder stopped: %s",
                        len(self.writer.removed_orphans), ", ".join(self.writer.removed_orphans))
        self.states = LatestStates(session, keys)
        self.commands = LatestCommands(session, keys)
        self.task = LatestTask(session, keys)
        self.task_episodes = TaskEpisodes()
        self.video = VideoReceiver(session, cfg.robot, cfg.camera)
        self.segmenter = Segmenter(cfg.segment, cfg.task, 1.0 / cfg.fps)
        self.stats = RecorderStats()

    def _snapshot(self, now: float) -> tuple[bool, tuple[dict, dict] | None]:
        """(driving, frame or None): what one tick sees."""
        st = self.states.latest()
        if st is None or now - st.t_mono > self.cfg.fresh_s:
            return False, None
        self.stats.robot_seen = True
        state = st.value
        self.frames.check(state)
        driving = state.mode in self.cfg.segment.modes and state.lease_holder is not None
        if not driving:
            return False, None
        cmd = self.commands.of(state.lease_holder)
        img = self.video.latest()
        img_age = time.time_ns() - img.t_received_ns if img is not None else None
        if cmd is None or now - cmd.t_mono > self.cfg.fresh_s or img is None or img.image is None \
                or img_age > self.cfg.frame_fresh_s * 1e9:
            self.stats.skipped_stale += 1
            return True, None
        # The JPEG as sent (the receiver decoded it once, so it is known good); the writer
        # decodes and resizes it when the episode is written.
        return True, (self.frames.build(state, cmd.value), {self.cfg.video_key(): bytes(img.jpeg)})

    def run(self, stop: threading.Event, duration_s: float | None = None) -> RecorderStats:
        loop = RateLoop(self.cfg.fps, stop=stop)
        t_end = None if duration_s is None else time.monotonic() + duration_s
        while loop.wait():
            now = time.monotonic()
            if t_end is not None and now >= t_end:
                break
            driving, frame = self._snapshot(now)
            self.stats.ticks += 1
            self.stats.frames += frame is not None
            task = self.task.latest()
            owner = self.task_episodes.before_tick(frame is not None, None if task is None else task.episode)
            episode = self.segmenter.tick(now, driving, frame)
            self.stats.cut_at_gaps = self.segmenter.cut_at_gaps
            if episode is not None and self._save(episode, owner):
                break
        last = self.segmenter.flush()
        if last is not None:
            self._save(last, self.task_episodes.current)
        return self.stats

    def _save(self, episode, task_episode: int | None) -> bool:
        """Write it, with the verdict of the task episode its last frame saw; True once the
        asked number of episodes is saved."""
        t0 = time.monotonic()
        task = self.task.of_episode(task_episode)  # a scene's verdict stays latched until its next reset
        if task is not None:
            episode.success, episode.seed = task.success, task.seed
            self.stats.successes += task.success
        idx = self.writer.append(episode)
        self.stats.saved_episodes += 1
        self.stats.saved_frames += episode.length
        verdict = "" if episode.success is None else f", seed {episode.seed}: {'success' if episode.success else 'failed'}"
        log.info("episode %d saved: %d frames (%.1f s) in %.2f s%s", idx, episode.length, episode.length / self.cfg.fps,
                 time.monotonic() - t0, verdict)
        return self.cfg.episodes is not None and self.stats.saved_episodes >= self.cfg.episodes

    def close(self) -> None:
        self.task.close()
        self.video.close()
        self.commands.close()
        self.states.close()
