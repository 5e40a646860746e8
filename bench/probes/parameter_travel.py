"""Probe: how far have a run's parameters moved from its own initialisation?

  python bench/probes/parameter_travel.py RUN [RUN ...]

For each run, θ_0 is the trainer's initial parameters (its config's seed and init scale, rebuilt, not read from
a checkpoint) and θ the best and latest checkpoints'. Prints |θ_0|, |θ − θ_0| and the largest and median
|Δθ_i|, beside lr × epochs, about as far as Adam can move one parameter in that many epochs (each of its steps
moves a parameter by about the learning rate at most, the gradient's size aside).
"""
import sys

import jax
import numpy as np
from jax.flatten_util import ravel_pytree

jax.config.update("jax_enable_x64", True)
from train.checkpoints import load_policy  # noqa: E402
from train.trainer import Trainer  # noqa: E402


def flat(tree):
  return np.asarray(ravel_pytree(tree)[0])


for run in sys.argv[1:]:
  _, _, config, plan, _ = load_policy(run, "latest")
  theta0 = flat(Trainer(plan, config).init_state().params)
  print(f"{run}: |θ_0| = {np.linalg.norm(theta0):.3f} ({theta0.size} parameters, init_scale {config.init_scale}, "
        f"lr {config.learning_rate})")
  for which in ("best", "latest"):
    params, _, _, _, epoch = load_policy(run, which)
    d = flat(params) - theta0
    print(f"  {which} (epoch {epoch}): |θ| = {np.linalg.norm(flat(params)):.3f}, |θ − θ_0| = {np.linalg.norm(d):.3f}, "
          f"largest |Δθ_i| {np.abs(d).max():.4f}, median {np.median(np.abs(d)):.4f} "
          f"(lr × epochs = {config.learning_rate * (epoch + 1):.3f})")
