"""Brax PPO on the box-over-step task: the model-free baseline of issue 8's time-to-solve.

PPO trains on the same MJX env as APG with the reward of eq. (1) under the unguided weights (goal term
w_og = 30, velocity and contact terms; no plan), its episodes starting from Algorithm 1's G1 states, as
guided training's do. Every evaluation, the deterministic policy is rolled out from the fixed G1 validation
states `boxstep eval` uses (seed 0) for 750 control steps (15 s), and the final box error is measured with
eval's own metric; the wall time from the start of this process to the first evaluation at or under the
target (the paper's guided 0.0305 m) is the time to solve. The run ends at its step count or its wall
budget, whichever comes first, and appends one row to bench/results.jsonl.

  python bench/ppo_baseline.py --plan plans/box_step.npz [--budget-s 1800] [--timesteps 20_000_000]
      [--num-envs 256] [--learning-rate 3e-4] [--entropy-cost 1e-3] [--reward-scaling 0.01] [--seed 0]

Compatibility: Brax 0.14.2's `ppo.train` replicates its training state with `jax.device_put_replicated`,
which JAX 0.10 removed. `install_device_put_replicated` puts back a function of the same meaning (a leading
axis of one copy per device, sharded over the devices) built on `jax.device_put` with a sharding, and only
when JAX lacks it. Nothing else in the project uses it; our trainer does not go through Brax's.

Brax's AutoResetWrapper (which `ppo.train` applies) restarts each of the `num_envs` envs from the state its
first reset drew: PPO sees `num_envs` fixed G1 starts, as it would with any Brax env.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jp
import numpy as np
from brax.envs.base import State, Wrapper
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from boxstep_brax.env import BoxStepEnv, run_policy
from boxstep_brax.errors import BoxstepError
from boxstep_brax.loss import UNGUIDED
from boxstep_brax.plan import load_plan
from boxstep_brax.reward import PlanRewardWrapper
from boxstep_brax.sampler import sample_states, sampling_regions
from eval.evaluate import validation_states
from eval.rollout import DEFAULT_HORIZON, final_metrics

from bench_common import append_result, hardware

PAPER_GUIDED_ERROR = 0.0305  # Table 3, guided: the error the time to solve is measured to


def install_device_put_replicated() -> bool:
  """Gives JAX back `device_put_replicated` (removed in 0.10) for Brax 0.14.2's PPO; True if installed."""
  if hasattr(jax, "device_put_replicated"):
    return False

  def device_put_replicated(x, devices):
    sharding = NamedSharding(Mesh(np.array(devices), ("devices",)), PartitionSpec("devices"))
    return jax.tree_util.tree_map(lambda a: jax.device_put(jp.stack([jp.asarray(a)] * len(devices)), sharding), x)

  jax.device_put_replicated = device_put_replicated
  return True


class G1Starts(Wrapper):
  """`reset(rng)` starts at an Algorithm 1 sample from G1 (the box on the floor before the step)."""

  def __init__(self, env: PlanRewardWrapper, plan):
    super().__init__(env)
    self._regions = sampling_regions(plan, env.task)
    self._task = env.task

  def reset(self, rng: jax.Array) -> State:
    x0 = sample_states(rng, self._regions, self._task, "G1", 1)[0]
    return self.env.reset_to(x0)


def make_env(plan, solver_iterations: int) -> G1Starts:
  """The PPO env: BoxStepEnv, reward −eq. (1) with the unguided weights, G1 starts."""
  return G1Starts(PlanRewardWrapper(BoxStepEnv(plan.task, solver_iterations=solver_iterations), plan,
                                    UNGUIDED, guided=False), plan)


def final_states_fn(plan, solver_iterations: int, make_policy, horizon: int):
  """A jitted (params, initial states) -> final states of the deterministic PPO policy, in the bare env."""
  env = BoxStepEnv(plan.task, solver_iterations=solver_iterations)

  def rollout(params, x0):
    policy = make_policy(params, deterministic=True)
    key = jax.random.PRNGKey(0)  # unused by a deterministic policy
    return run_policy(env, lambda obs: policy(obs, key)[0], env.reset_to(x0, forward=False), horizon).obs

  return jax.jit(jax.vmap(rollout, in_axes=(None, 0)))


class OutOfTime(Exception):
  pass


