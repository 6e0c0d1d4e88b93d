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
from homie_policy.recorder.dataset import LATER_COLUMNS, DatasetSpec, LeRobotWriter
from homie_policy.recorder.episodes import SegmentConfig, Segmenter, TaskEpisodes
from homie_policy.recorder.frames import FrameBuilder
from homie_policy.recorder.live import LatestCommands, LatestStates, LatestTask
from homie_policy.recorder.takeover import TakeoverWatch
from homie_common.video import VideoReceiver

log = logging.getLogger("homie.record")
REPORT_EVERY_S = 2.0  # while driving goes unrecorded, say why this often
# Why a tick while driving stored no frame (RecorderStats.skipped), in the words the log uses.
SKIP_REASONS = {
    "no_command": "no fresh command packet from the lease holder",
    "no_image": "no camera frame yet (is homie-video running for this camera?)",
    "stale_image": "the camera's newest frame is too old",
}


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
    skipped: dict[str, int] = field(default_factory=lambda: dict.fromkeys(SKIP_REASONS, 0))  # the same, by reason
    cut_at_gaps: int = 0  # episodes cut where frames were missing (episodes.py)
    dropped_short: int = 0  # episodes shorter than --min-frames, not saved
    unrecorded_stretches: int = 0  # stretches of driving in which not one frame could be stored
    saved_episodes: int = 0
    saved_frames: int = 0
    robot_seen: bool = False  # a fresh state from the robot arrived at least once
    successes: int = 0  # saved episodes a task scene judged successful
    interventions: int = 0  # saved episodes an operator drove after taking the robot from a policy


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
        if self.writer.upgraded:
            log.info("gave %d episodes recorded before them homie's newer columns (%s)", len(self.writer.upgraded),
                     ", ".join(LATER_COLUMNS))
        self.states = LatestStates(session, keys)
        self.commands = LatestCommands(session, keys)
        self.task = LatestTask(session, keys)
        self.task_episodes = TaskEpisodes()
        self.video = VideoReceiver(session, cfg.robot, cfg.camera)
        self.segmenter = Segmenter(cfg.segment, cfg.task, 1.0 / cfg.fps)
        self.stats = RecorderStats()
        self._stretch: dict | None = None  # the driving stretch in progress: its start, ticks, frames, skip reasons
        self.takeovers = TakeoverWatch()  # which episodes are interventions (DAgger rounds)
        self._next_report = 0.0

    def _snapshot(self, now: float) -> tuple[bool, tuple[dict, dict] | None]:
        """(driving, frame or None): what one tick sees."""
        st = self.states.latest()
        if st is None or now - st.t_mono > self.cfg.fresh_s:
            return False, None
        self.stats.robot_seen = True
        state = st.value
        self.frames.check(state)
        self.takeovers.follow(now, state.lease_holder, state.lease_auto, state.mode)
        driving = state.mode in self.cfg.segment.modes and state.lease_holder is not None
        if not driving:
            return False, None
        cmd = self.commands.of(state.lease_holder)
        img = self.video.latest()
        img_age = time.time_ns() - img.t_received_ns if img is not None else None
        why = ("no_command" if cmd is None or now - cmd.t_mono > self.cfg.fresh_s else
               "no_image" if img is None or img.image is None else
               "stale_image" if img_age > self.cfg.frame_fresh_s * 1e9 else None)
        if why is not None:
            self.stats.skipped_stale += 1
            self.stats.skipped[why] += 1
            self._skipped(now, why)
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
            self._follow_stretch(now, driving, frame is not None)
            task = self.task.latest()
            owner = self.task_episodes.before_tick(frame is not None, None if task is None else task.episode)
            episode = self.segmenter.tick(now, driving, frame)
            self._note_segmenter()
            if episode is not None and self._save(episode, owner):
                break
        self._follow_stretch(time.monotonic(), False, False)
        last = self.segmenter.flush()
        self._note_segmenter()
        if last is not None:
            self._save(last, self.task_episodes.current)
        return self.stats

    def _skipped(self, now: float, why: str) -> None:
        if self._stretch is not None:
            self._stretch["why"][why] = self._stretch["why"].get(why, 0) + 1
        if now >= self._next_report:
            self._next_report = now + REPORT_EVERY_S
            log.warning("driving, but not recording: %s (%d ticks skipped so far: %s)", SKIP_REASONS[why],
                        self.stats.skipped_stale, ", ".join(f"{k} {v}" for k, v in self.stats.skipped.items() if v))

    def _follow_stretch(self, now: float, driving: bool, stored: bool) -> None:
        """A stretch of driving that ends with not one frame stored is a demonstration lost: say so."""
        if driving:
            if self._stretch is None:
                self._stretch = {"t0": now, "ticks": 0, "frames": 0, "why": {}}
            self._stretch["ticks"] += 1
            self._stretch["frames"] += stored
            return
        st, self._stretch = self._stretch, None
        if st is not None and st["frames"] == 0:
            self.stats.unrecorded_stretches += 1
            why = max(st["why"], key=st["why"].get) if st["why"] else "no_command"
            log.error("a driven stretch of %.1f s (%d ticks) was NOT recorded: %s", now - st["t0"], st["ticks"],
                      SKIP_REASONS[why])

    def _note_segmenter(self) -> None:
        seg = self.segmenter
        self.stats.cut_at_gaps = seg.cut_at_gaps
        if seg.dropped_short > self.stats.dropped_short:
            self.stats.dropped_short = seg.dropped_short
            log.warning("episode dropped: %d frames, shorter than --min-frames %d", seg.last_dropped, self.cfg.segment.min_frames)

    def _save(self, episode, task_episode: int | None) -> bool:
        """Write it, with the verdict of the task episode its last frame saw; True once the
        asked number of episodes is saved."""
        t0 = time.monotonic()
        task = self.task.of_episode(task_episode)  # a scene's verdict stays latched until its next reset
        if episode.times is not None:
            episode.intervention, episode.policy_clock_s = self.takeovers.claim(float(episode.times[0]), episode.continues)
            self.stats.interventions += episode.intervention
        if task is not None:
            episode.success, episode.seed = task.success, task.seed
            self.stats.successes += task.success
        idx = self.writer.append(episode)
        self.stats.saved_episodes += 1
        self.stats.saved_frames += episode.length
        verdict = "" if episode.success is None else f", seed {episode.seed}: {'success' if episode.success else 'failed'}"
        verdict += ", an intervention (taken over from a policy)" if episode.intervention else ""
        log.info("episode %d saved: %d frames (%.1f s) in %.2f s%s", idx, episode.length, episode.length / self.cfg.fps,
                 time.monotonic() - t0, verdict)
        return self.cfg.episodes is not None and self.stats.saved_episodes >= self.cfg.episodes

    def close(self) -> None:
        self.task.close()
        self.video.close()
        self.commands.close()
        self.states.close()
