"""The 16-state validation final error (G1, 750 steps) and validation loss (eq. 1 over N steps) over epochs, for
runs read from their metrics.jsonl: whether the N-step loss sees what the 15-s outcome does.

  python results/cpu-2026-12-16-past-goal-hold/validation_over_epochs.py [--until EPOCH] LABEL=RUN ...

Writes validation_over_epochs.png here. Reads only the metrics logs (no rollouts).
"""
import sys
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from train.checkpoints import read_metrics  # noqa: E402

HERE = Path(__file__).parent
args = sys.argv[1:]
until = None
if args[:1] == ["--until"]:
  until, args = int(args[1]), args[2:]
specs = [a.rpartition("=") for a in args]  # a label may hold "=", a path does not
if not specs or any(not run for _, _, run in specs):
  sys.exit("usage: validation_over_epochs.py LABEL=RUN ...")
fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
for label, _, run in specs:
  rows = [r for r in read_metrics(run) if "validation_final_error" in r]
  if not rows:
    sys.exit(f"{run}: no validation rows with a final error in its metrics.jsonl")
  rows = [r for r in rows if until is None or r["epoch"] <= until]
  epoch = np.array([r["epoch"] for r in rows])
  top.plot(epoch, [r["validation_final_error"] for r in rows], label=label, lw=1)
  bottom.plot(epoch, [r["validation_loss"] for r in rows], label=label, lw=1)
top.set_ylabel("final error after 15 s (m)")
bottom.set_ylabel("validation loss (eq. 1 over N)")
bottom.set_yscale("log")
bottom.set_xlabel("epoch of the continuation")
top.legend(fontsize=8)
top.set_title("16 G1 validation states, the same in every run")
fig.tight_layout()
fig.savefig(HERE / "validation_over_epochs.png", dpi=110)
print(HERE / "validation_over_epochs.png")