def main(argv=None) -> int:
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--plan", required=True, help="plan file: its task and G1 region (PPO does not track it)")
  ap.add_argument("--budget-s", type=float, default=1800.0, help="wall-clock budget, compilation included")
  ap.add_argument("--timesteps", type=int, default=20_000_000)
  ap.add_argument("--num-envs", type=int, default=256)
  ap.add_argument("--num-evals", type=int, default=20, help="evaluations over the step count")
  ap.add_argument("--episode-length", type=int, default=DEFAULT_HORIZON)
  ap.add_argument("--unroll-length", type=int, default=20)
  ap.add_argument("--batch-size", type=int, default=256)
  ap.add_argument("--num-minibatches", type=int, default=8)
  ap.add_argument("--updates-per-batch", type=int, default=4)
  ap.add_argument("--learning-rate", type=float, default=3e-4)
  ap.add_argument("--entropy-cost", type=float, default=1e-3)
  ap.add_argument("--discounting", type=float, default=0.97)
  ap.add_argument("--reward-scaling", type=float, default=0.01)
  ap.add_argument("--solver-iterations", type=int, default=6)
  ap.add_argument("--eval-episodes", type=int, default=16)
  ap.add_argument("--seed", type=int, default=0)
  ap.add_argument("--json", help="also write the run's record (settings, evaluations) to this file")
  args = ap.parse_args(argv)
  t_start = time.perf_counter()
  for name in ("budget_s", "timesteps", "num_envs", "num_evals", "episode_length", "eval_episodes"):
    if getattr(args, name) <= 0:
      print(f"ppo_baseline: --{name.replace('_', '-')} must be > 0", file=sys.stderr)
      return 2
  if args.json and Path(args.json).exists():
    print(f"ppo_baseline: {args.json} exists; not overwritten", file=sys.stderr)
    return 2
  try:
    plan = load_plan(args.plan)
  except BoxstepError as e:
    print(f"ppo_baseline: {e}", file=sys.stderr)
    return 2

  from brax.training.agents.ppo import train as ppo

  installed = install_device_put_replicated()
  env = make_env(plan, args.solver_iterations)
  x0 = validation_states(plan, args.eval_episodes, 0)
  evaluations: list[dict] = []
  state = {"final_states": None, "solved_at_s": None}

  def policy_params_fn(step, make_policy, params):
    if state["final_states"] is None:
      state["final_states"] = final_states_fn(plan, args.solver_iterations, make_policy, args.episode_length)
    t0 = time.perf_counter()
    final = np.asarray(state["final_states"](params, x0))
    m = final_metrics(final, plan.task)
    row = {"env_steps": int(step), "wall_s": round(time.perf_counter() - t_start, 1),
           "eval_s": round(time.perf_counter() - t0, 1), "position_error_mean": m["position_error_mean"],
           "position_error_min": m["position_error_min"], "success_rate": m["success_rate"],
           "end_place_counts": m["end_place_counts"]}
    evaluations.append(row)
    if state["solved_at_s"] is None and m["position_error_mean"] <= PAPER_GUIDED_ERROR:
      state["solved_at_s"] = row["wall_s"]
    print(f"steps {step:>11,}  {row['wall_s']:7.0f} s  final error {m['position_error_mean']:.3f} m "
          f"(min {m['position_error_min']:.3f}), success {m['success_rate']:.0%}, {m['end_place_counts']}",
          flush=True)
    if time.perf_counter() - t_start > args.budget_s:
      raise OutOfTime

  stopped_by = "timesteps"
  try:
    ppo.train(environment=env, num_timesteps=args.timesteps, num_envs=args.num_envs,
              episode_length=args.episode_length, unroll_length=args.unroll_length, batch_size=args.batch_size,
              num_minibatches=args.num_minibatches, num_updates_per_batch=args.updates_per_batch,
              learning_rate=args.learning_rate, entropy_cost=args.entropy_cost, discounting=args.discounting,
              reward_scaling=args.reward_scaling, normalize_observations=True, num_evals=args.num_evals,
              run_evals=False, seed=args.seed, policy_params_fn=policy_params_fn)
  except OutOfTime:
    stopped_by = "budget"
  except KeyboardInterrupt:
    stopped_by = "interrupted"
  settings = {k: v for k, v in vars(args).items() if k not in ("plan", "json")}
  best = min(evaluations, key=lambda r: r["position_error_mean"]) if evaluations else None
  figures = {"plan": args.plan, "settings": settings, "stopped_by": stopped_by,
             "wall_s": round(time.perf_counter() - t_start, 1), "target_error": PAPER_GUIDED_ERROR,
             "time_to_target_s": state["solved_at_s"], "best": best, "evaluations": evaluations,
             "device_put_replicated_shim": installed}
  print(f"PPO, {hardware()}: stopped by {stopped_by} after {figures['wall_s']:.0f} s; best final error "
        + (f"{best['position_error_mean']:.3f} m at {best['env_steps']:,} steps" if best else "-")
        + "; time to the paper's 0.0305 m: "
        + (f"{state['solved_at_s']:.0f} s" if state["solved_at_s"] is not None else "not reached"))
  if evaluations:
    append_result("python bench/ppo_baseline.py " + " ".join(sys.argv[1:] if argv is None else argv), figures)
    if args.json:
      Path(args.json).write_text(json.dumps(figures, indent=1))
  return 0


if __name__ == "__main__":
  sys.exit(main())
