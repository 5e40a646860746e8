"""Probe: how far from a checkpoint's parameters does its 15-s outcome from G1 survive?

  python bench/probes/param_sharpness.py RUN [CHECKPOINT] [EPISODES] [DRAWS] [SIGMA ...]

Evaluates the checkpoint's policy (`boxstep eval`'s G1 states, evaluation seed 0, 750 control steps) and then
the same policy with every parameter moved by Gaussian noise of standard deviation SIGMA (absolute, as Adam moves
each parameter by about the learning rate a step), DRAWS draws per SIGMA. Prints the mean final error and the
box and finger end places for each. Why: continuations of one good checkpoint lost its G1 outcome within
60-100 epochs at learning rates from 5e-5 to 2e-4 alike (results/cpu-2026-12-16-past-goal-hold): is the good
outcome a sharp feature of those exact parameters? Defaults: best, 32 episodes, 3 draws, sigmas 1e-3 3e-3 1e-2.
"""

from __future__ import annotations

import collections
import sys
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from boxstep_brax.errors import BoxstepError  # noqa: E402
from eval.evaluate import evaluate_policy  # noqa: E402
from train.checkpoints import load_policy  # noqa: E402


def perturbed(params, sigma: float, key):
  leaves, tree = jax.tree_util.tree_flatten(params)
  keys = jax.random.split(key, len(leaves))
  moved = [np.asarray(p) + sigma * np.asarray(jax.random.normal(k, np.shape(p)), dtype=np.asarray(p).dtype)
           for p, k in zip(leaves, keys)]
  return jax.tree_util.tree_unflatten(tree, moved)


def main(argv: list[str]) -> None:
  if not argv:
    raise SystemExit(__doc__.splitlines()[2].strip())
  run = argv[0]
  which = argv[1] if len(argv) > 1 else "best"
  try:
    episodes = int(argv[2]) if len(argv) > 2 else 32
    draws = int(argv[3]) if len(argv) > 3 else 3
    sigmas = [float(s) for s in argv[4:]] or [1e-3, 3e-3, 1e-2]
  except ValueError as e:
    raise SystemExit(f"param_sharpness: {e}; usage: {__doc__.splitlines()[2].strip()}") from None
  if episodes < 1 or draws < 1 or not all(np.isfinite(s) and s > 0 for s in sigmas):
    raise SystemExit("param_sharpness: EPISODES and DRAWS must be >= 1 and each SIGMA a finite number > 0")
  try:
    params, normalizer, config, plan, epoch = load_policy(run, which)
  except BoxstepError as e:
    raise SystemExit(f"param_sharpness: {e}") from None
  flat = np.concatenate([np.ravel(p) for p in jax.tree_util.tree_leaves(params)])
  print(f"{run} checkpoint {which} (epoch {epoch}), {episodes} G1 episodes, 750 steps; "
        f"parameter rms {np.sqrt(np.mean(flat ** 2)):.3f}")
  print("sigma | draw | error mean (m) | median | boxes floor/short/goal/past | fingers behind/on top/elsewhere")
  key = jax.random.PRNGKey(7)
  for sigma in [0.0] + sigmas:
    for d in range(1 if sigma == 0 else draws):
      key, k = jax.random.split(key)
      p = params if sigma == 0 else perturbed(params, sigma, k)
      m, _, _ = evaluate_policy(p, normalizer, config, plan, episodes=episodes, seed=0)
      boxes = collections.Counter(m["end_place"])
      fingers = collections.Counter(m["finger_place"])
      print(f"{sigma:g} | {d} | {m['position_error_mean']:.3f} | {m['position_error_median']:.3f} | "
            f"{boxes['floor']}/{boxes['short']}/{boxes['goal']}/{boxes['past']} | "
            f"{fingers['behind']}/{fingers['on_top']}/{fingers['elsewhere']}", flush=True)


if __name__ == "__main__":
  main(sys.argv[1:])
