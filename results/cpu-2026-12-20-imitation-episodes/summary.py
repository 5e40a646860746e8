"""The A/B's evaluations, per run: the 256-episode mean, median, success, where the boxes ended, the indices of the
episodes off the goal, and the mean of each block of 64 episodes.  python summary.py (from this directory)"""
import glob
import json
from pathlib import Path

import numpy as np

for path in sorted(glob.glob(str(Path(__file__).parent / "eval256" / "*.json"))):
  d = json.load(open(path))
  e = np.array(d["position_error"])
  blocks = [round(float(e[i:i + 64].mean()), 4) for i in range(0, len(e), 64)]
  print(Path(path).stem, len(e), round(d["position_error_mean"], 4), round(d["position_error_median"], 4),
        d["success_rate"], d["end_place_counts"], "off the goal:", np.where(e >= d["success_threshold"])[0].tolist(),
        "64-episode blocks:", blocks)
