"""Per-iteration metrics to CSV (always), TensorBoard (when installed), and PNG plots."""

from __future__ import annotations

import csv
from pathlib import Path


class MetricsLog:
    """Appends one row per iteration; on resume, rows after the resumed iteration are dropped
    so the file stays one consistent run."""

    def __init__(self, out_dir: Path, resume_iteration: int | None = None) -> None:
        self.path = out_dir / "metrics.csv"
        self.rows: list[dict] = []
        if resume_iteration is not None and self.path.is_file():
            with self.path.open() as f:
                self.rows = [r for r in csv.DictReader(f) if int(r["iteration"]) <= resume_iteration]
        self.fields: list[str] | None = list(self.rows[0]) if self.rows else None
        self._rewrite()
        self.tb = None
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(out_dir / "tb"))
        except ImportError:  # tensorboard absent: CSV and plots only
            self.tb = None

    def _rewrite(self) -> None:
        if self.fields is None:
            return
        with self.path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self.fields, extrasaction="ignore")
            w.writeheader()
            w.writerows(self.rows)

    def add(self, row: dict) -> None:
        row = {k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()}
        if self.fields is None or not set(row) <= set(self.fields):
            # a new metric (a resumed run under newer code): widen the file, old rows get blanks
            self.fields = [*(self.fields or []), *(k for k in row if k not in (self.fields or []))]
            self._rewrite()
        self.rows.append(row)
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.fields, extrasaction="ignore").writerow(row)
        if self.tb is not None:
            step = int(row["env_steps"])
            for k, v in row.items():
                try:
                    self.tb.add_scalar(k, float(v), step)
                except (TypeError, ValueError):
                    pass

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


PANELS = (
    ("mean_return", "episode return"),
    ("mean_ep_len_s", "episode length (s)"),
    ("track_vx", "x-velocity tracking (of max 1)"),
    ("track_height", "height tracking (of max 1)"),
    ("curriculum_ratio", "upper-body curriculum ratio"),
    ("steps_per_s", "env steps / s"),
    ("sym_actor", "actor symmetry loss"),
    ("estimator", "velocity estimate MSE"),
    ("swap", "HIM swapped-assignment loss"),
)


def plot_metrics(csv_path: Path, png: Path) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    with csv_path.open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return False
    fig, axes = plt.subplots(3, 3, figsize=(12, 9))
    for ax, (key, label) in zip(axes.flat, PANELS):
        points = [(float(r["env_steps"]) / 1e6, float(r[key])) for r in rows if r.get(key) not in (None, "")]
        if points:
            ax.plot(*zip(*points), lw=1)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("env steps (M)", fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)
    return True
