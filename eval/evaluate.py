"""Evaluating a trained run: restore its policy, roll it out from fixed G1 validation states, measure."""

from __future__ import annotations

import time
from pathlib import Path

import jax
import numpy as np

from boxstep_brax.errors import BoxstepError
from boxstep_brax.plan import Plan
from boxstep_brax.sampler import sample_states, sampling_regions
from eval.rollout import DEFAULT_HORIZON, compiled_rollout, final_metrics, settling_metrics

DEFAULT_EPISODES = 32
DEFAULT_SEED = 0
REGIONS = ("G1", "G2")  # G1 validates (paper 5.1); G2, on the step, shows what the policy does once there


def _is_int(v) -> bool:
  return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def region_name(region: str) -> str:
  """`--region` as the code names it (G1 or G2), from either case; a bad one is refused as the user wrote it."""
  name = region.upper() if isinstance(region, str) else region
  if name not in REGIONS:
    raise BoxstepError(f"--region must be one of {', '.join(REGIONS)} (either case), got {region!r}")
  return name


def check_settings(episodes: int, seed: int, horizon: int, region: str = "G1") -> None:
  """Refuses bad evaluation settings before any file is read or anything compiled (a region in either case)."""
  region_name(region)
  if not _is_int(episodes) or episodes < 1:
    raise BoxstepError(f"--episodes must be an integer >= 1, got {episodes!r}")
  if not _is_int(seed) or seed < 0:
    raise BoxstepError(f"--seed must be a non-negative integer, got {seed!r}")
  if not _is_int(horizon) or horizon < 1:
    raise BoxstepError(f"--horizon must be an integer >= 1 (control steps), got {horizon!r}")


def validation_states(plan: Plan, episodes: int, seed: int, region: str = "G1"):
  """Algorithm 1 states from G1 (paper 5.1: validation starts on the floor before the step), or from G2."""
  return sample_states(jax.random.PRNGKey(seed), sampling_regions(plan), plan.task, region, int(episodes))


def evaluate_policy(params, normalizer, config, plan: Plan, episodes: int = DEFAULT_EPISODES,
                    seed: int = DEFAULT_SEED, horizon: int = DEFAULT_HORIZON, region: str = "G1"):
  """(metrics dict, initial states (E, 12), trajectory (E, horizon, 12)) of a policy from G1 (or G2) states."""
  check_settings(episodes, seed, horizon, region)
  region = region_name(region)
  with jax.enable_x64(config.float64):
    x0 = validation_states(plan, episodes, seed, region)
    fn = compiled_rollout(plan.task, config.solver_iterations, config.float64, horizon)
    t0 = time.perf_counter()
    traj = np.asarray(jax.block_until_ready(fn(params, normalizer, x0)))
    seconds = time.perf_counter() - t0
  metrics = final_metrics(traj[:, -1], plan.task)
  metrics.update(settling_metrics(np.concatenate([np.asarray(x0)[:, None], traj], axis=1), plan.task))
  metrics.update(region=region, horizon_steps=horizon, horizon_s=horizon * plan.task.control_dt, seed=seed,
                 rollout_wall_s_incl_compile=round(seconds, 3))
  return metrics, np.asarray(x0), traj


def evaluate_run(run_dir: str | Path, checkpoint: str | int = "best", episodes: int = DEFAULT_EPISODES,
                 seed: int = DEFAULT_SEED, horizon: int = DEFAULT_HORIZON, region: str = "G1",
                 plan_path: str | Path | None = None) -> dict:
  """Everything `boxstep eval` reports for one run's checkpoint, as a JSON-able dict.

  `plan_path`: another plan file than the run's own; its task (the simulator's sizes and frictions) and its
  sampling regions then replace the run's, so that a policy can be tried on a task it was not trained on.
  The report then names that plan and the task fields that differ from the run's."""
  from boxstep_brax.plan import load_plan
  from train.checkpoints import load_policy

  check_settings(episodes, seed, horizon, region)
  other = load_plan(plan_path) if plan_path is not None else None  # a bad file fails before the restore
  params, normalizer, config, plan, epoch = load_policy(run_dir, checkpoint)
  extra = {}
  if other is not None:
    extra = {"plan": str(plan_path), "task_changes": plan.task.differences(other.task)}
    plan = other
  metrics, x0, _ = evaluate_policy(params, normalizer, config, plan, episodes, seed, horizon, region)
  return {**run_report(run_dir, checkpoint, epoch, config, metrics, x0), **extra}


def run_report(run_dir, checkpoint, epoch: int, config, metrics: dict, initial_states) -> dict:
  """The JSON-able evaluation of one run's checkpoint (what `boxstep eval --json` writes)."""
  from boxstep_brax.provenance import physics_changes, stack_versions
  from train.checkpoints import versions_at

  now, trained_with = stack_versions(), versions_at(run_dir, epoch)
  return {"run": str(run_dir), "checkpoint": str(checkpoint), "checkpoint_epoch": int(epoch), "mode": config.mode,
          "float64": config.float64, "solver_iterations": config.solver_iterations, "hardware": hardware(),
          "versions": now, "trained_with_versions": trained_with,
          "physics_version_changes": physics_changes(trained_with, now) if trained_with else [],
          **metrics, "initial_states": np.asarray(initial_states).tolist()}


def hardware() -> str:
  """The devices the numbers came from, e.g. 'cpu: cpu x1, 2 CPU cores, AMD EPYC, jax 0.10.2'."""
  from boxstep_brax.provenance import cpu_description
  devices = jax.devices()
  kinds = sorted({f"{d.platform}: {d.device_kind}" for d in devices})
  return f"{', '.join(kinds)} x{len(devices)}, {cpu_description()}, jax {jax.__version__}"
