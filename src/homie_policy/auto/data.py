"""A recorded dataset (homie-record's LeRobot v3 folder) as training arrays.

Images are decoded from the episode videos and shrunk to the model's input size once, so
training never touches a codec; each frame's target is the chunk of the next `chunk`
actions of its episode, padded with the last one and masked. Episodes a task scene judged
failed (`homie/success` 0 in the episode table) are left out unless asked for: a policy
should not learn how the expert dropped the can.

An intervention (an operator took the robot over from a policy, a DAgger round) names the
policy's clock at its first frame (`homie/policy_clock_s`): its frames' times continue that
clock, the one a clocked policy (model.py) reads when it finds itself where the operator
took over. An intervention that does not name it (its policy's start was not seen) is left
out of a clocked policy's training: on a clock from 0 it would teach the recovery as the
task's beginning. Likewise an episode the recorder cut from a longer drive at a gap in its
data names how far into the drive it begins (`homie/drive_clock_s`), and its times continue
from there.

An episode of a simulated task scene also names its seed (`homie/seed`), and the seed says
where the scene laid its props out (`homie_sim.tasks.layout`): each frame then carries that
layout as an auxiliary training target (`DemoArrays.layout`), which the policy never reads.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pyarrow.parquet as pq

from homie_policy.recorder import videofile
from homie_policy.recorder.dataset import episode_rows


@dataclass
class DemoArrays:
    images: np.ndarray  # [N, H, W, 3] uint8, RGB
    state: np.ndarray  # [N, S] float32
    action: np.ndarray  # [N, A] float32
    episode: np.ndarray  # [N] int64
    time: np.ndarray  # [N] float32, s since the episode began (its row's timestamp; an intervention's: the policy's clock)
    state_names: list[str]
    action_names: list[str]
    fps: int
    camera_key: str
    layout: np.ndarray | None = None  # [N, L] float32: where the episode's task scene laid its props out

    def chunks(self, chunk: int) -> tuple[np.ndarray, np.ndarray]:
        """([N, chunk, A] future actions, [N, chunk] mask of the real ones)."""
        n = len(self.action)
        idx = np.arange(n)[:, None] + np.arange(chunk)[None, :]
        last = np.zeros(n, dtype=np.int64)
        for e in np.unique(self.episode):
            rows = np.flatnonzero(self.episode == e)
            last[rows] = rows[-1]
        valid = idx <= last[:, None]
        idx = np.minimum(idx, last[:, None])
        return self.action[idx], valid


def _frames(path: Path, n: int, size: tuple[int, int]) -> np.ndarray:
    out = []
    for bgr in videofile.decode(path):
        out.append(cv2.cvtColor(cv2.resize(bgr, size, interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB))
        if len(out) == n:
            break
    if len(out) != n:
        raise ValueError(f"{path}: {len(out)} video frames for {n} rows")
    return np.stack(out)


def layout_vector(task_name: str, seed: int) -> np.ndarray:
    """Each prop of the layout, by name: x, y and its yaw as (cos 4 yaw, sin 4 yaw), a box and
    a square tray looking the same every quarter turn."""
    from homie_sim.tasks import TASKS, layout

    poses = layout(TASKS[task_name], seed)
    return np.array([[poses[n].x, poses[n].y, np.cos(4 * poses[n].yaw), np.sin(4 * poses[n].yaw)]
                     for n in sorted(poses)], dtype=np.float32).ravel()


def episode_layouts(rows: list[dict]) -> dict[int, np.ndarray]:
    """episode index -> its layout vector, for the episodes a known task scene laid out from a
    seed (none where the simulation library is not installed: then no auxiliary target)."""
    try:
        from homie_sim.tasks import TASKS
    except ImportError:
        return {}
    by_description = {t.description: name for name, t in TASKS.items()}
    out: dict[int, np.ndarray] = {}
    for row in rows:
        name, seed = by_description.get((row.get("tasks") or [None])[0]), row.get("homie/seed")
        if name is not None and seed is not None and seed >= 0:
            out[row["episode_index"]] = layout_vector(name, seed)
    return out


def clock_offsets(rows: list[dict]) -> dict[int, float]:
    """episode index -> the clock at its first frame where it is not 0: the policy's for the
    interventions that name it, the drive's for the other pieces of a drive cut at a gap."""
    out = {}
    for row in rows:
        if row.get("homie/intervention") == 1:
            if row.get("homie/policy_clock_s") is not None and row["homie/policy_clock_s"] >= 0:
                out[row["episode_index"]] = float(row["homie/policy_clock_s"])
        elif (row.get("homie/drive_clock_s") or 0.0) > 0:
            out[row["episode_index"]] = float(row["homie/drive_clock_s"])
    return out


