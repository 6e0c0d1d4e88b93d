"""The training loop: collect, update, curriculum, log, checkpoint, export.

A checkpoint (`state.pt`) holds everything the next iteration depends on: networks,
optimizer, learning rate, curriculum ratio and per-env curriculum targets, every env's
physics and history, the domain-randomization draws, both random generators and the
step count, so `--resume` continues exactly where an uninterrupted run would be.
Loaded with `weights_only=True`: tensors and plain values only, nothing executable.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from .config import TrainConfig, cpu_threads, from_dict
from .env import VecEnv
from .export import export
from .logs import MetricsLog, plot_metrics
from .networks import ActorCritic
from .ppo import PPO, Mirrors, Storage, log_prob
from .warm import grown_optimizer, load_grown


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def _np_to_torch(d: dict) -> dict:
    return {k: torch.from_numpy(np.ascontiguousarray(v)) if isinstance(v, np.ndarray) else v for k, v in d.items()}


def _torch_to_np(d: dict) -> dict:
    return {k: v.numpy() if isinstance(v, torch.Tensor) else v for k, v in d.items()}


# The split resume state: file -> the state's keys in it (the rest goes to envs.pt); each file
# stays under a repository's 10 MB limit (networks 3.1 MB, PPO's Adam 4.0, the estimator's 2.3).
SPLIT = {"learner.pt": ("model", "optimizer"), "estimator.pt": ("est_optimizer",)}


def save_state(state: dict, path: Path) -> None:
    """One file (`state.pt`), or a folder of files (`SPLIT`, then `envs.pt`: everything else)."""
    path = Path(path)
    if path.suffix == ".pt":
        tmp = path.with_suffix(".tmp")
        torch.save(state, tmp)
        tmp.replace(path)
        return
    path.mkdir(parents=True, exist_ok=True)
    split = {k for keys in SPLIT.values() for k in keys}
    for name, keys in SPLIT.items():
        if any(k in state for k in keys):
            torch.save({k: state[k] for k in keys if k in state}, path / name)
    torch.save({k: v for k, v in state.items() if k not in split}, path / "envs.pt")


def load_state(path: Path) -> dict:
    path = Path(path)
    load = lambda p: torch.load(p, map_location="cpu", weights_only=True)
    if path.is_dir():
        out = load(path / "envs.pt")
        for name in SPLIT:
            if (path / name).is_file():
                out.update(load(path / name))
        return out
    return load(path)


@dataclass
class Timing:
    collect_s: float = 0.0
    update_s: float = 0.0
    steps: int = 0


@dataclass
class Trainer:
    cfg: TrainConfig
    out_dir: Path
    iteration: int = 0
    env_steps: int = 0
    timing: Timing = field(default_factory=Timing)

    def __post_init__(self) -> None:
        cfg = self.cfg
        torch.set_num_threads(cpu_threads(cfg.ppo.torch_threads))
        torch.manual_seed(cfg.run.seed)  # network initialisation
        self.gen = torch.Generator().manual_seed(cfg.run.seed)  # action noise and minibatches: this run's own
        self.device = pick_device(cfg.ppo.device)
        self.rng = np.random.default_rng(cfg.run.seed)
        self.env = VecEnv(cfg, self.rng)
        e = self.env
        self.ac = ActorCritic(e.obs_size, e.frame_size, e.critic_size, e.n_act, cfg.net, cfg.ppo.init_std,
                              cfg.estimator.contrastive).to(self.device)
        dev = self.device
        self.mirrors = Mirrors.for_profile(e.policy, dev)
        self.ppo = PPO(self.ac, cfg.ppo, cfg.symmetry, self.mirrors, cfg.estimator)
        self.storage = Storage(cfg.ppo.steps_per_iter, e.n, e.obs_size, e.critic_size, e.n_act, e.frame_size, dev)
        self.out_dir.mkdir(parents=True, exist_ok=True)

    # -- checkpoints -----------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "config": json.dumps(self.cfg.to_dict()),
            "iteration": self.iteration,
            "env_steps": self.env_steps,
            "model": self.ac.state_dict(),
            "optimizer": self.ppo.opt.state_dict(),
            "est_optimizer": self.ppo.est_opt.state_dict(),
            "lr": self.ppo.lr,
            "env": _np_to_torch(self.env.state_dict()),
            "pool": _np_to_torch(self.env.pool.params),
            "np_rng": json.dumps(self.rng.bit_generator.state),
            "torch_rng": self.gen.get_state(),
        }

    def save(self, path: Path) -> None:
        save_state(self.state_dict(), path)

    @classmethod
    def resume(cls, path: Path, out_dir: Path | None = None, overrides: TrainConfig | None = None) -> Trainer:
        s = load_state(path)
        cfg = overrides or from_dict(json.loads(s["config"]))
        t = cls(cfg, Path(out_dir or cfg.run.out_dir))
        t.load_state_dict(s)
        return t

    @classmethod
    def warm_start(cls, path: Path, cfg: TrainConfig, out_dir: Path | None = None) -> Trainer:
        """A new run from another run's networks (warm.py): the observation may have grown."""
        s = load_state(path)
        t = cls(cfg, Path(out_dir or cfg.run.out_dir))
        history = t.env.policy.history
        widened = load_grown(t.ac, s["model"], history)
        if "est_optimizer" in s:  # a state from before the estimator's own Adam keeps fresh optimizers
            names = {id(p): n for n, p in t.ac.named_parameters()}
            for opt, key in ((t.ppo.opt, "optimizer"), (t.ppo.est_opt, "est_optimizer")):
                grown_optimizer(opt, s[key], [names[id(p)] for p in opt.param_groups[0]["params"]], history,
                                t.ac.frame_size)
            for group in t.ppo.est_opt.param_groups:
                group["lr"] = cfg.estimator.lr
            t.ppo.lr = float(s["lr"])
            for group in t.ppo.opt.param_groups:
                group["lr"] = t.ppo.lr
        t.iteration, t.env_steps = int(s["iteration"]), int(s["env_steps"])
        t.env.curriculum.ratio = float(np.asarray(s["env"]["cur_ratio"]).reshape(-1)[0])
        if widened:
            print(f"homie-train-loco: new inputs start at zero weight in {', '.join(widened)}")
        return t

    def load_state_dict(self, s: dict) -> None:
        self.iteration, self.env_steps = int(s["iteration"]), int(s["env_steps"])
        self._load_learner(s)
        self.ppo.lr = float(s["lr"])
        pool = self.env.pool
        # A state saved before a randomization term existed, or with another range for it,
        # keeps this run's fresh draws for that term: a range changed at a resume takes effect.
        saved_ranges = from_dict(json.loads(s["config"])).randomization
        saved = {k: v for k, v in _torch_to_np(s["pool"]).items()
                 if not hasattr(saved_ranges, k) or getattr(saved_ranges, k) == getattr(self.cfg.randomization, k)}
        pool.params = {**pool.params, **saved}
        pool.models = [pool._make(i) for i in range(len(pool.models))]
        self.env.load_state_dict(_torch_to_np(s["env"]))
        self.env.finished.clear()
        self.rng.bit_generator.state = json.loads(s["np_rng"])
        self.gen.set_state(s["torch_rng"])

    def _load_learner(self, s: dict) -> None:
        """Networks and both optimizers; a state from before HIM's target network and the
        estimator's own optimizer (one Adam over every network) loads too: the new networks
        start fresh, and each old Adam moment goes to the optimizer that now owns its tensor."""
        if "est_optimizer" in s:
            self.ac.load_state_dict(s["model"])
            self.ppo.opt.load_state_dict(s["optimizer"])
            self.ppo.est_opt.load_state_dict(s["est_optimizer"])
            for group in self.ppo.est_opt.param_groups:  # the config's rate, not the saved one
                group["lr"] = self.cfg.estimator.lr
            return
        missing, unexpected = self.ac.load_state_dict(s["model"], strict=False)
        new = ("estimator.target.", "estimator.proto.")
        if unexpected or not all(k.startswith(new) for k in missing):
            raise ValueError(f"state does not fit these networks: missing {missing}, unexpected {unexpected}")
        old_order = [p for name, p in self.ac.named_parameters() if not name.startswith(new)]
        moments = {id(old_order[i]): m for i, m in s["optimizer"]["state"].items()}
        group = s["optimizer"]["param_groups"][0]
        for opt, lr in ((self.ppo.opt, float(s["lr"])), (self.ppo.est_opt, self.cfg.estimator.lr)):
            params = opt.param_groups[0]["params"]
            opt.load_state_dict({
                "state": {i: moments[id(p)] for i, p in enumerate(params) if id(p) in moments},
                "param_groups": [{**group, "lr": lr, "params": list(range(len(params)))}],
            })

    # -- one iteration -----------------------------------------------------------------------
    def collect(self) -> dict[str, float]:
        e, st, dev, ac = self.env, self.storage, self.device, self.ac
        obs_np, crit_np = e.observe()
        term_sums: dict[str, float] = {}
        with torch.inference_mode():
            for i in range(st.t):
                obs = torch.from_numpy(obs_np).to(dev)
                crit = torch.from_numpy(crit_np).to(dev)
                mean, _ = ac.act_mean(obs)
                std = ac.log_std.exp()
                noise = torch.randn(mean.shape, generator=self.gen).to(dev)
                act = mean + std * noise
                value = ac.value(crit)
                r = e.step(act.cpu().numpy())
                rew = torch.from_numpy(r.reward).to(dev)
                timeout = torch.from_numpy(r.timeout).to(dev)
                # a time-out is not a failure: bootstrap it with the value of the state it left
                rew = rew + self.cfg.ppo.gamma * value * timeout
                st.obs[i], st.critic[i], st.actions[i] = obs, crit, act
                st.logp[i], st.values[i], st.rewards[i] = log_prob(mean, ac.log_std, act), value, rew
                st.dones[i] = torch.from_numpy(r.done.astype(np.float32)).to(dev)
                st.mean[i], st.vel[i] = mean, torch.from_numpy(r.lin_vel).to(dev)
                st.next_frame[i] = torch.from_numpy(r.next_frame).to(dev)
                for k, v in r.terms.items():
                    term_sums[k] = term_sums.get(k, 0.0) + float(v.mean())
                obs_np, crit_np = r.obs, r.critic_obs
            last = ac.value(torch.from_numpy(crit_np).to(dev))
        st.gae(last, self.cfg.ppo.gamma, self.cfg.ppo.lam)
        return {k: v / st.t for k, v in term_sums.items()}

    def iterate(self) -> dict:
        t0 = time.perf_counter()
        terms = self.collect()
        t1 = time.perf_counter()
        losses = self.ppo.update(self.storage, self.gen)
        t2 = time.perf_counter()
        n = self.storage.t * self.storage.n
        self.env_steps += n
        self.iteration += 1
        raised = self.env.curriculum.update_ratio(terms["track_vx"])
        fin = self.env.finished
        self.env.finished = []
        self.timing.collect_s += t1 - t0
        self.timing.update_s += t2 - t1
        self.timing.steps += n
        row = {
            "iteration": self.iteration,
            "env_steps": self.env_steps,
            "mean_return": float(np.mean([f[0] for f in fin])) if fin else float("nan"),
            "mean_ep_len_s": float(np.mean([f[1] for f in fin])) * 0.02 if fin else float("nan"),
            "episodes": len(fin),
            "curriculum_ratio": self.env.curriculum.ratio,
            "curriculum_raised": int(raised),
            "collect_s": t1 - t0,
            "update_s": t2 - t1,
            "steps_per_s": n / (t2 - t0),
            **losses,
            **terms,
        }
        return row

    def export(self, path: Path) -> Path:
        return export(self.ac, self.env.obs_size, self.cfg.sim.policy_profile, path)

    # -- the whole run -----------------------------------------------------------------------
    def train(self, iterations: int | None = None) -> None:
        cfg = self.cfg
        total = iterations if iterations is not None else cfg.run.iterations
        log = MetricsLog(self.out_dir, resume_iteration=self.iteration)
        (self.out_dir / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))
        progress = _progress(cfg.run.progress, total, self.iteration)
        best = -float("inf")
        try:
            while self.iteration < total:
                row = self.iterate()
                log.add(row)
                progress.update(row)
                ret = row["mean_return"]
                if self.iteration % cfg.run.checkpoint_every == 0 or self.iteration == total:
                    self.save(self.out_dir / "state.pt")
                    self.export(self.out_dir / "policy_last")
                    if np.isfinite(ret) and ret > best:
                        best = ret
                        self.export(self.out_dir / "policy_best_return")
                    plot_metrics(log.path, self.out_dir / "learning_curves.png")
                if cfg.run.keep_every and self.iteration % cfg.run.keep_every == 0:
                    self.save(self.out_dir / f"state_{self.iteration:06d}.pt")
                    self.export(self.out_dir / f"policy_{self.iteration:06d}")
        finally:
            progress.close()
            log.close()


class _progress:
    """A rich progress bar with steps/s and time left, or nothing (CI, logs)."""

    def __init__(self, enabled: bool, total: int, start: int) -> None:
        self.bar = None
        if not enabled:
            return
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeRemainingColumn,
        )

        self.bar = Progress(TextColumn("train-loco"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("{task.fields[info]}"), TimeRemainingColumn())
        self.bar.start()
        self.task = self.bar.add_task("iterations", total=total, completed=start, info="")

    def update(self, row: dict) -> None:
        if self.bar is None:
            return
        info = (f"{row['steps_per_s']:.0f} steps/s  {row['env_steps'] / 1e6:.2f} M  return {row['mean_return']:.2f}  "
                f"ratio {row['curriculum_ratio']:.2f}")
        self.bar.update(self.task, advance=1, info=info)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()
