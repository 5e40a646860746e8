"""`PlanRewardWrapper`: the plan-conditioned reward r = −L(x, x_d) of eq. (1) on top of `BoxStepEnv`.

The target x_d (paper, "Defining a Target State"): at a reset, the plan state nearest to the initial state
(`loss.nearest_plan_index`: the plan-tracking part of eq. (1) as the distance); then one plan index per
control step, clamped at the plan's last state. The plan is sampled at the control rate (see `plan.Plan`),
so index k is k control steps into the plan. The targets are `guidance.guidance_targets(plan,
transit_speed)`: the plan's states with a finger transit round the box at each relocation (none with
`transit_speed = 0`). Unguided, the target is the goal and the plan is not needed.

With a `relocation_gate` > 0 (guided), the index does not advance past the last target before a relocation
until the box is within the gate of that target's box pose: where the policy's pivot lags the plan, the
finger target waits on the box instead of leaving it (see `next_info`).

With a `transit_finger_weight` f > 1 (guided, `transit_speed > 0`), the finger term's weight is f·w_mm at
the targets of a transit (the plan's or an episode's own) and w_mm elsewhere: while the box target holds still,
the finger term is the only one that says where to go, and at the paper's weights (w_oo = 25, w_mm = 2) a box
held still by a finger pressing on it outweighs it (see `weighted_loss`).

With `episode_transits` (guided, `transit_speed > 0`), an episode whose finger would have to pass through the
box to reach its first target's contact starts with a transit of its own round the box
(`guidance.episode_transit`): the box target holds the box where it started, the finger target travels at
`transit_speed`, and the plan index starts advancing when the transit is done.

With `past_goal_hold` (guided), an episode whose box starts past the goal (box x beyond the goal's x, as
training states can be with `TrainConfig.g_past_goal`) has every target moved along x by how far past the goal
its box starts: the box target holds the box where it is and the finger target keeps its place relative to it.
A finger cannot pull a box back, so the goal as the target of such a state is a loss no action removes; held,
the loss is what the policy can change (stopping the box, the finger's place). An episode that starts short of
the goal keeps the goal as its target when it crosses it, so pushing through is still penalised.

With `target_catch_up` (guided), the plan index is never left behind the box: after the clock's step, it moves
on to the plan state, at or after it, whose box pose is nearest to x's box (`box_pose_error`, the loss's own
measure). A box behind the clock keeps the clock's target (the clock's row is then the nearest of those at or
after it, on a plan that moves the box away from where it was); a box ahead of it gets the target where it is,
not one it has left behind. Why: eq. (1)'s clock-indexed target charges a policy that pushes faster than the
plan for its lead (results/gpu-h100-2026-12-22-paper-partial, "Which policy the guided loss prefers"). An
episode's own transit still holds the index.

State bookkeeping: `state.info['plan_index']` (int32) is the index of the target of the current state (during
an episode's own transit, the index it resumes at); `state.info['episode_step']` counts control steps;
`state.metrics` holds each unweighted term of eq. (1) as `loss/og`, `loss/oo`, `loss/mm`, `loss/ov`,
`loss/mv`, `loss/mo` and the weighted sum as `loss/total`, so a trainer can log every term. A reset's
reward is 0 (Brax's convention); its metrics are those of the initial state against its target.

Under `brax.envs.wrappers.training`: VmapWrapper and EpisodeWrapper compose (EpisodeWrapper's action_repeat
steps this wrapper, and so the plan index, once per repeat). AutoResetWrapper restores only the pipeline
state and the observation, not `info['plan_index']`: an auto-reset episode keeps the old index. Guided
training starts every episode through `reset_to` instead (Algorithm 2), which sets the index.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jp
import numpy as np
from brax.envs.base import Env, State, Wrapper

from boxstep_brax.errors import BoxstepError
from boxstep_brax.guidance import episode_transit, guidance_targets, path_point
from boxstep_brax.loss import (GUIDED, UNGUIDED, LossWeights, box_pose_error_sq, loss_terms, nearest_plan_index,
                               weighted_sum)
from boxstep_brax.plan import Plan, check_plan_task

PLAN_INDEX = "plan_index"
EPISODE_STEP = "episode_step"
TRANSIT, TRANSIT_STEPS = "transit", "transit_steps"
HOLD_OFFSET = "hold_offset"


def state_vector(pipeline_state) -> jax.Array:
  """The 12-dim state (qpos, qvel) of a pipeline state; read from physics, not from `obs`, so that an
  observation wrapper underneath cannot change what the loss sees."""
  return jp.concatenate([pipeline_state.qpos, pipeline_state.qvel])


class PlanRewardWrapper(Wrapper):
  """Reward −L(x, x_d) with the target x_d following `plan` (guided) or fixed at the goal (unguided)."""

  def __init__(self, env: Env, plan: Plan | None = None, weights: LossWeights | None = None,
               guided: bool = True, transit_speed: float = 0.0, episode_transits: bool = False,
               relocation_gate: float = 0.0, transit_finger_weight: float = 1.0, past_goal_hold: bool = False,
               target_catch_up: bool = False):
    super().__init__(env)
    if target_catch_up and not guided:
      raise BoxstepError("PlanRewardWrapper: target_catch_up needs guided mode (unguided, the goal is the target)")
    if past_goal_hold and not guided:
      raise BoxstepError("PlanRewardWrapper: past_goal_hold needs guided mode (unguided, the goal is the target)")
    if not (math.isfinite(transit_finger_weight) and transit_finger_weight >= 1):
      raise BoxstepError("PlanRewardWrapper: transit_finger_weight must be a finite number >= 1, got "
                         f"{transit_finger_weight!r}")
    if transit_finger_weight != 1 and not (guided and transit_speed > 0):
      raise BoxstepError("PlanRewardWrapper: a transit finger weight needs guided mode and a transit_speed > 0")
    if not (math.isfinite(relocation_gate) and relocation_gate >= 0):
      raise BoxstepError(f"PlanRewardWrapper: relocation_gate must be a finite number >= 0, got {relocation_gate!r}")
    if relocation_gate > 0 and not guided:
      raise BoxstepError("PlanRewardWrapper: a relocation gate needs guided mode (unguided has no plan)")
    if episode_transits and not (guided and transit_speed > 0):
      raise BoxstepError("PlanRewardWrapper: episode transits need guided mode and a transit_speed > 0")
    task = getattr(env.unwrapped, "task", None)
    if task is None:
      raise BoxstepError("PlanRewardWrapper needs a BoxStepEnv (an env with a .task) underneath")
    weights = (GUIDED if guided else UNGUIDED) if weights is None else weights
    if guided:
      if plan is None:
        raise BoxstepError("PlanRewardWrapper: guided mode needs a plan")
      if not weights.uses_plan:
        raise BoxstepError("PlanRewardWrapper: guided mode needs w_oo > 0 or w_mm > 0 (the plan terms); "
                           "these weights would ignore the plan")
      check_plan_task(plan, task)
      table, in_transit = guidance_targets(plan, transit_speed)
      configs = jp.asarray(table)
      # The last target before each relocation (before its transit, or before the jump): where the gate waits.
      before = in_transit[1:] & ~in_transit[:-1] if transit_speed > 0 else np.asarray(plan.relocation[1:], bool)
      gates = jp.asarray(np.append(before, False))
      transit_rows = jp.asarray(in_transit)
    else:
      transit_rows = None
      gates = None  # no plan, no relocations (a gate is refused above)
      if weights.w_mm > 0:
        raise BoxstepError("PlanRewardWrapper: unguided mode has no finger target; set w_mm = 0")
      # The goal as the only target; the finger part of it is never weighted (w_mm = 0).
      configs = jp.concatenate([jp.asarray(task.goal_pose), jp.zeros(3)])[None]
    self.task = task
    self.transit_speed = float(transit_speed)
    self.episode_transits = episode_transits
    self.weights = weights
    self.guided = guided
    self.plan_configs = configs  # (N, 6) target configurations (box pose, finger pose); N = 1 unguided
    self.relocation_gate = float(relocation_gate)
    self._gates = gates
    self.transit_finger_weight = float(transit_finger_weight)
    self._transit_rows = transit_rows  # (N,) bool: the plan-table targets that lie on a relocation transit
    self._goal = jp.asarray(task.goal_pose)
    self.past_goal_hold = bool(past_goal_hold)
    self.target_catch_up = bool(target_catch_up)

  @property
  def plan_length(self) -> int:
    return int(self.plan_configs.shape[0])

  @property
  def transit_rows(self) -> jax.Array | None:
    """(N,) bool: which targets of `plan_configs` lie on a relocation transit (None unguided)."""
    return self._transit_rows

  def target(self, plan_index) -> jax.Array:
    """x_d: the (6,) target configuration for a plan index."""
    return self.plan_configs[plan_index]

  def first_index(self, x) -> jax.Array:
    if not self.guided:
      return jp.zeros((), jp.int32)
    return nearest_plan_index(x, self.plan_configs, self.weights)

  def reset(self, rng: jax.Array) -> State:
    return self._start(self.env.reset(rng))

  def reset_to(self, state_vector: jax.Array, forward: bool = True) -> State:
    """An env state at a 12-dim state, its target set to the nearest plan state (`forward`: as
    `BoxStepEnv.reset_to`'s)."""
    return self._start(self.env.reset_to(state_vector, forward))

  def step(self, state: State, action: jax.Array) -> State:
    next_state = self.env.step(state, action)
    info = dict(next_state.info, **self.next_info(state.info, state_vector(next_state.pipeline_state)))
    terms = self._terms(next_state, info)
    total = self.weighted_loss(terms, info)
    metrics = dict(next_state.metrics, **terms.as_metrics(), **{"loss/total": total})
    return next_state.replace(reward=-total, metrics=metrics, info=info)

  def _start(self, state: State) -> State:
    x = state_vector(state.pipeline_state)
    index = self.first_index(x)
    info = dict(state.info, **{PLAN_INDEX: index, EPISODE_STEP: jp.zeros((), jp.int32)})
    if self.episode_transits:
      transit, steps = episode_transit(x, self.target(index), self.task, self.transit_speed)
      info.update({TRANSIT: transit, TRANSIT_STEPS: steps})
    if self.past_goal_hold:
      info[HOLD_OFFSET] = jp.maximum(x[0] - self._goal[0], 0.0)
    terms = self._terms(state, info)
    metrics = dict(state.metrics, **terms.as_metrics(), **{"loss/total": self.weighted_loss(terms, info)})
    return state.replace(reward=jp.zeros_like(state.reward), metrics=metrics, info=info)

  def next_info(self, info, x) -> dict:
    """The plan index and step count one control step on, at state x: the index holds during an episode's
    own transit and then advances one a step, clamped at the last target. With a relocation gate it also
    holds at the last target before a relocation while x's box is farther from that target's box than the
    gate (box_pose_error, the loss's own measure): the finger target does not leave a box that has not got
    where the plan relocates (a pivot behind the plan's pace), nor does the box target run on meanwhile. With
    `target_catch_up`, the index then moves on to the nearest of the targets at or after it to x's box."""
    k = info[EPISODE_STEP] + 1
    index = jp.minimum(info[PLAN_INDEX] + 1, self.plan_length - 1)
    if self.relocation_gate > 0:
      here = info[PLAN_INDEX]
      away = box_pose_error_sq(x[0:3], self.plan_configs[here, 0:3], self.weights.box_angle_scale)
      index = jp.where(self._gates[here] & (away > self.relocation_gate ** 2), here, index)
    if self.target_catch_up:
      rows = jp.arange(self.plan_length)
      scale = self.weights.box_angle_scale
      away = jax.vmap(lambda target: box_pose_error_sq(x[0:3], target, scale))(self.plan_configs[:, 0:3])
      # argmin takes the first of equal distances: where the plan holds its box still, the clock's row.
      index = jp.argmin(jp.where(rows >= index, away, jp.inf)).astype(index.dtype)
    if self.episode_transits:
      index = jp.where(k > info[TRANSIT_STEPS], index, info[PLAN_INDEX])
    return {PLAN_INDEX: index, EPISODE_STEP: k}

  def in_transit(self, info) -> jax.Array:
    """Whether the state's target lies on a relocation transit: a plan-table transit row, or an episode's own
    transit still under way. False without transits."""
    if self._transit_rows is None:  # unguided: no plan, no transits
      return jp.zeros((), bool)
    on_table = self._transit_rows[info[PLAN_INDEX]]
    return on_table | self._own_transit_under_way(info) if self.episode_transits else on_table

  @staticmethod
  def _own_transit_under_way(info) -> jax.Array:
    return info[EPISODE_STEP] < info[TRANSIT_STEPS]

  def weighted_loss(self, terms, info) -> jax.Array:
    """Eq. (1) from its terms, with the finger term weighted `transit_finger_weight` times more on a transit."""
    total = weighted_sum(terms, self.weights)
    if self.transit_finger_weight == 1:
      return total
    extra = (self.transit_finger_weight - 1) * self.weights.w_mm * terms.mm
    return total + jp.where(self.in_transit(info), extra, 0.0)

  def current_target(self, info) -> jax.Array:
    """x_d of the state whose info this is: the plan's (or transit table's) target, or, during an episode's
    own transit, the box where it started and the finger on its way round; with `past_goal_hold`, moved along
    x by how far past the goal the episode's box started (0 for the others)."""
    table = self.target(info[PLAN_INDEX])
    if self.past_goal_hold:
      shift = info[HOLD_OFFSET]
      table = table + jp.stack([shift, 0.0, 0.0, shift, 0.0, 0.0]).astype(table.dtype)
    if not self.episode_transits:
      return table
    k, steps, transit = info[EPISODE_STEP], info[TRANSIT_STEPS], info[TRANSIT]
    finger = path_point(transit, transit.length * jp.minimum(k / jp.maximum(steps, 1), 1.0))
    moving = jp.concatenate([transit.box, finger, table[5:6]])
    return jp.where(self._own_transit_under_way(info), moving, table)

  def _terms(self, state: State, info):
    x = state_vector(state.pipeline_state)
    return loss_terms(x, self.current_target(info), self._goal, self.weights, self.task)