def episode_verdicts(rows: list[dict]) -> dict[int, int]:
    """episode index -> 1 (success), 0 (failed) or -1 (no task judged it), from meta/episodes."""
    return {row["episode_index"]: int(row.get("homie/success", -1)) for row in rows}


def unclocked_interventions(rows: list[dict]) -> set[int]:
    """The interventions whose policy's clock is not known (-1, or recorded without the column)."""
    offsets = clock_offsets(rows)
    return {row["episode_index"] for row in rows
            if row.get("homie/intervention") == 1 and row["episode_index"] not in offsets}


def parse_episodes(spec: str) -> list[tuple[int, int | None]]:
    """`0-119,140-,150` -> [(0, 119), (140, None), (150, 150)]: inclusive index ranges, an open end
    running to the dataset's last episode."""
    out: list[tuple[int, int | None]] = []
    for part in spec.split(","):
        lo, dash, hi = part.strip().partition("-")
        try:
            first = int(lo)
            last = (int(hi) if hi else None) if dash else first
        except ValueError:
            raise ValueError(f"episodes {spec!r}: each part is N, N-M or N- (episode indices), got {part!r}") from None
        if first < 0 or (last is not None and last < first):
            raise ValueError(f"episodes {spec!r}: {part!r} is not a range of episode indices")
        out.append((first, last))
    return out


def selected(ranges: list[tuple[int, int | None]] | None, episode: int) -> bool:
    return ranges is None or any(lo <= episode and (hi is None or episode <= hi) for lo, hi in ranges)


def load_demos(root: Path, size: tuple[int, int] = (96, 72), include_failed: bool = False,
               with_layout: bool = False, clocked: bool = False, episodes: str | None = None) -> DemoArrays:
    """`size` is (width, height) of the model's input; `with_layout`: fill `DemoArrays.layout`;
    `clocked`: for a policy that reads its clock (interventions without one are left out);
    `episodes`: only these episode indices (`parse_episodes`), the filters above still applying."""
    root = Path(root)
    info = json.loads((root / "meta/info.json").read_text())
    feats = info["features"]
    cams = [k for k, v in feats.items() if v["dtype"] == "video"]
    if len(cams) != 1:
        raise ValueError(f"{root}: π_auto reads one camera, the dataset has {cams}")
    camera_key = cams[0]
    rows = episode_rows(root)
    verdicts, layouts = episode_verdicts(rows), episode_layouts(rows) if with_layout else {}
    offsets = clock_offsets(rows)
    unclocked = unclocked_interventions(rows) if clocked else set()
    ranges = parse_episodes(episodes) if episodes else None
    images, state, action, episode, times, where = [], [], [], [], [], []
    for ep in range(info["total_episodes"]):
        if (verdicts.get(ep, -1) == 0 and not include_failed) or ep in unclocked or not selected(ranges, ep):
            continue
        loc = {"chunk_index": ep // info["chunks_size"], "file_index": ep % info["chunks_size"]}
        table = pq.read_table(root / info["data_path"].format(**loc)).to_pydict()
        n = len(table["index"])
        state.append(np.asarray(table["observation.state"], dtype=np.float32))
        action.append(np.asarray(table["action"], dtype=np.float32))
        episode.append(np.full(n, ep))
        times.append(np.asarray(table["timestamp"], dtype=np.float32).reshape(n) + np.float32(offsets.get(ep, 0.0)))
        where.append(np.repeat(layouts[ep][None], n, axis=0) if ep in layouts else None)
        images.append(_frames(root / info["video_path"].format(video_key=camera_key, **loc), n, size))
    if not state:
        failed = sum(v == 0 for v in verdicts.values())
        raise ValueError(f"{root}: no episodes to train on" + (f" ({failed} failed ones left out)" if failed else "")
                         + (f" among episodes {episodes}" if episodes else ""))
    return DemoArrays(np.concatenate(images), np.concatenate(state), np.concatenate(action), np.concatenate(episode),
                      np.concatenate(times), feats["observation.state"]["names"], feats["action"]["names"], info["fps"], camera_key,
                      None if any(w is None for w in where) else np.concatenate(where))
