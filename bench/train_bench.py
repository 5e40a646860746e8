"""Trainer throughput against its limit: one guided training epoch vs bare jax.grad of an MJX rollout.

Side by side in one run, same batch |B|, horizon N, policy, solver iterations and precision:
  epoch:    `Trainer.epoch_fn`, the epoch as one program — Algorithm 2's batch (DAgger rollout or Algorithm 1
            samples), the plan-conditioned reward, forward + backward through MJX, clipping, Adam, NaN guard
            (on an accelerator a run draws its batch on the host instead, TrainConfig.batch_draw_device: this
            times the batch drawn on the device, whatever that setting);
  baseline: `jax.grad` of the mean of a plain quadratic cost over a vmapped N-step rollout of the same
            policy through the same unrolled MJX step, from fixed initial states.
env-steps/s counts |B|·N control steps per epoch (each = task.control_substeps simulator steps). The ratio
epoch/baseline is the efficiency of everything the trainer adds to differentiable simulation.

An epoch is a DAgger epoch (probability ε) or a sampled one, and the two cost differently (a DAgger batch
first rolls the policy out for |B|/R·stride steps): the epochs are timed one by one after the first (the
compile), each kind's median is reported, and the epoch time is their ε-weighted mean, what a long run
averages. At least `--epochs` epochs are timed, more if one kind has none yet. Each row is appended to
bench/results.jsonl as it is measured.
`--remat 0 1` times the epoch without and with `jax.checkpoint` on each control step (TrainConfig.remat_steps);
the baseline's rollout gets the same, so that each ratio compares like with like (rows of one |B| side by side
give the cost of the recomputation). Each row also has the memory XLA plans for the compiled epoch and
baseline (`memory_analysis()`: temporaries, the stored forward pass among them), which decides the largest |B|; a
batch that does not fit on the device gives a row that says so instead of ending the sweep.

  python bench/train_bench.py [--batch 64 256] [--horizon 32] [--epochs 12] [--dagger-rollouts 1 32]
                              [--dagger-stride 1] [--remat 0 1] [--float32]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jp
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_common import append_result, hardware  # noqa: E402


def timed(fn, repeats):
  """(first call incl. compile, best of `repeats` later calls) in seconds; fn() must block."""
  t0 = time.perf_counter()
  fn()
  first = time.perf_counter() - t0
  best = float("inf")
  for _ in range(repeats):
    t0 = time.perf_counter()
    fn()
    best = min(best, time.perf_counter() - t0)
  return first, best


def temp_bytes(compiled) -> int | None:
  """XLA's planned temporary memory of a compiled function, or None where the backend does not say."""
  analysis = compiled.memory_analysis()
  return None if analysis is None else int(analysis.temp_size_in_bytes)


