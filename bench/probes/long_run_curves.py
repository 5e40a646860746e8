"""Validation loss and gradient norm over the epochs of long runs, side by side (for spotting divergence).

    python bench/probes/long_run_curves.py OUT.png [--until EPOCH] LABEL=RUN_DIR [LABEL=RUN_DIR ...]

Each run's metrics.jsonl is read with train.checkpoints.read_metrics; the validation loss is smoothed over
`smoothing_window` points (as Fig. 3), the gradient norm is shown as a median per 100 epochs (its spikes
span orders of magnitude). Runs validated by their 15-s outcome (`validation_rollout_steps`) get a third panel,
the validation final error as logged, unsmoothed: whether the loss sees what the outcome does. `--until` keeps
the epochs up to EPOCH. A label may hold "=" (the run directory is what follows the last one).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from eval.figures import smooth, smoothing_window  # noqa: E402
from train.checkpoints import read_metrics  # noqa: E402


def main(out: str, runs: list[str], until: int | None = None) -> None:
  curves = []
  for item in runs:
    label, _, run_dir = item.rpartition("=")
    rows = [r for r in read_metrics(run_dir) if until is None or r["epoch"] <= until]
    if not rows:
      raise SystemExit(f"{run_dir}: no metrics.jsonl rows")
    curves.append((label or run_dir, rows))
  with_error = any("validation_final_error" in r for _, rows in curves for r in rows)
  fig, axes = plt.subplots(1, 3 if with_error else 2, figsize=(18 if with_error else 12, 3.6))
  ax_val, ax_grad = axes[0], axes[1]
  for label, rows in curves:
    val = np.array([(r["epoch"], r["validation_loss"]) for r in rows if "validation_loss" in r], dtype=float)
    w = smoothing_window(len(val))
    line, = ax_val.plot(val[:, 0], smooth(val[:, 1], w), lw=1.2, label=f"{label} (window {w})")
    epochs = np.array([r["epoch"] for r in rows])
    grads = np.array([r["grad_norm"] for r in rows], dtype=float)
    starts = np.arange(0, epochs.max() + 1, 100)
    medians = [np.nanmedian(grads[(epochs >= a) & (epochs < a + 100)]) for a in starts]
    ax_grad.plot(starts + 50, medians, color=line.get_color(), lw=1.2, marker=".", label=label)
    if with_error:
      err = np.array([(r["epoch"], r["validation_final_error"]) for r in rows if "validation_final_error" in r],
                     dtype=float).reshape(-1, 2)
      axes[2].plot(err[:, 0], err[:, 1], color=line.get_color(), lw=1, label=label)
  panels = [(ax_val, "validation loss (eq. 1 over N, the validation states)", "log"),
            (ax_grad, "gradient norm, median per 100 epochs", "log")]
  if with_error:
    panels.append((axes[2], "validation final error after the 15-s rollout (m)", "linear"))
  for ax, name, scale in panels:
    ax.set_yscale(scale)
    ax.set_xlabel("epoch")
    ax.set_title(name, fontsize=10)
    ax.legend(fontsize=8)
  fig.tight_layout()
  fig.savefig(out, dpi=110)
  print(out)


if __name__ == "__main__":
  args = sys.argv[2:]
  limit = None
  if args[:1] == ["--until"]:
    if len(args) < 2 or not args[1].isdigit():
      raise SystemExit("long_run_curves: --until needs an epoch number")
    limit, args = int(args[1]), args[2:]
  if len(sys.argv) < 2 or not args:
    raise SystemExit(__doc__)
  main(sys.argv[1], args, limit)
