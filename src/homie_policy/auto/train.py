"""Behaviour cloning of the chunk policy on recorded demonstrations, on CPU or GPU.

L1 between predicted and demonstrated chunks in normalized units, masked past the end of
each episode, plus, if asked, the L1 of the layout target (model.py); AdamW. Each training
image is shifted by a few pixels at random (the camera of another episode never sits
exactly where the demonstrations' did: the robot sways).
Writes the checkpoint (weights, config, normalization and feature names in one file)
every `save_every` steps and at the end, so a long run can be evaluated while it goes on,
with a CSV of the loss and its plot; a progress bar shows steps per second.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from homie_cli.options import opt
from homie_policy.auto.data import DemoArrays, load_demos, parse_episodes
from homie_policy.auto.model import ChunkPolicy, PolicyConfig

CHECKPOINT = "policy.pt"
STD_FLOOR = 1e-2  # a joint that never moved in the demos must not blow up its normalized value


@dataclass(frozen=True)
class TrainConfig:
    steps: int = field(default=2000, metadata=opt("training steps"))
    batch: int = field(default=32, metadata=opt("frames per step"))
    lr: float = field(default=3e-4, metadata=opt("AdamW learning rate"))
    # A constant rate leaves the last weights wherever the last batches threw them: two snapshots of
    # one run differed by 11 of 50 layouts. A cosine decay and an average of the weights are meant to
    # settle them; tried together on Squat Pick they made no better policy (docs/pi-auto.md), so off.
    lr_schedule: str = field(default="constant", metadata=opt(
        "the learning rate over the run: constant, or cosine (from --lr down to 5 % of it at the end)",
        choices=("constant", "cosine")))
    ema: float = field(default=0.0, metadata=opt(
        "decay of an exponential moving average of the weights, saved instead of the last ones (0: none; "
        "0.999 averages over about the last 1 000 steps)"))
    weight_decay: float = 1e-4
    chunk: int = field(default=10, metadata=opt("actions predicted per inference"))
    seed: int = field(default=0, metadata=opt("seed of the weights and of the batches drawn"))
    device: str = "cuda" if torch.cuda.is_available() else "cpu"
    threads: int | None = field(default=None, metadata=opt(
        "torch CPU threads (none: torch's choice; 1 on a busy 2-core machine, where 2 ran 10x slower)"))
    # The head camera is recorded at 320x240; the model sees it smaller, to train on a CPU.
    image_width: int = field(default=96, metadata=opt("width of the image fed to the model", unit="px"))
    image_height: int = field(default=72, metadata=opt("height of the image fed to the model", unit="px"))
    include_failed: bool = field(default=False, metadata=opt(
        "train on episodes a task scene judged failed too"))
    # A dataset grows by rounds (another expert, a DAgger round): train on part of it by index.
    episodes: str | None = field(default=None, metadata=opt(
        "only these episodes, as index ranges: 0-119,140- (default all; failed ones still left out)",
        metavar="RANGES"))
    shift_px: int = field(default=4, metadata=opt("random image shift, up to this many pixels each way (0: none)",
                                                  unit="px"))
    save_every: int = field(default=1000, metadata=opt("steps between checkpoints"))
    keypoints: int = field(default=32, metadata=opt(
        "spatial-softmax keypoint tokens (model.py; 0: the first checkpoints' image grid alone)"))
    time_input: bool = field(default=True, metadata=opt(
        "the policy reads the seconds since the robot began to follow it (model.py)"))
    # Off by default: tried once on Pick & Place (weight 1), it did not change the outcome (docs/pi-auto.md).
    layout_aux: float = field(default=0.0, metadata=opt(
        "weight of the auxiliary target, where the task scene laid its props out (data.py; 0: none)"))
    layout_aux_s: float = field(default=6.0, metadata=opt(
        "the auxiliary target is trained on frames this early in their episode, before anything is moved",
        unit="s"))
    time_jitter_s: float = field(default=0.5, metadata=opt(
        "how far the training clock is moved at random, each way: a deployed clock starts a little off", unit="s"))
    # The shipped Squat Pick policy's arm targets followed its measured arm 0.7-1.0 to 1 over the
    # whole chunk, and swapping the camera images changed them 20x less than swapping the states:
    # it copied its own arm and hardly looked. Noise on the state it reads breaks that habit:
    # trained with 0.1 on the same demonstrations it did 29 of 50 layouts alone, without 8.
    state_noise: float = field(default=0.1, metadata=opt(
        "Gaussian noise added to the measured state the policy reads while training (0: none)", unit="rad"))
    # A DAgger round fine-tunes the policy that drove it on the demonstrations plus its interventions.
    init: str | None = field(default=None, metadata=opt(
        "start from this checkpoint: its weights, its model (image size, chunk, keypoints, clock) and its "
        "normalization; the model options above are then the checkpoint's", metavar="CKPT"))

    def __post_init__(self) -> None:
        if not (16 <= self.image_width <= 640 and 16 <= self.image_height <= 480):
            raise ValueError(f"--image-width/--image-height must be 16-640 x 16-480 px, "
                             f"got {self.image_width}x{self.image_height}")
        if self.episodes is not None:
            parse_episodes(self.episodes)  # a bad range fails before the dataset is read
        if self.lr_schedule not in ("constant", "cosine"):
            raise ValueError(f"--lr-schedule must be constant or cosine, got {self.lr_schedule!r}")
        if not 0.0 <= self.ema < 1.0:
            raise ValueError(f"--ema must be in [0, 1), got {self.ema}")
        if self.state_noise < 0:
            raise ValueError(f"--state-noise must be >= 0 rad, got {self.state_noise}")


def learning_rate(cfg: TrainConfig, step: int) -> float:
    """The rate for step 1..steps."""
    if cfg.lr_schedule == "cosine":
        floor = 0.05 * cfg.lr
        return floor + (cfg.lr - floor) * 0.5 * (1.0 + np.cos(np.pi * (step - 1) / max(1, cfg.steps - 1)))
    return cfg.lr


class WeightAverage:
    """An exponential moving average of a model's parameters (buffers copied as they are), with a
    shorter memory at the start so the first steps' random weights do not linger."""

    def __init__(self, model: torch.nn.Module, decay: float) -> None:
        self.decay = decay
        self.updates = 0
        self.state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        self._averaged = {k for k, _ in model.named_parameters()}

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        self.updates += 1
        d = min(self.decay, (1.0 + self.updates) / (10.0 + self.updates))
        for k, v in model.state_dict().items():
            if k in self._averaged:
                self.state[k].mul_(d).add_(v.detach(), alpha=1.0 - d)
            else:
                self.state[k].copy_(v)


