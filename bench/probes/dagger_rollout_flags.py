"""Probe: the wall time of one DAgger rollout (Algorithm 2's trajectory of |B| control steps from one state, the
paper's R = 1) at the paper scale's training settings, under the XLA flags of the environment (XLA_FLAGS).

Why: on an H200 (2026-12-21, bench/RESULTS.md) a DAgger epoch at |B| = 1024 took 3.3-3.4 s against 1.05 s for a
sampled one, so the rollout, a sequential scan of one environment, is ~2.3 s: ~2.2 ms a control step, for K = 6
unrolled Newton solves of a two-body contact model at batch one. That is launch-bound, not arithmetic-bound, and
XLA's command buffers (CUDA graphs) are what change launch cost. With seeds trained as one program
(`train_together`) every epoch computes the rollout (vmap turns the cond into a select), so it is most of an epoch.

  JAX_ENABLE_X64=1 [XLA_FLAGS=...] [JAX_PLATFORMS=cpu] python bench/probes/dagger_rollout_flags.py [--seeds 1 3]
      [--repeat 3] [--set KEY=VALUE ...] [--results FILE]

What it times is the trainer's own draw (`Trainer._draw`, what an epoch's first half runs) with dagger_prob = 1,
vmapped over S seeds (`--seeds`, the shape of train_together's epoch; under vmap the draw's cond computes the
cheap sampled batch too), on the default device: `JAX_PLATFORMS=cpu` times it on the host's CPU, as
TrainConfig.batch_draw_device does on an accelerator. Prints one JSON line (the flags, the device, each seed
count's first call and median wall time) and appends it to `--results` (a bench/results.jsonl) if given.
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
  from train.trainer import get_trainer

  plan = load_plan(args.plan)
  paper = get_scale("paper")["train"]
  config = TrainConfig.create(overrides=[*args.set, "dagger_prob=1.0"], **paper, mode="guided", seed=0)
  tr = get_trainer(plan, config)
  state = tr.init_state()

  def one_seed(key, params):
    return tr._draw(params, state.normalizer, key, 0)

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
      states, info = jax.block_until_ready(fn(keys, state.params))
      times.append(time.perf_counter() - t0)
    out[f"seeds{seeds}"] = {"first_call_s": round(compile_s, 2), "median_s": round(statistics.median(times), 4),
                            "times_s": [round(t, 4) for t in times], "kept": [int(k) for k in info["dagger_kept"]],
                            "finite": bool(jp.all(jp.isfinite(states)))}
  print(json.dumps(out), flush=True)
  if args.results:
    sys.path.insert(0, str(Path(__file__).parents[1]))
    import bench_common
    bench_common.RESULTS = Path(args.results)
    bench_common.append_result("python bench/probes/dagger_rollout_flags.py " + " ".join(sys.argv[1:]), out)


if __name__ == "__main__":
  main()
