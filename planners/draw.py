"""A picture of a plan: floor and step, box outlines at intervals, finger positions, relocations."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from boxstep_brax.plan import Plan
from planners import geometry as geo


def draw_plan(plan: Plan, path: str | os.PathLike, outlines: int = 24) -> Path:
  """Writes a PNG (matplotlib, Agg backend) of the plan to `path`."""
  import matplotlib
  matplotlib.use("Agg", force=True)
  import matplotlib.pyplot as plt
  from matplotlib.patches import Circle, Polygon

  task = plan.task
  a, r = task.box_half, task.finger_radius
  x_min, x_max, _ = task.workspace
  fig, ax = plt.subplots(figsize=(11, 3.6), dpi=110)
  ax.add_patch(Polygon([[x_min, 0], [task.step_x, 0], [task.step_x, task.step_height],
                        [task.step_end, task.step_height], [task.step_end, 0], [x_max, 0], [x_max, -0.1],
                        [x_min, -0.1]], closed=True, color="0.75", zorder=0))
  shown = np.unique(np.concatenate([np.linspace(0, len(plan) - 1, outlines).round().astype(int),
                                    np.flatnonzero(plan.relocation)]))
  colours = plt.cm.viridis(np.linspace(0, 1, len(plan)))
  for k in shown:
    corners = geo.box_corners(plan.box[k], a)
    ax.add_patch(Polygon(corners, closed=True, fill=False, lw=1.0, color=colours[k]))
    ax.add_patch(Circle(plan.finger[k, :2], r, color=colours[k], alpha=0.6))
  ax.plot(plan.box[:, 0], plan.box[:, 1], "-", color="0.3", lw=0.8, label="box centre")
  ax.plot(plan.finger[:, 0], plan.finger[:, 1], ":", color="tab:orange", lw=0.8, label="finger")
  reloc = np.flatnonzero(plan.relocation)
  if len(reloc):
    ax.plot(plan.finger[reloc, 0], plan.finger[reloc, 1], "x", color="red", ms=9, mew=2,
            label=f"relocation ({len(reloc)})")
  goal = np.asarray(task.goal_pose, dtype=float)
  ax.add_patch(Polygon(geo.box_corners(goal, a), closed=True, fill=False, ls="--", color="green", lw=1.5))
  ax.add_patch(Circle(goal[:2], task.goal_threshold, fill=False, color="green"))
  ax.set_aspect("equal")
  lo = min(plan.box[:, 0].min(), plan.finger[:, 0].min()) - 2 * a
  hi = max(plan.box[:, 0].max(), goal[0]) + 2 * a
  ax.set_xlim(lo, hi)
  ax.set_ylim(-0.1, max(plan.box[:, 1].max(), goal[1]) + 2 * a)
  ax.set_xlabel("x (m)")
  ax.set_ylabel("z (m)")
  ax.set_title(f"CMGMP plan, seed {plan.seed}: {len(plan)} states, {plan.t[-1]:.2f} s")
  ax.legend(loc="upper left", fontsize=8)
  fig.tight_layout()
  path = Path(path)
  fig.savefig(path)
  plt.close(fig)
  return path
