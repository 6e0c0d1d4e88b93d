"""LeRobot 0.6's own `LeRobotDataset` reads a homie-record folder: the rows, and the video
frames decoded, each at its own timestamp.

LeRobot 0.6.1 needs Python 3.12 and its own torch, so it cannot share the project's
environment; this test runs it in the interpreter `HOMIE_LEROBOT_PYTHON` names (one with
`pip install 'lerobot[dataset]==0.6.1'`) and is skipped where there is none.
"""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest

from homie_policy.recorder.dataset import DatasetSpec, Episode, LeRobotWriter

PYTHON = os.environ.get("HOMIE_LEROBOT_PYTHON")
pytestmark = pytest.mark.skipif(not PYTHON, reason="LeRobot 0.6.1 needs Python 3.12, not this environment's: set "
                                "HOMIE_LEROBOT_PYTHON to a Python 3.12 with 'lerobot[dataset]==0.6.1' (docs/pi-auto.md)")
SPEC = DatasetSpec(10, "unitree_g1", {"observation.state": ["a", "b"], "action": ["x", "y", "z"]},
                   {"observation.images.head": (48, 64)})

READ = """
import json, sys
from lerobot.datasets.lerobot_dataset import LeRobotDataset
ds = LeRobotDataset("local/homie", root=sys.argv[1], video_backend="pyav")
out = {"episodes": ds.num_episodes, "frames": ds.num_frames, "cameras": list(ds.meta.video_keys), "items": []}
for i in range(len(ds)):
    it = ds[i]
    img = it["observation.images.head"]
    out["items"].append({"episode": int(it["episode_index"]), "t": float(it["timestamp"]),
                         "shape": list(img.shape), "mean": float(img.mean()) * 255,
                         "action": [float(x) for x in it["action"]]})
print(json.dumps(out))
"""


def test_lerobot_loads_the_dataset_and_decodes_every_frame(tmp_path):
    w = LeRobotWriter(tmp_path / "ds", SPEC)
    rng = np.random.default_rng(0)
    eps = []
    for n, base in ((12, 20), (7, 150)):  # a grey level per frame, 8 apart
        frames = [np.full((48, 64, 3), base + 8 * i, np.uint8) for i in range(n)]
        eps.append(Episode("pick", {"observation.state": rng.normal(size=(n, 2)), "action": rng.normal(size=(n, 3))},
                           {"observation.images.head": frames}, success=True, seed=n))
        w.append(eps[-1])
    script = tmp_path / "read.py"
    script.write_text(READ)
    done = subprocess.run([PYTHON, str(script), str(tmp_path / "ds")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert (got["episodes"], got["frames"], got["cameras"]) == (2, 19, ["observation.images.head"])
    items = got["items"]
    expected = [(e, k / 10, base + 8 * k) for e, (n, base) in enumerate(((12, 20), (7, 150))) for k in range(n)]
    greys = np.array([g for _, _, g in expected])
    for row, (item, (episode, t, grey)) in enumerate(zip(items, expected)):
        assert item["episode"] == episode and item["t"] == pytest.approx(t, abs=1e-4)
        assert item["shape"] == [3, 48, 64]
        # the frame of that row, not a neighbour (video range conversion moves a grey by a few levels)
        assert int(np.argmin(np.abs(greys - item["mean"]))) == row, (item, grey)
    np.testing.assert_allclose([i["action"] for i in items], np.concatenate([e.vectors["action"] for e in eps]),
                               rtol=1e-5)