def bench_one(plan, repeats, epochs, *, batch, horizon, float64, dagger_rollouts, dagger_stride, remat_steps):
  """The row's figures for one setting (the keyword arguments, which main() records beside them)."""
  from boxstep_brax.sampler import sample_states
  from train import networks
  from train.config import TrainConfig
  from train.trainer import Trainer

  config = TrainConfig(batch_size=batch, horizon=horizon, validation_size=min(batch, 32), float64=float64,
                       dagger_rollouts=dagger_rollouts, dagger_stride=dagger_stride,
                       remat_steps=remat_steps)
  trainer = Trainer(plan, config)
  state = trainer.init_state()
  times = {True: [], False: []}
  t0 = time.perf_counter()
  # Compiled ahead of time (the first epoch's time still includes it) so that its memory plan can be read.
  # Lowered with a Python int for the epoch, as the trainer passes one.
  epoch_step = trainer.epoch_fn.lower(state, trainer.epoch_key, 0).compile()
  # At least `epochs` timed epochs, and more until each kind has one (which kind an epoch is, is random: a
  # short sweep of one kind lost a GPU call's figures).
  epoch = 0
  while epoch <= epochs or not (times[True] and times[False]):
    if epoch > 10 * epochs + 10:
      raise SystemExit(f"{epoch} epochs and still all of one kind: is dagger_prob 0 or 1?")
    state, m = epoch_step(state, trainer.epoch_key, epoch)
    jax.block_until_ready(m["loss"])
    t1 = time.perf_counter()
    if epoch == 0:
      epoch_first = t1 - t0
    else:
      times[bool(m["dagger"])].append(t1 - t0)
    t0 = t1
    epoch += 1
  dagger_t, sampled_t = float(np.median(times[True])), float(np.median(times[False]))
  epoch_t = config.dagger_prob * dagger_t + (1 - config.dagger_prob) * sampled_t

  env = trainer.env.unwrapped
  states = sample_states(jax.random.PRNGKey(1), trainer.regions, plan.task, "G1", batch)
  goal = jp.asarray(plan.task.goal_pose[:2])

  def bare_loss(params):
    def rollout(x0):
      def body(s, _):
        s = env.step(s, networks.apply_policy(params, s.obs))
        return s, jp.sum((s.obs[:2] - goal) ** 2) + 0.1 * jp.sum(s.obs[6:] ** 2)
      if remat_steps:
        body = jax.checkpoint(body, prevent_cse=False)
      return jp.mean(jax.lax.scan(body, env.reset_to(x0, forward=False), None, length=horizon)[1])
    return jp.mean(jax.vmap(rollout)(states))

  params = state.params
  t0 = time.perf_counter()
  bare_grad = jax.jit(jax.grad(bare_loss)).lower(params).compile()
  bare_compile = time.perf_counter() - t0

  def run_bare():
    jax.block_until_ready(bare_grad(params))

  bare_first, bare_t = timed(run_bare, repeats)
  bare_first += bare_compile
  steps = batch * horizon
  return {
      "epoch_temp_bytes": temp_bytes(epoch_step), "bare_temp_bytes": temp_bytes(bare_grad),
      "dagger_epoch_s": round(dagger_t, 4), "sampled_epoch_s": round(sampled_t, 4),
      "epochs_timed": {"dagger": len(times[True]), "sampled": len(times[False])},
      "epoch_env_steps_per_s": round(steps / epoch_t), "bare_grad_env_steps_per_s": round(steps / bare_t),
      "ratio": round(bare_t / epoch_t, 3), "epoch_s": round(epoch_t, 4), "bare_s": round(bare_t, 4),
      "epoch_first_call_s": round(epoch_first, 1), "bare_first_call_s": round(bare_first, 1),
  }


def main():
  ap = argparse.ArgumentParser()
  ap.add_argument("--batch", type=int, nargs="+", default=[64])
  ap.add_argument("--horizon", type=int, default=32)
  ap.add_argument("--repeats", type=int, default=5, help="timed calls of the bare gradient (best of)")
  ap.add_argument("--epochs", type=int, default=12, help="timed epochs after the first (each kind's median)")
  ap.add_argument("--dagger-rollouts", type=int, nargs="+", default=[1],
                  help="R: a DAgger batch is R rollouts side by side (1: the paper's one rollout)")
  ap.add_argument("--dagger-stride", type=int, default=1)
  ap.add_argument("--remat", type=int, nargs="+", choices=(0, 1), default=[0],
                  help="1: jax.checkpoint on each control step of the epoch's rollouts (TrainConfig.remat_steps)")
  ap.add_argument("--float32", action="store_true", help="float32 (default: float64, the trainer's default)")
  ap.add_argument("--plan", help="plan file (default: plan seed 0 now)")
  ap.add_argument("--no-record", action="store_true")
  args = ap.parse_args()
  float64 = not args.float32
  jax.config.update("jax_enable_x64", float64)

  from boxstep_brax.plan import load_plan
  if args.plan:
    plan = load_plan(args.plan)
  else:
    from planners.cmgmp import plan_motion
    plan = plan_motion(seed=0).plan
  print(f"hardware: {hardware()}")
  for b in args.batch:
    for r in args.dagger_rollouts:
      if b % r:
        raise SystemExit(f"--dagger-rollouts {r} must divide --batch {b}")
      for remat in args.remat:
        setting = {"batch": b, "horizon": args.horizon, "float64": float64, "dagger_rollouts": r,
                   "dagger_stride": args.dagger_stride, "remat_steps": bool(remat)}
        try:
          row = {**setting, **bench_one(plan, args.repeats, args.epochs, **setting)}
        except jax.errors.JaxRuntimeError as e:
          if "RESOURCE_EXHAUSTED" not in str(e):
            raise
          row = {**setting, "error": "out of device memory: " + str(e).splitlines()[0][:300]}
        print(row, flush=True)
        # One line a row, as it comes: a sweep cut off by a device call's time limit keeps what it measured.
        if not args.no_record:
          append_result("bench/train_bench.py " + " ".join(sys.argv[1:]), {"runs": [row]})


if __name__ == "__main__":
  main()
