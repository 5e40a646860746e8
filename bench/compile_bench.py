"""Compile time of the training epoch: tracing, lowering and XLA compilation, per solver iteration count
(and with and without `remat_steps`; and with the rollouts' reset running `mjx.forward`, as before 2026-12-20,
or not, as the trainer does now: `BoxStepEnv.reset_to(x, forward=False)`).

Measured in one process for each K, from a built Trainer to a compiled `epoch_step` (the one function that
serves DAgger and sampled epochs), and then the time to load the same executable from JAX's persistent
compilation cache in a fresh process (what a resumed run, or a second run with the same settings, pays).

  python bench/compile_bench.py [--solver-iterations 1 6] [--remat 0 1] [--reset-forward 0 1] [--batch 4]
                                [--horizon 4] [--float32]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(Path(__file__).parent)]


def epoch_compile_times(trainer, state):
  """((trace, lower, XLA compile) seconds, the lowered program, the compiled one) of `trainer.epoch_fn` at `state`:
  JAX's three stages of a first call, each timed alone."""
  t0 = time.perf_counter()
  traced = trainer.epoch_fn.trace(state, trainer.epoch_key, 0)
  t1 = time.perf_counter()
  lowered = traced.lower()
  t2 = time.perf_counter()
  compiled = lowered.compile()
  return (t1 - t0, t2 - t1, time.perf_counter() - t2), lowered, compiled


def measure(k: int, batch: int, horizon: int, float64: bool, plan_file: str | None, remat: bool,
            reset_forward: bool) -> dict:
  """In this process: seconds to trace, lower and compile the epoch function."""
  import jax

  from boxstep_brax import BoxStepEnv
  from boxstep_brax.plan import load_plan
  from planners.cmgmp import default_plan
  from train.config import TrainConfig
  from train.trainer import Trainer

  if reset_forward:  # the trainer's rollouts as they started before: every reset with its forward pass
    reset_to = BoxStepEnv.reset_to
    BoxStepEnv.reset_to = lambda self, x, forward=True: reset_to(self, x, forward=True)
  plan = load_plan(plan_file) if plan_file else default_plan().plan
  config = TrainConfig(batch_size=batch, horizon=horizon, validation_size=batch, solver_iterations=k,
                       float64=float64, remat_steps=remat)
  with jax.enable_x64(float64):
    trainer = Trainer(plan, config)
    state = trainer.init_state()
    (trace_s, lower_s, compile_s), lowered, compiled = epoch_compile_times(trainer, state)
    jax.block_until_ready(compiled(state, trainer.epoch_key, 0))
  return {"trace_s": round(trace_s, 1), "lower_s": round(lower_s, 1), "compile_s": round(compile_s, 1),
          "stablehlo_mb": round(len(lowered.as_text()) / 1e6, 1)}


def main() -> None:
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--solver-iterations", type=int, nargs="+", default=[1, 6])
  p.add_argument("--remat", type=int, nargs="+", choices=[0, 1], default=[0],
                 help="remat_steps settings to measure for each K (0 off, 1 on)")
  p.add_argument("--reset-forward", type=int, nargs="+", choices=[0, 1], default=[0],
                 help="1: the rollouts' resets run mjx.forward (the trainer's before 2026-12-20); 0: not (now)")
  p.add_argument("--batch", type=int, default=4)
  p.add_argument("--horizon", type=int, default=4)
  p.add_argument("--float32", action="store_true")
  p.add_argument("--plan", help="plan file (default: plan seed 0 now)")
  p.add_argument("--child", type=int, help=argparse.SUPPRESS)
  p.add_argument("--child-remat", type=int, default=0, help=argparse.SUPPRESS)
  p.add_argument("--child-reset-forward", type=int, default=0, help=argparse.SUPPRESS)
  args = p.parse_args()
  float64 = not args.float32
  if args.child is not None:
    print(json.dumps(measure(args.child, args.batch, args.horizon, float64, args.plan,
                             bool(args.child_remat), bool(args.child_reset_forward))))
    return

  from bench_common import append_result, hardware
  rows = []
  for k, remat, forward in ((k, r, f) for k in args.solver_iterations for r in args.remat for f in args.reset_forward):
    with tempfile.TemporaryDirectory() as cache:
      env = dict(os.environ, JAX_COMPILATION_CACHE_DIR=cache, JAX_PERSISTENT_CACHE_ENABLE_XLA_CACHES="none")
      cmd = [sys.executable, __file__, "--child", str(k), "--child-remat", str(remat), "--child-reset-forward",
             str(forward), "--batch", str(args.batch), "--horizon", str(args.horizon)]
      cmd += ["--float32"] if args.float32 else []
      cmd += ["--plan", args.plan] if args.plan else []
      # Fresh processes: the first compiles and fills the cache, the second loads from it.
      cold, warm = (json.loads(subprocess.run(cmd, env=env, cwd=ROOT, check=True, capture_output=True,
                                              text=True).stdout.strip().splitlines()[-1]) for _ in range(2))
    rows.append({"solver_iterations": k, "remat_steps": bool(remat), "reset_forward": bool(forward), **cold,
                 "cached_compile_s": warm["compile_s"], "cached_trace_s": warm["trace_s"]})
    print(json.dumps(rows[-1]), flush=True)
  command = "python bench/compile_bench.py " + " ".join(sys.argv[1:])
  append_result(command.strip(), {"batch": args.batch, "horizon": args.horizon, "float64": float64, "rows": rows})
  print(f"hardware: {hardware()}")


if __name__ == "__main__":
  main()
