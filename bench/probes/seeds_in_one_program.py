"""Probe: several seeds' Algorithm 2 epochs as one program (jax.vmap of Trainer._epoch_step over the seeds' states
and epoch keys), against each seed's own compiled epoch.

On a GPU, training processes side by side take turns on the card, while a wider batch in one program is nearly free
(bench/RESULTS.md, 2026-12-21: nine runs' worth of states 1.45× one run's epoch). This checks the first piece of
training seeds in one program on CPU: that the vmapped epoch traces (the epoch's lax.cond between a DAgger and a
sampled batch becomes a select of both under vmap, each seed choosing its own), that each seed's parameters and
metrics after a few epochs equal those of the seed trained alone, and what it costs here.

  python bench/probes/seeds_in_one_program.py [--seeds 2] [--epochs 4] [--set KEY=VALUE ...]

Defaults: a tiny config (|B| = 4, N = 4, K = 1) that compiles in minutes on 2 cores. Prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jp
import numpy as np


def main() -> None:
  ap = argparse.ArgumentParser()
  ap.add_argument("--seeds", type=int, default=2)
  ap.add_argument("--epochs", type=int, default=4)
  ap.add_argument("--plan", default="plans/box_step.npz")
  ap.add_argument("--set", action="append", default=[])
  args = ap.parse_args()
  jax.config.update("jax_enable_x64", True)
  from boxstep_brax.plan import load_plan
  from train.config import TrainConfig
  from train.trainer import get_trainer

  plan = load_plan(args.plan)
  tiny = {"batch_size": 4, "horizon": 4, "solver_iterations": 1, "dagger_stride": 1, "validation_size": 4}
  configs = [TrainConfig.create(overrides=args.set, **tiny, mode="guided", seed=s) for s in range(args.seeds)]
  trainers = [get_trainer(plan, c) for c in configs]

  t0 = time.perf_counter()
  alone, alone_metrics = [], []
  for tr in trainers:
    state, rows = tr.init_state(), []
    for epoch in range(args.epochs):
      state, m = tr.epoch_step(state, epoch)
      rows.append(jax.device_get(m))
    alone.append(jax.device_get(state))
    alone_metrics.append(rows)
  t_alone = time.perf_counter() - t0

  stack = lambda trees: jax.tree_util.tree_map(lambda *x: jp.stack(x), *trees)  # noqa: E731
  batched = jax.jit(jax.vmap(trainers[0]._epoch_step, in_axes=(0, 0, None)))
  t0 = time.perf_counter()
  states = stack([tr.init_state() for tr in trainers])
  keys = jp.stack([tr.epoch_key for tr in trainers])
  together_metrics = []
  for epoch in range(args.epochs):
    states, m = batched(states, keys, epoch)
    together_metrics.append(jax.device_get(m))
  states = jax.device_get(states)
  t_together = time.perf_counter() - t0

  def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))) if a.size else 0.0

  def norm_rel(a, b):  # the difference's norm to the leaf's: parameters near 0 make an element-wise one meaningless
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))

  param_diff = max(norm_rel(jax.tree_util.tree_leaves(states.params)[j][s], leaf)
                   for s in range(args.seeds) for j, leaf in enumerate(jax.tree_util.tree_leaves(alone[s].params)))
  loss_diff = max(rel(together_metrics[e]["loss"][s], alone_metrics[s][e]["loss"])
                  for s in range(args.seeds) for e in range(args.epochs))
  same_kinds = all(bool(together_metrics[e]["dagger"][s]) == bool(alone_metrics[s][e]["dagger"])
                   for s in range(args.seeds) for e in range(args.epochs))
  dtypes = sorted({str(x.dtype) for x in jax.tree_util.tree_leaves(alone[0].params)})
  print(json.dumps({"param_dtypes": dtypes, "seeds": args.seeds, "epochs": args.epochs, "config": tiny | dict(a.split("=", 1) for a in args.set),
                    "max_norm_rel_diff_params": param_diff, "max_rel_diff_loss": loss_diff,
                    "same_batch_kinds": same_kinds,
                    "dagger_epochs": [[bool(m["dagger"]) for m in rows] for rows in alone_metrics],
                    "seconds_alone_with_compiles": round(t_alone, 1),
                    "seconds_together_with_compile": round(t_together, 1),
                    "backend": jax.default_backend()}))


if __name__ == "__main__":
  main()
