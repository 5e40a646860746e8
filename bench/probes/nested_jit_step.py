"""What jitting the physics step (boxstep_brax/physics.py) does to the trace and compile of a training epoch.

Traces, lowers and compiles `Trainer.epoch_fn` of the quick scale's guided run (as `eval.reproduce.run_configs`
builds it; float64, K = 6) on plans/box_step.npz, with the env's step either as physics.py has it (`nested`: the
step and its solver iteration are jitted functions, so the program calls one traced step and, inside it, one
traced iteration) or as it was before b269075 (`flat`: the same Python code, every call traced again and inlined).
With `--epochs E` it then runs E epochs and saves the parameters, to compare the two variants' numbers.

  JAX_ENABLE_X64=1 python bench/probes/nested_jit_step.py nested|flat [--epochs E] [--save FILE.npy]

Measured (2026-12-21, session 45, 2 AMD EPYC cores, family 25 model 17, AVX-512; one process at a time, alone on
the cores, in the order flat, nested, flat, nested; by a hand-run script with these two variants' code, which this
file packages): trace 41.0, 24.8, 39.9, 25.2 s; lowering 5.3, 4.3, 4.7, 3.4 s;
XLA compile 117.2, 104.7, 100.6, 110.4 s; 59966 lines of StableHLO flat, 49184 nested. So the nested step traces in
~38 % less time, and XLA compiles the two in the same time within this machine's noise. Earlier that day, with 8
epochs run: the parameters after them equal to the bit, and 5 epochs in 5.34 s flat, 5.41 s nested. This file itself,
run once each at 18:08-18:14 UTC: nested trace 27.2 s, lower 4.0 s, XLA compile 104.7 s; flat 40.3, 5.2 and 107.0 s.
"""

import argparse
import os
import sys
import time

sys.path[:0] = [os.path.join(os.path.dirname(__file__), "..", ".."), os.path.join(os.path.dirname(__file__), "..")]

import jax  # noqa: E402
import numpy as np  # noqa: E402
from mujoco import mjx  # noqa: E402

import boxstep_brax.env as env_module  # noqa: E402
from boxstep_brax import load_plan  # noqa: E402
from boxstep_brax.physics import DEFAULT_SOLVER_ITERATIONS  # noqa: E402
from compile_bench import epoch_compile_times  # noqa: E402
from eval.reproduce import run_configs  # noqa: E402
from eval.scales import get_scale  # noqa: E402
from train.trainer import Trainer  # noqa: E402

PLAN = os.path.join(os.path.dirname(__file__), "..", "..", "plans", "box_step.npz")


def flat_step(sys_, data, solver_iterations=DEFAULT_SOLVER_ITERATIONS):
  """physics.unrolled_step before b269075: plain Python, traced again wherever it is called."""
  data = mjx.forward(sys_, data)
  for _ in range(solver_iterations - 1):
    data = mjx.solve(sys_, data.replace(qacc_warmstart=data.qacc))
  return mjx.euler(sys_, data)


def main():
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("variant", choices=["nested", "flat"])
  parser.add_argument("--epochs", type=int, default=0)
  parser.add_argument("--save", help="where to save the parameters after the epochs (.npy)")
  args = parser.parse_args()
  if args.variant == "flat":
    env_module.unrolled_step = flat_step
  trainer = Trainer(load_plan(PLAN), run_configs(get_scale("quick"))["guided", 0])
  state = trainer.init_state()
  (trace_s, lower_s, compile_s), lowered, compiled = epoch_compile_times(trainer, state)
  print(f"{args.variant}: trace {trace_s:.1f} s, lower {lower_s:.1f} s ({len(lowered.as_text().splitlines())} "
        f"lines), XLA compile {compile_s:.1f} s", flush=True)
  if args.epochs:
    t0 = time.perf_counter()
    for epoch in range(args.epochs):
      state, metrics = compiled(state, trainer.epoch_key, epoch)
    jax.block_until_ready(state)
    print(f"{args.variant}: {args.epochs} epochs in {time.perf_counter() - t0:.2f} s (the first's call included), "
          f"last loss {float(metrics['loss'])!r}")
    if args.save:
      np.save(args.save, np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(state.params)]))


if __name__ == "__main__":
  main()
