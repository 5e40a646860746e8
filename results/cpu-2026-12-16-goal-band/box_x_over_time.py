"""Box x over 30 s of a policy's rollouts from G1 and from G2 states, with the goal: whether the boxes stop there.

  python results/cpu-2026-12-16-goal-band/box_x_over_time.py RUN[:CHECKPOINT] ...

Each RUN's checkpoint (best unless named: latest or an epoch), 16 episodes from each region (evaluation seed 0, the states `boxstep eval` uses),
1500 control steps. Writes box_x_over_time.png here (CPU: about a minute a run after a minute of compiling).
"""
import sys
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from eval.evaluate import evaluate_policy  # noqa: E402
from train.checkpoints import load_policy  # noqa: E402

HERE = Path(__file__).parent
runs = sys.argv[1:]
if not runs:
  sys.exit("usage: box_x_over_time.py RUN[:CHECKPOINT] ...")
fig, axes = plt.subplots(len(runs), 2, figsize=(10, 2.6 * len(runs)), sharex=True, sharey=True, squeeze=False)
for row, spec in zip(axes, runs):
  run, _, which = spec.partition(":")
  params, normalizer, config, plan, epoch = load_policy(run, which or "best")
  t = np.arange(1, 1501) * plan.task.control_dt
  for ax, region in zip(row, ("G1", "G2")):
    metrics, _, traj = evaluate_policy(params, normalizer, config, plan, episodes=16, seed=0, horizon=1500,
                                       region=region)
    ax.plot(t, traj[:, :, 0].T, color="C1", lw=0.8, alpha=0.7)
    ax.axhline(plan.task.goal_pose[0], color="g", ls="--", lw=1, label="goal x")
    ax.axhline(plan.task.step_x, color="0.5", ls=":", lw=1, label="riser")
    ax.axvline(15.0, color="k", lw=0.6, alpha=0.5)
    ax.set_title(f"{Path(run).name} (epoch {epoch}), from {region}: {metrics['moving_at_end']} of 16 moving at "
                 f"30 s", fontsize=8)
    ax.set_ylabel("box x (m)")
for ax in axes[-1]:
  ax.set_xlabel("time (s); the evaluation's 15 s marked")
axes[0][0].legend(fontsize=7, loc="lower right")
fig.tight_layout()
fig.savefig(HERE / "box_x_over_time.png", dpi=85)
print(HERE / "box_x_over_time.png")
