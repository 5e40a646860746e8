"""Validation loss and gradient norm over the epochs of long runs, side by side (for spotting divergence).

    python bench/probes/long_run_curves.py OUT.png LABEL=RUN_DIR [LABEL=RUN_DIR ...]

Each run's metrics.jsonl is read with train.checkpoints.read_metrics; the validation loss is smoothed over
`smoothing_window` points (as Fig. 3), the gradient norm is shown as a median per 100 epochs (its spikes
span orders of magnitude).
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


def main(out: str, runs: list[str]) -> None:
  fig, (ax_val, ax_grad) = plt.subplots(1, 2, figsize=(12, 3.6))
  for item in runs:
    label, _, run_dir = item.partition("=")
    rows = read_metrics(run_dir)
    if not rows:
      raise SystemExit(f"{run_dir}: no metrics.jsonl rows")
    val = np.array([(r["epoch"], r["validation_loss"]) for r in rows if "validation_loss" in r], dtype=float)
    w = smoothing_window(len(val))
    line, = ax_val.plot(val[:, 0], smooth(val[:, 1], w), lw=1.2, label=f"{label} (window {w})")
    epochs = np.array([r["epoch"] for r in rows])
    grads = np.array([r["grad_norm"] for r in rows], dtype=float)
    starts = np.arange(0, epochs.max() + 1, 100)
    medians = [np.nanmedian(grads[(epochs >= a) & (epochs < a + 100)]) for a in starts]
    ax_grad.plot(starts + 50, medians, color=line.get_color(), lw=1.2, marker=".", label=label)
  for ax, name in ((ax_val, "validation loss (16 G1 states)"), (ax_grad, "gradient norm, median per 100 epochs")):
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_title(name, fontsize=10)
    ax.legend(fontsize=8)
  fig.tight_layout()
  fig.savefig(out, dpi=110)
  print(out)


if __name__ == "__main__":
  if len(sys.argv) < 3:
    raise SystemExit(__doc__)
  main(sys.argv[1], sys.argv[2:])
