"""Final box poses of 64 G1 episodes at each best checkpoint (the eval JSONs here), drawn over the task.

  python results/cpu-2026-12-16-friction-cosine/final_positions.py
"""
import json
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from boxstep_brax.plan import load_plan  # noqa: E402
from boxstep_brax.render import draw_task  # noqa: E402

HERE = Path(__file__).parent
task = load_plan(HERE / "runs/ff03_ft/plan.npz").task
fig, axes = plt.subplots(2, 1, figsize=(10, 5.2), sharex=True)
for ax, (name, title) in zip(axes, [("ft_best", "ff03_ft, best (epoch 850)"),
                                    ("s1cos_best", "ff03_s1cos, best (epoch 1430)")]):
  r = json.loads((HERE / f"{name}.json").read_text())
  draw_task(ax, task, r["final_box_pose"], box_color="C1", alpha=0.25)
  ax.set_title(f"{title}: {r['episodes']} G1 episodes, error {r['position_error_mean']:.3f} ± "
               f"{r['position_error_std']:.3f} m, {100 * r['success_rate']:.1f} % < 0.05 m", fontsize=9)
  ax.set_aspect("equal")
  ax.set_xlim(-0.5, 3.5)
  ax.set_ylim(-0.05, 1.0)
fig.tight_layout()
fig.savefig(HERE / "final_positions.png", dpi=90)
