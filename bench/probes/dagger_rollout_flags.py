"""Probe: the wall time of one DAgger rollout (Algorithm 2's trajectory of |B| control steps from one state, the
paper's R = 1) at the paper scale's training settings, under the XLA flags of the environment (XLA_FLAGS).

Why: on an H200 (2026-12-21, bench/RESULTS.md) a DAgger epoch at |B| = 1024 took 3.3-3.4 s against 1.05 s for a
sampled one, so the rollout, a sequential scan of one environment, is ~2.3 s: ~2.2 ms a control step, for K = 6
unrolled Newton solves of a two-body contact model at batch one. That is launch-bound, not arithmetic-bound, and
XLA's command buffers (CUDA graphs) are what change launch cost. With seeds trained as one program
(`train_together`) every epoch computes the rollout (vmap turns the cond into a select), so it is most of an epoch.

  JAX_ENABLE_X64=1 XLA_FLAGS=... python bench/probes/dagger_rollout_flags.py [--rollouts 1 3] [--repeat 3]
      [--set KEY=VALUE ...] [--results FILE]

Prints one JSON line: the flags, the compile time and the median wall time of each rollout count (R rollouts of
|B|/R steps each are vmapped; `--seeds S` vmaps S seeds' single rollouts, the shape of train_together's epoch),
and appends it to `--results` (a bench/results.jsonl) if given.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jp


def main() -> None:
  ap = argparse.ArgumentParser()
  ap.add_argument("--plan", default="plans/box_step.npz")
  ap.add_argument("--seeds", type=int, nargs="+", default=[1, 3], help="seed counts to vmap the rollout over")
  ap.add_argument("--repeat", type=int, default=3)
  ap.add_argument("--set", action="append", default=[])
  ap.add_argument("--results", help="a results file to append the row to (bench/results.jsonl's format)")
  args = ap.parse_args()
  from boxstep_brax.plan import load_plan
  from eval.scales import get_scale
  from train.config import TrainConfig
  from train.reset import dagger_batch
  from train.trainer import get_trainer

  plan = load_plan(args.plan)
  paper = get_scale("paper")["train"]
  config = TrainConfig.create(overrides=args.set, **paper, mode="guided", seed=0)
  tr = get_trainer(plan, config)
  g = jp.asarray(tr.regions.interval("G"))
  state = tr.init_state()

  def one_seed(key, params):
    policy = tr.policy_fn(params, state.normalizer)
    return dagger_batch(key, tr.env.unwrapped, policy, g, config.batch_size, tr.task, config.dagger_stride,
                        config.dagger_rollouts, tr.sampler)

  out = {"xla_flags": os.environ.get("XLA_FLAGS", ""), "device": str(jax.devices()[0]),
         "batch_size": config.batch_size, "solver_iterations": config.solver_iterations,
         "float64": bool(jax.config.jax_enable_x64), "dagger_rollouts": config.dagger_rollouts}
  for seeds in args.seeds:
    fn = jax.jit(jax.vmap(one_seed, in_axes=(0, None)))
    keys = jax.random.split(jax.random.PRNGKey(0), seeds)
    t0 = time.perf_counter()
    jax.block_until_ready(fn(keys, state.params))
    compile_s = time.perf_counter() - t0
    times = []
    for r in range(args.repeat):
      keys = jax.random.split(jax.random.PRNGKey(r + 1), seeds)
      t0 = time.perf_counter()
      states, kept = jax.block_until_ready(fn(keys, state.params))
      times.append(time.perf_counter() - t0)
    out[f"seeds{seeds}"] = {"first_call_s": round(compile_s, 2), "median_s": round(statistics.median(times), 4),
                            "times_s": [round(t, 4) for t in times], "kept": [int(k) for k in kept],
                            "finite": bool(jp.all(jp.isfinite(states)))}
  print(json.dumps(out), flush=True)
  if args.results:
    sys.path.insert(0, str(Path(__file__).parents[1]))
    import bench_common
    bench_common.RESULTS = Path(args.results)
    bench_common.append_result("python bench/probes/dagger_rollout_flags.py " + " ".join(sys.argv[1:]), out)


if __name__ == "__main__":
  main()
