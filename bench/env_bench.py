"""Env throughput on this machine: BoxStepEnv.step (K-iteration unrolled solver) against bare mjx.step.

Both are stepped batched (vmap) inside one jit'd scan, side by side in one run; the ratio is the cost of
the env layer plus the unrolled solver relative to MJX's own (non-differentiable, converging) step.
Appends a line to bench/results.jsonl.

  python bench/env_bench.py [--batch 1024] [--steps 100] [--solver-iterations 6]
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jp
from mujoco import mjx

from boxstep_brax import BoxStepEnv
from boxstep_brax.model import mj_model

from bench_common import append_result, hardware


def time_fn(fn, *args, repeats=3):
  t0 = time.perf_counter()
  jax.block_until_ready(fn(*args))
  compile_s = time.perf_counter() - t0
  best = float("inf")
  for _ in range(repeats):
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    best = min(best, time.perf_counter() - t0)
  return compile_s, best


def main():
  ap = argparse.ArgumentParser()
  ap.add_argument("--batch", type=int, default=1024)
  ap.add_argument("--steps", type=int, default=100, help="control steps per timed rollout")
  ap.add_argument("--solver-iterations", type=int, default=6)
  args = ap.parse_args()

  env = BoxStepEnv(solver_iterations=args.solver_iterations)
  s0 = env.start_state()
  push = jp.array([0.3, 0.0, 0.0])

  def env_rollout(states):
    def body(st, _):
      return jax.vmap(env.step, in_axes=(0, None))(st, push), None
    return jax.lax.scan(body, jax.vmap(env.reset_to)(states), None, length=args.steps)[0].obs

  # Bare MJX: the same model at MuJoCo's default solver settings (a while-loop solver, not differentiable).
  mx = mjx.put_model(mj_model(env.task, iterations=100, ls_iterations=50))
  n_sim = args.steps * env.task.control_substeps

  def bare_rollout(states):
    d0 = mjx.make_data(mx)
    ds = jax.vmap(lambda s: mjx.forward(mx, d0.replace(qpos=s[:6], qvel=s[6:])))(states)
    ctrl = push * env._action_scale

    def body(d, _):
      return jax.vmap(lambda d: mjx.step(mx, d.replace(ctrl=ctrl)))(d), None
    return jax.lax.scan(body, ds, None, length=n_sim)[0].qpos

  states = jp.tile(s0, (args.batch, 1))
  env_c, env_t = time_fn(jax.jit(env_rollout), states)
  bare_c, bare_t = time_fn(jax.jit(bare_rollout), states)
  env_sps = args.batch * args.steps / env_t
  bare_sps = args.batch * args.steps / bare_t
  figures = {
      "batch": args.batch, "control_steps": args.steps, "solver_iterations": args.solver_iterations,
      "env_steps_per_s": round(env_sps), "bare_mjx_env_steps_per_s": round(bare_sps),
      "ratio_env_over_bare": round(env_sps / bare_sps, 3),
      "env_compile_s": round(env_c, 1), "bare_compile_s": round(bare_c, 1),
      "note": "env step = control step = %d simulator steps" % env.task.control_substeps,
  }
  print(figures)
  append_result("bench/env_bench.py --batch %d --steps %d --solver-iterations %d"
                % (args.batch, args.steps, args.solver_iterations), figures)


if __name__ == "__main__":
  main()
