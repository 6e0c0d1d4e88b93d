"""π_auto speed: one training step (batch 32) and one inference (batch 1), per torch thread count,
for the network `homie-train-auto` trains now (the image grid, keypoints and the clock) and the
first checkpoints' (the grid alone).

    python bench/bench_auto.py [--repeats 8] [--json bench/results/auto.json]

Median and best over the repeats after one warm-up, in ms. On a 2-core machine shared
with other work, extra threads can cost more than they give: this says by how much.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe, machine_info  # noqa: E402

from homie_policy.auto.model import ChunkPolicy, PolicyConfig  # noqa: E402
from homie_policy.auto.train import TrainConfig  # noqa: E402


def timed(fn, repeats: int) -> list[float]:
    fn()
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t) * 1e3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=8)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--note", default="", help="what else ran on the machine, stored with the figures")
    a = ap.parse_args()
    variants = {
        "now": PolicyConfig(state_dim=29, action_dim=33, keypoints=TrainConfig.keypoints,
                            time_input=TrainConfig.time_input),
        "first": PolicyConfig(state_dim=29, action_dim=33),
    }
    results = {}
    for name, cfg in variants.items():
        for threads in (1, 2) if name == "now" else (1,):
            torch.set_num_threads(threads)
            model = ChunkPolicy(cfg)
            opt = torch.optim.AdamW(model.parameters(), 3e-4)
            images = torch.randint(0, 255, (32, cfg.height, cfg.width, 3), dtype=torch.uint8)
            state = torch.randn(32, cfg.state_dim)
            clock = torch.rand(32) * 20 if cfg.time_input else None

            def step() -> None:
                loss = model.forward_normalized(images, state, clock).abs().mean()
                opt.zero_grad()
                loss.backward()
                opt.step()

            train = timed(step, a.repeats)
            infer = timed(lambda: model.act(images[:1], state[:1], None if clock is None else clock[:1]), a.repeats * 4)
            results[f"{name}_{threads}_threads"] = {
                "train_step_ms": {"median": statistics.median(train), "best": min(train)},
                "inference_ms": {"median": statistics.median(infer), "best": min(infer)},
            }
    info = machine_info()
    cfg = variants["now"]
    print(f"Machine: {describe(info)}, torch {torch.__version__}, image {cfg.width}x{cfg.height}, chunk {cfg.chunk}, "
          f"keypoints {cfg.keypoints}; 'first': the grid alone")
    for k, r in results.items():
        print(f"{k}: train step (batch 32) median {r['train_step_ms']['median']:.1f} ms, "
              f"inference (batch 1) median {r['inference_ms']['median']:.1f} ms")
    if a.json:
        a.json.write_text(json.dumps({"machine": info, "torch": torch.__version__, "note": a.note, **results}, indent=2))


if __name__ == "__main__":
    main()
