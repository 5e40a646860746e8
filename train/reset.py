"""The reset distribution of Algorithm 2: Algorithm 1 batches, and DAgger rollouts trimmed by Algorithm 3.

Everything here is traceable, so that one compiled epoch function serves both kinds of batch.

Refilling a trimmed DAgger batch (static shapes under jit): the rollout keeps its states up to the first
one Algorithm 3 rejects; the remaining |B| − c slots are fresh Algorithm 1 samples from all of G. Repeating
the kept states instead would weight a short rollout's few states many times over, and padding with masked
slots would waste the batch; fresh samples keep |B| distinct, valid initial states. The number kept is
logged (`dagger_kept`).

Two knobs stretch or split the rollout (both 1 in the paper's Algorithm 2, the default):

- `stride` S: the rollout runs |B|·S control steps and every S-th state is kept. With a small |B| (the CPU
  scales), |B| consecutive states span only |B| control steps (32 steps: 0.64 s of a 12 s plan), so DAgger
  would never visit the states past the first obstacle that the current policy reaches; S = 8 makes 32
  states span 5 s. Trimming still cuts at the first bad state of the full-rate rollout.
- `rollouts` R: R independent rollouts (R start states), each giving |B|/R states. A single rollout of
  |B|·S steps is a sequential scan of one environment; at a large |B| on a GPU it is expected to cost more
  wall time than the batched training rollout (not yet measured: no GPU run has used it). R rollouts run side
  by side in |B|·S/R steps.
"""

from __future__ import annotations

import jax
import jax.numpy as jp

from boxstep_brax.env import trajectory
from boxstep_brax.geometry import state_gap
from boxstep_brax.sampler import DEFAULT_SAMPLER, SamplerConfig, sample_batch
from boxstep_brax.task import TaskSpec

MAX_BOX_SPEED = 4.0  # Algorithm 3: ẋ_o > 4 ends the trajectory
MAX_GAP = 0.1        # Algorithm 3: g ≥ 0.1 ends it


def trim_length(states, interval_g, task: TaskSpec, max_speed: float = MAX_BOX_SPEED,
                max_gap: float = MAX_GAP):
  """Algorithm 3: how many leading states of a trajectory (T, 12) to keep.

  The trajectory is cut at the first state whose box x leaves G, whose ẋ_o exceeds `max_speed`, or whose
  finger-box gap reaches `max_gap`; that state and all after it are dropped.
  """
  lo, hi = interval_g[0], interval_g[1]
  x, vx = states[:, 0], states[:, 6]
  gaps = jax.vmap(lambda s: state_gap(s, task))(states)
  bad = (x < lo) | (x > hi) | (vx > max_speed) | (gaps >= max_gap)
  return jp.where(jp.any(bad), jp.argmax(bad), states.shape[0]).astype(jp.int32)


def policy_rollout(env, policy, x0, steps: int):
  """The states (steps, 12) visited from x0 by the policy, the initial state excluded."""
  return trajectory(env, lambda s: policy(s.obs), env.reset_to(x0, forward=False), steps)


def dagger_batch(key, env, policy, interval_g, n: int, task: TaskSpec, stride: int = 1, rollouts: int = 1,
                 sampler: SamplerConfig = DEFAULT_SAMPLER):
  """|B| = n states from `rollouts` Algorithm 1 samples, each rolled out with the current policy for
  n/rollouts·stride control steps, every `stride`-th state kept, trimmed (Algorithm 3), refilled.

  Returns (states (n, 12), kept): the total number of rows that come from rollouts (rollout r fills rows
  r·n/rollouts onwards, its kept states first).
  """
  if n % rollouts:
    raise ValueError(f"dagger_batch: n={n} is not a multiple of rollouts={rollouts}")
  per = n // rollouts
  k_start, k_fill = jax.random.split(key)
  x0 = sample_batch(k_start, interval_g, rollouts, task, sampler)
  visited = jax.vmap(lambda x: policy_rollout(env, policy, x, per * stride))(x0)  # (R, per·S, 12)
  full_kept = jax.vmap(lambda v: trim_length(v, interval_g, task))(visited)
  # State j·S + S − 1 of the full-rate rollout is kept if it comes before the first trimmed state.
  kept = full_kept // stride
  visited = visited[:, stride - 1::stride]
  fill = sample_batch(k_fill, interval_g, n, task, sampler).reshape(rollouts, per, -1)
  use_visited = (jp.arange(per)[None, :] < kept[:, None])[..., None]
  states = jp.where(use_visited, visited, fill).reshape(n, -1)
  return states, jp.sum(kept).astype(jp.int32)


def region_batch(key, interval_g1, interval_g2, n: int, task: TaskSpec, sampler: SamplerConfig = DEFAULT_SAMPLER,
                 goal_band: float = 0.0):
  """|B| = n Algorithm 1 samples, all from G1 or all from G2 (equal odds). With `goal_band` > 0, half of the
  G2 batches come from G2's last `goal_band` metres (toward the goal) only. Returns (states, in_g2)."""
  k_region, k_states = jax.random.split(key)
  in_g2 = jax.random.bernoulli(k_region)
  interval = jp.where(in_g2, interval_g2, interval_g1)
  if goal_band > 0:
    near_goal = jp.stack([jp.maximum(interval_g2[0], interval_g2[1] - goal_band), interval_g2[1]])
    # Its own key off k_region: the batches of a run without a band stay what they were.
    interval = jp.where(in_g2 & jax.random.bernoulli(jax.random.fold_in(k_region, 1)), near_goal, interval)
  return sample_batch(k_states, interval, n, task, sampler), in_g2
