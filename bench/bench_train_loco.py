"""homie-train-loco throughput: physics, collection and update measured apart, and end to end.

    python bench/bench_train_loco.py [--envs 512] [--iters 2] [--json bench/results/train_loco.json]

Env steps are 50 Hz policy steps of one robot (4 physics steps each). For each learner
setting it runs `--iters` full iterations after one warm-up and reports the best (least
disturbed by other load on a shared machine): collection s, update s, env steps/s. The
settings: the paper's 5 epochs x 4 minibatches over the mirrored batch, the shipped 2 x 2,
1 x 2, and 5 x 4 without symmetry (plain PPO + estimator), each with 2 and 1 torch threads
where it matters.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from importlib import resources
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from homie_train_loco.config import load_config
from homie_train_loco.trainer import Trainer
from machine import describe, machine_info

CONFIG = Path(str(resources.files("homie_train_loco").joinpath("configs/g1.toml")))
SETTINGS = [
    # label, epochs, minibatches, symmetry, torch threads
    ("paper 5x4, mirrored", 5, 4, True, 2),
    ("shipped 2x2, mirrored", 2, 2, True, 2),
    ("shipped 2x2, mirrored, 1 thread", 2, 2, True, 1),
    ("1x2, mirrored", 1, 2, True, 2),
    ("5x4, no symmetry", 5, 4, False, 2),
]


def physics_only(t: Trainer, n_steps: int) -> dict:
    """MuJoCo alone (rollout of 4 physics steps for every env), then one env step with numpy work."""
    e = t.env
    best_roll, best_env = float("inf"), float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(n_steps):
            e.runner.rollout(e.models, e.datas, e.phys, e.ctrl, nstep=e.cfg.sim.decimation, initial_warmstart=e.warm,
                             state=e._out_state, sensordata=e._out_sens, skip_checks=True)
        best_roll = min(best_roll, time.perf_counter() - t0)
        z = np.zeros((e.n, e.n_act))
        t0 = time.perf_counter()
        for _ in range(n_steps):
            e.step(z)
        best_env = min(best_env, time.perf_counter() - t0)
    with torch.inference_mode():
        obs = torch.zeros(e.n, e.obs_size)
        crit = torch.zeros(e.n, e.critic_size)
        t0 = time.perf_counter()
        for _ in range(n_steps):
            t.ac.act_mean(obs)
            t.ac.value(crit)
        infer = time.perf_counter() - t0
    steps = n_steps * e.n
    return {"rollout_steps_per_s": steps / best_roll, "env_step_steps_per_s": steps / best_env,
            "inference_us_per_step": infer / steps * 1e6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--envs", type=int, default=512)
    ap.add_argument("--iters", type=int, default=2)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    info = machine_info()
    print(f"machine: {describe(info)}")
    out: dict = {"machine": info, "envs": a.envs, "torch": torch.__version__, "settings": []}
    cfg = load_config(CONFIG)
    cfg.env.num_envs = a.envs
    cfg.run.progress = False
    base = Trainer(cfg, Path("/tmp/bench_train_loco"))
    out["physics"] = physics_only(base, 20)
    ph = out["physics"]
    print(f"MuJoCo rollout only: {ph['rollout_steps_per_s']:.0f} env steps/s; env step with obs and rewards: "
          f"{ph['env_step_steps_per_s']:.0f}; policy + value inference {ph['inference_us_per_step']:.1f} us/env step")
    print("| learner setting | collection (env steps/s) | update (us/env step) | end to end (env steps/s) |")
    print("|---|---|---|---|")
    for label, epochs, mbs, sym, threads in SETTINGS:
        cfg.ppo.epochs, cfg.ppo.minibatches, cfg.symmetry.enabled, cfg.ppo.torch_threads = epochs, mbs, sym, threads
        t = Trainer(cfg, Path("/tmp/bench_train_loco"))
        t.iterate()  # warm-up
        rows = [t.iterate() for _ in range(a.iters)]
        n = t.storage.t * t.storage.n
        coll = min(r["collect_s"] for r in rows)
        upd = min(r["update_s"] for r in rows)
        e2e = max(r["steps_per_s"] for r in rows)
        rec = {"setting": label, "epochs": epochs, "minibatches": mbs, "symmetry": sym, "torch_threads": threads,
               "collect_steps_per_s": n / coll, "update_us_per_step": upd / n * 1e6, "end_to_end_steps_per_s": e2e}
        out["settings"].append(rec)
        print(f"| {label} | {rec['collect_steps_per_s']:.0f} | {rec['update_us_per_step']:.0f} | {e2e:.0f} |", flush=True)
        t.env.close()
    torch.set_num_threads(2)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
