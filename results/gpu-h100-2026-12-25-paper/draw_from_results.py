"""Fig. 2 and Fig. 3 of an unfinished paper-scale reproduce, drawn with reproduce's own figure functions.

Usage, from the repository root, with paper_gpu.tgz unpacked into DIR:
  python results/gpu-h100-2026-12-22-paper-partial/draw_so_far.py DIR/paper_gpu OUT_DIR
Fig. 3 over every run that has begun (its metrics.jsonl); Fig. 2 from the guided and unguided runs' evaluations
(DIR/paper_gpu/eval/*.json, three seeds each) and the tracking baselines (baselines.json). The imitation column
is left out of Fig. 2 until reproduce evaluates it.
"""
import json
import sys
from pathlib import Path

import numpy as np

from boxstep_brax.plan import load_plan
from eval.figures import figure2, figure3
from train.checkpoints import read_metrics


def final_poses(root: Path, kind: str, seeds=range(3)) -> np.ndarray:
  evaluations = [json.loads((root / "eval" / f"{kind}_s{s}.json").read_text()) for s in seeds]
  return np.concatenate([np.asarray(e["final_box_pose"])[:, :3] for e in evaluations])


def main(root: Path, out: Path) -> None:
  runs = root / "runs"
  histories = {}
  for kind in ("guided", "unguided", "guided_imitation"):
    begun = sorted(p for p in runs.glob(f"{kind}_s*") if (p / "metrics.jsonl").exists())
    if begun:
      histories[kind] = [read_metrics(p) for p in begun]
  figure3(out / "fig3_losses_so_far.png", histories)
  baselines = json.loads((root / "baselines.json").read_text())
  tracking = [np.asarray(baselines[k]["final_box_pose"])[0, :3] for k in ("cmgmp_relocation", "cmgmp_no_relocation")]
  figure2(out / "fig2_final_positions_so_far.png", load_plan(root / "plan.npz").task, final_poses(root, "guided"),
          final_poses(root, "unguided"), *tracking)


if __name__ == "__main__":
  main(Path(sys.argv[1]), Path(sys.argv[2]))
