"""Fig. 2 and Fig. 3 of a paper-scale reproduce directory, redrawn from what it saved, with reproduce's own figure
functions: for a directory still training (its eval/*.json of the columns evaluated so far), or for one drawn
before a change to the figures (2026-12-25: Fig. 2's view stopped widening to one box ten metres off).

Usage, from the repository root, with paper_gpu.tgz unpacked into DIR:
  python results/gpu-h100-2026-12-25-paper/draw_from_results.py DIR/paper_gpu OUT_DIR
Fig. 3 over every run that has begun (its metrics.jsonl); Fig. 2 from the runs' evaluations (DIR/paper_gpu/eval/
KIND_sSEED.json, the final pose of each episode, as reproduce draws it from the rollouts) and the tracking
baselines (baselines.json). The imitation column is drawn once all its seeds are evaluated.
"""
import json
import sys
from pathlib import Path

import numpy as np

from boxstep_brax.plan import load_plan
from eval.figures import figure2, figure3
from train.checkpoints import read_metrics

SEEDS = range(3)


def final_poses(root: Path, kind: str) -> np.ndarray | None:
  paths = [root / "eval" / f"{kind}_s{s}.json" for s in SEEDS]
  if not all(p.is_file() for p in paths):
    return None
  return np.concatenate([np.asarray(json.loads(p.read_text())["final_box_pose"])[:, :3] for p in paths])


def main(root: Path, out: Path) -> None:
  runs = root / "runs"
  histories = {}
  for kind in ("guided", "unguided", "guided_imitation"):
    begun = sorted(p for p in runs.glob(f"{kind}_s*") if (p / "metrics.jsonl").exists())
    if begun:
      histories[kind] = [read_metrics(p) for p in begun]
  figure3(out / "fig3_losses.png", histories)
  baselines = json.loads((root / "baselines.json").read_text())
  tracking = [np.asarray(baselines[k]["final_box_pose"])[0, :3] for k in ("cmgmp_relocation", "cmgmp_no_relocation")]
  figure2(out / "fig2_final_positions.png", load_plan(root / "plan.npz").task, final_poses(root, "guided"),
          final_poses(root, "unguided"), *tracking, imitation=final_poses(root, "guided_imitation"))


if __name__ == "__main__":
  main(Path(sys.argv[1]), Path(sys.argv[2]))