def _stats(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return x.mean(0), np.maximum(x.std(0), STD_FLOOR)


def shifted(images: torch.Tensor, px: int, gen: torch.Generator) -> torch.Tensor:
    """Each image [B, H, W, C] moved by up to `px` pixels each way, edges repeated."""
    if px <= 0:
        return images
    b, h, w, _ = images.shape
    padded = torch.nn.functional.pad(images.permute(0, 3, 1, 2).float(), (px, px, px, px), mode="replicate")
    dy, dx = torch.randint(0, 2 * px + 1, (2, b), generator=gen).tolist()
    out = torch.stack([padded[i, :, dy[i]:dy[i] + h, dx[i]:dx[i] + w] for i in range(b)])
    return out.permute(0, 2, 3, 1).to(images.dtype)


def train(dataset: Path, out: Path, cfg: TrainConfig = TrainConfig(), progress: bool = True) -> dict:
    torch.manual_seed(cfg.seed)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    model, ckpt = load_policy(Path(cfg.init)) if cfg.init else (None, None)  # a fine-tune's start
    size = (model.cfg.width, model.cfg.height) if model is not None else (cfg.image_width, cfg.image_height)
    demos: DemoArrays = load_demos(dataset, size, cfg.include_failed,
                                   with_layout=cfg.layout_aux > 0 or bool(model is not None and model.cfg.aux_dim),
                                   clocked=model.cfg.time_input if model is not None else cfg.time_input,
                                   episodes=cfg.episodes)
    aux = demos.layout
    if model is not None:
        pcfg = model.cfg
        _check_features(ckpt, demos)
        a_mean, a_std = model.action_mean.cpu().numpy(), model.action_std.cpu().numpy()
    else:
        pcfg = PolicyConfig(state_dim=demos.state.shape[1], action_dim=demos.action.shape[1], chunk=cfg.chunk,
                            width=demos.images.shape[2], height=demos.images.shape[1], keypoints=cfg.keypoints,
                            time_input=cfg.time_input, aux_dim=0 if aux is None else aux.shape[1])
        model = ChunkPolicy(pcfg)
        s_mean, s_std = _stats(demos.state)
        a_mean, a_std = _stats(demos.action)
        model.set_normalization(s_mean, s_std, a_mean, a_std)
    model = model.to(cfg.device).train()
    targets, mask = demos.chunks(pcfg.chunk)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    dev = cfg.device
    images, state = torch.from_numpy(demos.images).to(dev), torch.from_numpy(demos.state).to(dev)
    clock = torch.from_numpy(demos.time).to(dev)
    if aux is not None:
        aux_mean, aux_std = _stats(aux)
        aux_target = torch.from_numpy(((aux - aux_mean) / aux_std).astype(np.float32)).to(dev)
        aux_weight = torch.from_numpy((demos.time < cfg.layout_aux_s).astype(np.float32)).to(dev)
    target = torch.from_numpy(((targets - a_mean) / a_std).astype(np.float32)).to(dev)
    weight = torch.from_numpy(mask.astype(np.float32)).to(dev)[..., None]
    out.mkdir(parents=True, exist_ok=True)
    rows, t0 = [], time.monotonic()
    bar = Progress(TextColumn("π_auto"), BarColumn(), TextColumn("{task.completed}/{task.total} steps"),
                   TextColumn("loss {task.fields[loss]:.4f}"), TextColumn("{task.fields[rate]:.0f} steps/s"),
                   TimeRemainingColumn(), disable=not progress)
    gen = torch.Generator().manual_seed(cfg.seed)
    average = WeightAverage(model, cfg.ema) if cfg.ema > 0 else None
    meta = {"config": pcfg.to_dict(), "state_names": demos.state_names, "action_names": demos.action_names,
            "fps": demos.fps, "camera_key": demos.camera_key, "train": asdict(cfg), "frames": int(len(state)),
            "episodes": int(len(np.unique(demos.episode)))}
    if cfg.init:
        meta["init"] = str(cfg.init)
    with bar:
        task = bar.add_task("train", total=cfg.steps, loss=float("nan"), rate=0.0)
        for step in range(1, cfg.steps + 1):
            idx = torch.from_numpy(rng.integers(0, len(state), cfg.batch)).to(dev)
            seen = state[idx]
            if cfg.state_noise > 0:
                seen = seen + torch.randn(seen.shape, generator=gen).to(dev) * cfg.state_noise
            pred, where = model.forward_train(shifted(images[idx], cfg.shift_px, gen), seen,
                                              clock[idx] + (torch.rand(cfg.batch, generator=gen) * 2 - 1).to(dev) * cfg.time_jitter_s)
            act_loss = ((pred - target[idx]).abs() * weight[idx]).sum() / (weight[idx].sum() * pred.shape[-1])
            aux_loss = torch.zeros(())
            if where is not None:
                w = aux_weight[idx][:, None]
                aux_loss = ((where - aux_target[idx]).abs() * w).sum() / (w.sum().clamp(min=1.0) * where.shape[-1])
            for group in opt.param_groups:
                group["lr"] = learning_rate(cfg, step)
            opt.zero_grad(set_to_none=True)
            (act_loss + cfg.layout_aux * aux_loss).backward()
            opt.step()
            if average is not None:
                average.update(model)
            if step % 10 == 0 or step == cfg.steps:
                rows.append((step, act_loss.item(), time.monotonic() - t0, aux_loss.item()))
                bar.update(task, completed=step, loss=act_loss.item(), rate=step / max(1e-9, time.monotonic() - t0))
            if step % cfg.save_every == 0 or step == cfg.steps:
                _save(out, model if average is None else average.state, {**meta, "step": step}, rows)
    summary = {"final_loss": rows[-1][1], "first_loss": rows[0][1], "steps": cfg.steps, "frames": int(len(state)),
               "episodes": int(len(np.unique(demos.episode))),
               "seconds": rows[-1][2], "device": dev}
    (out / "train.json").write_text(json.dumps(summary, indent=2))
    _plot(rows, out / "loss.png")
    return summary


def _check_features(ckpt: dict, demos: DemoArrays) -> None:
    """A fine-tune reads and writes the joints its checkpoint was trained on, in the same order."""
    for what, have in (("state", demos.state_names), ("action", demos.action_names)):
        want = list(ckpt.get(f"{what}_names", []))
        if want != list(have):
            raise ValueError(f"--init checkpoint's {what} is {len(want)} named values, the dataset's "
                             f"{len(have)}, not the same joints: train from fresh weights instead")


def _save(out: Path, weights: ChunkPolicy | dict, meta: dict, rows: list) -> None:
    """The checkpoint (a model's weights, or averaged ones) and the loss so far; the checkpoint is
    replaced whole (a reader never sees half)."""
    tmp = out / (CHECKPOINT + ".tmp")
    torch.save({**meta, "state_dict": weights if isinstance(weights, dict) else weights.state_dict()}, tmp)
    tmp.replace(out / CHECKPOINT)
    with open(out / "loss.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "loss", "seconds", "aux"])  # loss: the actions' L1; aux: the layout's
        w.writerows(rows)


def _plot(rows, path: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot([r[0] for r in rows], [r[1] for r in rows])
    ax.set_yscale("log"), ax.set_xlabel("step"), ax.set_ylabel("L1 loss (normalized)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def load_policy(path: Path, device: str = "cpu") -> tuple[ChunkPolicy, dict]:
    """The checkpoint's policy, read as data (weights_only); anything else is one ValueError."""
    file = Path(path) / CHECKPOINT if Path(path).is_dir() else Path(path)
    if not file.is_file():
        raise ValueError(f"π_auto checkpoint {file}: no such file")
    try:
        ckpt = torch.load(file, map_location=device, weights_only=True)
        model = ChunkPolicy(PolicyConfig(**ckpt["config"]))
        model.load_state_dict(ckpt["state_dict"])
    except Exception as exc:  # torch's unpickler and load_state_dict raise many kinds; all mean "not ours"
        detail = str(exc).strip().splitlines()[0][:160] if str(exc).strip() else ""
        raise ValueError(f"π_auto checkpoint {file}: not a homie-train-auto checkpoint ({type(exc).__name__}"
                         f"{': ' + detail if detail else ''})") from None
    return model.eval().to(device), ckpt
