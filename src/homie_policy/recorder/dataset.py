"""A LeRobotDataset v3.0 folder, written one finished episode at a time, crash-safe.

Layout (the paths LeRobot's `info.json` templates name):

    meta/info.json, meta/stats.json, meta/tasks.parquet
    meta/episodes/chunk-CCC/file-FFF.parquet   one row per episode
    data/chunk-CCC/file-FFF.parquet            the frames
    videos/<key>/chunk-CCC/file-FFF.mp4        one video per camera (H.264 or AV1, videofile.py)

v3 allows many episodes per file; homie writes one file per episode (file index =
episode index within its chunk), so an episode is never rewritten once it is finished.
Every file is written under a temporary name and renamed into place; the episode's
metadata row is renamed last, and `info.json`, `stats.json` and `tasks.parquet` are then
rebuilt from the episode rows. The episode rows are the truth: on opening, data or video
files without a row (a crash between two renames) are deleted, and the summary files are
rebuilt, so a crash loses at most the episode being written and never corrupts another.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import av
import cv2
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from homie_policy.recorder import videofile

CODEBASE_VERSION = "v3.0"
CHUNK_SIZE = 1000
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
# Episode columns added after the first recordings, with what an older episode gets when its folder is extended
LATER_COLUMNS = {"homie/intervention": 0, "homie/policy_clock_s": -1.0, "homie/drive_clock_s": 0.0}
INDEX_FEATURES = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}


class DatasetError(RuntimeError):
    """The folder is not a dataset this writer can extend; the message says why."""


@dataclass(frozen=True)
class DatasetSpec:
    """What every frame holds: named float vectors and camera images of one size."""

    fps: int
    robot_type: str
    vectors: dict[str, list[str]]  # feature key -> component names
    cameras: dict[str, tuple[int, int]]  # video key -> (height, width)
    video_codec: str = "h264"  # a key of videofile.CODECS

    def features(self) -> dict:
        out: dict = {}
        for key, names in self.vectors.items():
            out[key] = {"dtype": "float32", "shape": [len(names)], "names": list(names)}
        for key, (h, w) in self.cameras.items():
            out[key] = {
                "dtype": "video", "shape": [h, w, 3], "names": ["height", "width", "channels"],
                "info": {"video.height": h, "video.width": w, "video.codec": videofile.codec(self.video_codec).name,
                         "video.pix_fmt": "yuv420p", "video.is_depth_map": False, "video.fps": self.fps,
                         "video.channels": 3, "has_audio": False},
            }
        return {**out, **INDEX_FEATURES}


Image = np.ndarray | bytes  # a BGR array, or the JPEG the camera sent (decoded only when written)


@dataclass
class Episode:
    """One finished episode, in memory: vectors [T, n] per key, images per camera.

    A recorder keeps the cameras' JPEG bytes (about 50 KB a frame) rather than decoded
    frames (900 KB at 640x480): a five-minute episode is then 150 MB, not 2.7 GB.
    """

    task: str
    vectors: dict[str, np.ndarray]
    images: dict[str, list[Image]]
    times: np.ndarray | None = None  # [T] when each frame was taken (monotonic s), where known
    success: bool | None = None  # a task scene's verdict when the episode ended (None: no task)
    seed: int | None = None  # the task scene's layout
    intervention: bool = False  # an operator took the robot over from a policy to record it (DAgger rounds)
    # For an intervention: how long the robot had followed the policy when this episode's first frame
    # was taken, so a clocked policy (model.py) trains on the clock it will read at that moment.
    policy_clock_s: float | None = None
    # How long after the first frame of its drive this episode's first came: 0 for an episode that
    # starts a drive, more for a piece of one cut at a gap or at max_frames (episodes.py).
    drive_clock_s: float = 0.0

    @property
    def length(self) -> int:
        return len(next(iter(self.vectors.values())))

    @property
    def continues(self) -> bool:
        """It goes on from the previous episode of the same drive (and keeps its intervention flag)."""
        return self.drive_clock_s > 0


def _atomic_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _locate(episode_index: int) -> dict:
    return {"chunk_index": episode_index // CHUNK_SIZE, "file_index": episode_index % CHUNK_SIZE}


def _stats(values: np.ndarray) -> dict:
    """min / max / mean / std / count per component, and the quantiles LeRobot normalizes with."""
    v = values.astype(np.float64)
    q = np.percentile(v, [1, 10, 50, 90, 99], axis=0)
    out = {"min": v.min(0), "max": v.max(0), "mean": v.mean(0), "std": v.std(0), "count": np.array([len(v)])}
    out.update({f"q{p:02d}": q[i] for i, p in enumerate((1, 10, 50, 90, 99))})
    return out


def _pixels(image: Image, size: tuple[int, int]) -> np.ndarray:
    """A BGR frame of `size` (height, width) from an array or JPEG bytes."""
    if isinstance(image, (bytes, bytearray, memoryview)):
        decoded = cv2.imdecode(np.frombuffer(image, np.uint8), cv2.IMREAD_COLOR)
        if decoded is None:
            raise ValueError("a recorded JPEG does not decode")
        image = decoded
    h, w = size
    if image.shape[:2] != (h, w):
        image = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
    return image


def _image_stats(sampled: list[np.ndarray], count: int) -> dict:
    """Per-channel (RGB, 0..1) statistics from a subsample of an episode's `count` frames,
    shaped [3, 1, 1] as LeRobot keeps them."""
    pix = np.stack([f[::8, ::8, ::-1] for f in sampled]).reshape(-1, 3) / 255.0
    s = _stats(pix)
    return {k: (v.reshape(3, 1, 1) if k != "count" else np.array([count])) for k, v in s.items()}


def _merge_stats(parts: list[dict]) -> dict:
    """Dataset statistics from per-episode ones: exact min, max, mean and std; count-weighted
    quantiles (an approximation, as LeRobot's own aggregation is)."""
    n = np.array([float(np.asarray(p["count"]).ravel()[0]) for p in parts])
    w = (n / n.sum()).reshape(-1, *([1] * np.asarray(parts[0]["mean"]).ndim))
    mean = (np.stack([p["mean"] for p in parts]) * w).sum(0)
    var = (np.stack([np.asarray(p["std"]) ** 2 + (np.asarray(p["mean"]) - mean) ** 2 for p in parts]) * w).sum(0)
    out = {"min": np.min([p["min"] for p in parts], axis=0), "max": np.max([p["max"] for p in parts], axis=0),
           "mean": mean, "std": np.sqrt(var), "count": np.array([int(n.sum())])}
    for k in parts[0]:
        if k.startswith("q"):
            out[k] = (np.stack([p[k] for p in parts]) * w).sum(0)
    return out



def episode_rows(root: Path) -> list[dict]:
    """Every row of meta/episodes (index, length, the homie/ columns: success, seed,
    intervention, ...), by episode index."""
    rows = []
    for path in sorted((Path(root) / "meta" / "episodes").glob("chunk-*/file-*.parquet")):
        rows.extend(pq.read_table(path).to_pylist())
    return sorted(rows, key=lambda r: r["episode_index"])

class LeRobotWriter:
    """Opens (or creates) a dataset folder and appends finished episodes to it."""

    def __init__(self, root: Path, spec: DatasetSpec) -> None:
        self.root, self.spec = Path(root), spec
        info_path = self.root / "meta" / "info.json"
        if info_path.exists():
            self._check_compatible(json.loads(info_path.read_text()))
        self.root.mkdir(parents=True, exist_ok=True)
        self.episodes = self._load_episode_rows()
        self.removed_orphans = self._remove_orphans()
        self.upgraded = self._upgrade_rows()
        self._write_summary()

    # ---- opening ------------------------------------------------------------------------
    def _check_compatible(self, info: dict) -> None:
        if info.get("codebase_version") != CODEBASE_VERSION:
            raise DatasetError(f"{self.root}: dataset version {info.get('codebase_version')}, this writer makes "
                               f"{CODEBASE_VERSION}")
        if info.get("fps") != self.spec.fps:
            raise DatasetError(f"{self.root}: recorded at {info.get('fps')} fps, asked for {self.spec.fps}")
        theirs = {k: v.get("shape") for k, v in info.get("features", {}).items()}
        ours = {k: v["shape"] for k, v in self.spec.features().items()}
        if theirs != ours:
            raise DatasetError(f"{self.root}: features differ from this recording's ({sorted(set(theirs) ^ set(ours))} "
                               "or shapes); record into a new folder")

    def _load_episode_rows(self) -> list[dict]:
        rows = episode_rows(self.root)
        if [r["episode_index"] for r in rows] != list(range(len(rows))):
            raise DatasetError(f"{self.root}: episode rows are not 0..{len(rows) - 1}; the folder was edited by hand?")
        return rows

    def _remove_orphans(self) -> list[str]:
        """Data and video files (and temporaries) of episodes that never got their row."""
        known = {self.spec_path(DATA_PATH, r["episode_index"]) for r in self.episodes}
        known |= {self.spec_path(VIDEO_PATH, r["episode_index"], k) for r in self.episodes for k in self.spec.cameras}
        removed = []
        for sub in ("data", "videos", "meta/episodes"):
            base = self.root / sub
            if not base.exists():
                continue
            for path in base.rglob("*"):
                if path.is_file() and (path.name.startswith(".") or (sub != "meta/episodes" and path not in known)):
                    path.unlink()
                    removed.append(str(path.relative_to(self.root)))
        return removed

    def _upgrade_rows(self) -> list[int]:
        """Episodes recorded before one of homie's later columns existed get it, with the value that
        means "not one": every row of a dataset has the same columns, and a DAgger round recorded
        into an older folder keeps what its interventions need (the policy's clock). Row by row,
        each file replaced whole, so an interrupted upgrade is finished on the next open."""
        upgraded = []
        for i, row in enumerate(self.episodes):
            if all(k in row for k in LATER_COLUMNS):
                continue
            new: dict = {}
            for k, v in row.items():
                if k not in LATER_COLUMNS:
                    new[k] = v
                if k == "homie/seed":  # where a new row has them
                    new.update({c: row.get(c, default) for c, default in LATER_COLUMNS.items()})
            self._write_row(new)
            self.episodes[i] = new
            upgraded.append(row["episode_index"])
        return upgraded

    def _write_row(self, row: dict) -> None:
        path = self.spec_path(EPISODES_PATH, row["episode_index"])
        path.parent.mkdir(parents=True, exist_ok=True)
        sink = pa.BufferOutputStream()
        pq.write_table(pa.Table.from_pylist([row]), sink)
        _atomic_bytes(path, sink.getvalue().to_pybytes())

    def spec_path(self, template: str, episode_index: int, video_key: str | None = None) -> Path:
        return self.root / template.format(video_key=video_key, **_locate(episode_index))

    # ---- appending ----------------------------------------------------------------------
    def append(self, episode: Episode) -> int:
        """Write one finished episode; returns its index. Nothing is visible until its row is."""
        n, idx = episode.length, len(self.episodes)
        if n == 0:
            raise ValueError("an episode needs at least one frame")
        for key, names in self.spec.vectors.items():
            if episode.vectors[key].shape != (n, len(names)):
                raise ValueError(f"{key}: shape {episode.vectors[key].shape}, expected {(n, len(names))}")
        first = self.episodes[-1]["dataset_to_index"] if self.episodes else 0
        task_index = self._task_index(episode.task)
        row: dict = {"episode_index": idx, "tasks": [episode.task], "length": n,
                     "dataset_from_index": first, "dataset_to_index": first + n,
                     # homie's own columns: the simulator's verdict (1, 0; -1 where no task ran) and layout
                     "homie/success": -1 if episode.success is None else int(episode.success),
                     "homie/seed": -1 if episode.seed is None else int(episode.seed)}
        row["homie/intervention"] = int(episode.intervention)  # 1: an operator took over from a policy
        # -1: not an intervention, or the policy's start was not seen
        row["homie/policy_clock_s"] = -1.0 if episode.policy_clock_s is None else float(episode.policy_clock_s)
        row["homie/drive_clock_s"] = float(episode.drive_clock_s)  # > 0: a piece of a drive cut at a gap
        loc = _locate(idx)
        row.update({"data/chunk_index": loc["chunk_index"], "data/file_index": loc["file_index"],
                    "meta/episodes/chunk_index": loc["chunk_index"], "meta/episodes/file_index": loc["file_index"]})
        self._write_frames(episode, idx, first, task_index)
        stats = {key: _stats(episode.vectors[key]) for key in self.spec.vectors}
        for key, size in self.spec.cameras.items():
            if len(episode.images[key]) != n:
                raise ValueError(f"{key}: {len(episode.images[key])} images for {n} frames")
            sampled = self._write_video(episode.images[key], size, self.spec_path(VIDEO_PATH, idx, key))
            row.update({f"videos/{key}/chunk_index": loc["chunk_index"], f"videos/{key}/file_index": loc["file_index"],
                        f"videos/{key}/from_timestamp": 0.0, f"videos/{key}/to_timestamp": n / self.spec.fps})
            stats[key] = _image_stats(sampled, n)
        for idx_key, values in self._index_columns(idx, first, n, task_index).items():
            stats[idx_key] = _stats(values.reshape(-1, 1).astype(np.float64))
        for feature, fs in stats.items():
            for name, value in fs.items():
                row[f"stats/{feature}/{name}"] = np.asarray(value, dtype=np.float64).tolist()
        self._write_row(row)  # the commit point of the episode
        self.episodes.append(row)
        self._write_summary()
        return idx

    def _index_columns(self, idx: int, first: int, n: int, task_index: int) -> dict[str, np.ndarray]:
        return {
            "timestamp": (np.arange(n) / self.spec.fps).astype(np.float32),
            "frame_index": np.arange(n, dtype=np.int64),
            "episode_index": np.full(n, idx, dtype=np.int64),
            "index": np.arange(first, first + n, dtype=np.int64),
            "task_index": np.full(n, task_index, dtype=np.int64),
        }

    def _write_frames(self, episode: Episode, idx: int, first: int, task_index: int) -> None:
        n = episode.length
        cols: dict[str, pa.Array] = {}
        for key, names in self.spec.vectors.items():
            flat = pa.array(np.ascontiguousarray(episode.vectors[key], dtype=np.float32).ravel())
            cols[key] = pa.FixedSizeListArray.from_arrays(flat, len(names))
        for key, values in self._index_columns(idx, first, n, task_index).items():
            cols[key] = pa.array(values)
        path = self.spec_path(DATA_PATH, idx)
        path.parent.mkdir(parents=True, exist_ok=True)
        sink = pa.BufferOutputStream()
        pq.write_table(pa.table(cols), sink)
        _atomic_bytes(path, sink.getvalue().to_pybytes())

    def _write_video(self, frames: list[Image], size: tuple[int, int], path: Path) -> list[np.ndarray]:
        """Encode the frames, one per row; returns a subsample of them for the statistics."""
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.tmp.mp4")
        step, sampled = max(1, len(frames) // 50), []

        def pixels():
            for i, image in enumerate(frames):
                p = _pixels(image, size)
                if i % step == 0:
                    sampled.append(p)
                yield p

        try:
            videofile.encode(pixels(), tmp, self.spec.fps, self.spec.video_codec)
        except av.error.FFmpegError as exc:
            tmp.unlink(missing_ok=True)
            raise DatasetError(f"cannot write {self.spec.video_codec} video to {tmp}: {exc}") from exc
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        return sampled

    # ---- summaries, rebuilt from the rows -----------------------------------------------
    def tasks(self) -> list[str]:
        seen: list[str] = []
        for r in self.episodes:
            for t in r["tasks"]:
                if t not in seen:
                    seen.append(t)
        return seen

    def _task_index(self, task: str) -> int:
        tasks = self.tasks()
        return tasks.index(task) if task in tasks else len(tasks)

    def _write_summary(self) -> None:
        meta = self.root / "meta"
        meta.mkdir(parents=True, exist_ok=True)
        total_frames = self.episodes[-1]["dataset_to_index"] if self.episodes else 0
        info = {
            "codebase_version": CODEBASE_VERSION, "robot_type": self.spec.robot_type,
            "total_episodes": len(self.episodes), "total_frames": total_frames, "total_tasks": len(self.tasks()),
            "chunks_size": CHUNK_SIZE, "data_files_size_in_mb": 100, "video_files_size_in_mb": 200,
            "fps": self.spec.fps, "splits": {"train": f"0:{len(self.episodes)}"} if self.episodes else {},
            "data_path": DATA_PATH, "video_path": VIDEO_PATH if self.spec.cameras else None,
            "features": self.spec.features(),
        }
        _atomic_bytes(meta / "info.json", json.dumps(info, indent=4).encode())
        tasks = self.tasks()
        frame = pd.DataFrame({"task_index": list(range(len(tasks)))}, index=pd.Index(tasks, name="task"))
        tmp = meta / ".tasks.parquet.tmp"
        frame.to_parquet(tmp)
        os.replace(tmp, meta / "tasks.parquet")
        if self.episodes:
            _atomic_bytes(meta / "stats.json", json.dumps(self._dataset_stats(), indent=2).encode())

    def _dataset_stats(self) -> dict:
        features = {}
        for key in self.spec.features():
            parts = []
            for r in self.episodes:
                names = {k.rsplit("/", 1)[-1]: np.asarray(v) for k, v in r.items() if k.startswith(f"stats/{key}/")}
                if names:
                    parts.append(names)
            if parts:
                features[key] = {k: np.asarray(v).tolist() for k, v in _merge_stats(parts).items()}
        return features
