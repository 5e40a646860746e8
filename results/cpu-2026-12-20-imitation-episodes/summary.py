"""The A/B's evaluations, per run: the 256-episode mean, median, success, where the boxes ended, the indices of the
episodes off the goal, and the mean of each block of 64 episodes; then, for session 36's runs (one machine), the
starts each arm's imitation chose and the pairs of arms that share their iterations; then where session 37's run
of arm a, seed 0 (a third machine) parts from session 36's.  python summary.py (from this directory)"""
import glob
import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent

for folder in ("eval256", "eval256_session36", "eval256_session37"):
  print(folder)
  for path in sorted(glob.glob(str(HERE / folder / "*.json"))):
    d = json.load(open(path))
    e = np.array(d["position_error"])
    blocks = [round(float(e[i:i + 64].mean()), 4) for i in range(0, len(e), 64)]
    print(" ", Path(path).stem, len(e), round(d["position_error_mean"], 4), round(d["position_error_median"], 4),
          d["success_rate"], d["end_place_counts"], "off the goal:",
          np.where(e >= d["success_threshold"])[0].tolist(), "64-episode blocks:", blocks)


def iterations(run, folder="runs_session36"):
  return [json.loads(line) for line in open(HERE / folder / run / "imitation.jsonl")]


print("runs_session36: the start (iteration, its validation error) and the arm means over seeds")
for arm in "abcd":
  starts, means, off = [], [], 0
  for seed in range(3):
    rows = iterations(f"{arm}_s{seed}")
    best = min(rows, key=lambda r: r["validation_final_error"])
    starts.append((best["iteration"], round(best["validation_final_error"], 4)))
    d = json.load(open(HERE / "eval256_session36" / f"{arm}_s{seed}.json"))
    means.append(d["position_error_mean"])
    off += int(np.sum(np.array(d["position_error"]) >= d["success_threshold"]))
  print(f"  {arm}: starts {starts}; {np.mean(means):.4f} ± {np.std(means):.4f} m, {off} of 768 off the goal")
# a and d imitate with 32 episodes, c and b with 128: the iterations of a pair are the same (the validation states
# only choose among them), which their fit losses show.
for x, y in (("a", "d"), ("c", "b")):
  same = all([r["fit_loss"] for r in iterations(f"{x}_s{s}")] == [r["fit_loss"] for r in iterations(f"{y}_s{s}")]
             for s in range(3))
  print(f"  {x} and {y}: the same fit losses at every iteration and seed: {same}")
# The same config, code and package versions on three machines: the first iteration at which each pair differs,
# in its fit loss (the fit to the labelled states) and in its validation rollouts (the fitted policy's).
runs = {"session 35": iterations("a_s0", "runs"), "session 36": iterations("a_s0"),
        "session 37": iterations("a_s0", "runs_session37")}
for x, y in (("session 36", "session 37"), ("session 35", "session 37")):
  for key in ("fit_loss", "validation_final_error"):
    differ = [r["iteration"] for r, q in zip(runs[x], runs[y]) if r[key] != q[key]]
    print(f"  a_s0, {x} against {y}: {key} first differs at iteration {differ[0] if differ else None}")
