"""`PlanRewardWrapper` under jit(vmap) and under Brax's training wrappers: plan index, reward = −L, metrics.

MJX compiles take tens of seconds here: each compiled MJX function is built once per module and reused, and
the bookkeeping that does not depend on physics (training-wrapper stack, unguided mode) runs on a
physics-free stand-in env with the same state layout, which compiles in well under a second.
"""

import dataclasses

import jax
import jax.numpy as jp
import numpy as np
import pytest
from brax.envs.base import Env, State
from brax.envs.wrappers.training import EpisodeWrapper, VmapWrapper
from flax import struct

from boxstep_brax import DEFAULT_TASK, BoxStepEnv, BoxstepError
from boxstep_brax.loss import GUIDED, UNGUIDED, loss, loss_terms
from boxstep_brax.reward import PLAN_INDEX, PlanRewardWrapper
from boxstep_brax.sampler import sample_states, sampling_regions
from plans import step_plan

T = DEFAULT_TASK
TERMS = ("og", "oo", "mm", "ov", "mv", "mo")
GOAL = jp.asarray(T.goal_pose)
N_STEPS = 3


@struct.dataclass
class PointMassPipelineState:
  qpos: jax.Array
  qvel: jax.Array


class PointMassEnv(Env):
  """BoxStepEnv's interface (12-dim state in qpos/qvel, `task`, `reset_to`) without contact physics: both
  bodies are free point masses and the action accelerates the finger."""

  def __init__(self, task=T):
    self.task = task

  def reset(self, rng):
    del rng
    return self.reset_to(jp.array(T.start_pose + T.start_finger + (0.0,) * 6))

  def reset_to(self, state_vector, forward=True):
    del forward  # nothing derived to compute: the state is all there is
    ps = PointMassPipelineState(qpos=state_vector[:6], qvel=state_vector[6:])
    zero = jp.zeros(())
    return State(pipeline_state=ps, obs=state_vector, reward=zero, done=zero, metrics={}, info={})

  def step(self, state, action):
    dt = T.control_dt
    qvel = state.pipeline_state.qvel.at[3:6].add(dt * 10.0 * action)
    ps = PointMassPipelineState(qpos=state.pipeline_state.qpos + dt * qvel, qvel=qvel)
    return state.replace(pipeline_state=ps, obs=jp.concatenate([ps.qpos, ps.qvel]))

  @property
  def observation_size(self):
    return 12

  @property
  def action_size(self):
    return 3

  @property
  def backend(self):
    return "none"


@pytest.fixture(scope="module")
def env():
  return BoxStepEnv(T)


@pytest.fixture(scope="module")
def plan():
  return step_plan()


@pytest.fixture(scope="module")
def guided(env, plan):
  return PlanRewardWrapper(env, plan, GUIDED, guided=True)


def plan_state(plan, k):
  return jp.asarray(np.r_[plan.box[k], plan.finger[k], np.zeros(6)], dtype=jp.float32)


def state_vectors(states):
  return jp.concatenate([states.pipeline_state.qpos, states.pipeline_state.qvel], axis=-1)


def actions(seed, batch):
  return jax.random.uniform(jax.random.PRNGKey(seed), (batch, 3), minval=-1.0, maxval=1.0)


BATCH = 3


@pytest.fixture(scope="module")
def compiled(guided):
  """jit(vmap) reset_to and step of the guided wrapper, for batches of BATCH states (compiled once)."""
  return jax.jit(jax.vmap(guided.reset_to)), jax.jit(jax.vmap(guided.step))


@pytest.fixture(scope="module")
def guided_rollout(compiled, plan):
  """Batch of 3 starts (plan indices 0, 10, N−2) and N_STEPS steps, with the states of every step."""
  starts = [0, 10, len(plan) - 2]
  reset_to, step = compiled
  states = [reset_to(jp.stack([plan_state(plan, k) for k in starts]))]
  for i in range(N_STEPS):
    states.append(step(states[-1], actions(i, len(starts))))
  return starts, states


def test_reset_to_sets_the_nearest_plan_index(guided_rollout):
  starts, states = guided_rollout
  first = states[0]
  np.testing.assert_array_equal(np.asarray(first.info[PLAN_INDEX]), starts)
  assert first.info[PLAN_INDEX].dtype == jp.int32
  np.testing.assert_array_equal(np.asarray(first.reward), 0.0)


def test_plan_index_advances_one_per_step_and_clamps(guided_rollout, plan):
  starts, states = guided_rollout
  last = len(plan) - 1
  for i, s in enumerate(states):
    expected = np.minimum(np.array(starts) + i, last)
    np.testing.assert_array_equal(np.asarray(s.info[PLAN_INDEX]), expected)


def test_reward_is_minus_the_loss_against_the_indexed_plan_state(guided, guided_rollout):
  _, states = guided_rollout
  for s in states[1:]:
    x = state_vectors(s)
    targets = guided.plan_configs[s.info[PLAN_INDEX]]
    expected = jax.vmap(lambda xi, ti: loss(xi, ti, GOAL, GUIDED, T))(x, targets)
    np.testing.assert_allclose(np.asarray(s.reward), -np.asarray(expected), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(s.metrics["loss/total"]), np.asarray(expected), rtol=1e-5, atol=1e-6)
    terms = jax.vmap(lambda xi, ti: loss_terms(xi, ti, GOAL, GUIDED, T))(x, targets)
    for name in TERMS:
      np.testing.assert_allclose(np.asarray(s.metrics[f"loss/{name}"]), np.asarray(getattr(terms, name)),
                                 rtol=1e-5, atol=1e-6)
    assert "goal_error" in s.metrics  # the env's own metric survives
  # The box actually moved, so the check above compared non-trivial states.
  assert not np.allclose(np.asarray(state_vectors(states[-1])), np.asarray(state_vectors(states[0])))


@pytest.mark.parametrize("region", ["G1", "G2"])
def test_sampled_states_start_on_the_matching_plan_segment(compiled, plan, region):
  """Algorithm 1 states go through reset_to and a step; G1 targets the floor slide, G2 the top slide."""
  reset_to, step = compiled
  regions = sampling_regions(plan)
  x0 = sample_states(jax.random.PRNGKey(11), regions, T, region, BATCH)
  s0 = reset_to(x0)
  index = np.asarray(s0.info[PLAN_INDEX])
  floor_end = int(np.argmax(plan.mode == "pivot"))  # the first pivot state
  top_start = floor_end + int(np.sum(plan.mode == "pivot"))
  if region == "G1":
    assert np.all(index <= floor_end), index
  else:
    assert np.all(index >= top_start), index
  s1 = step(s0, actions(30, BATCH))
  assert np.all(np.isfinite(np.asarray(state_vectors(s1)))) and np.all(np.isfinite(np.asarray(s1.reward)))


@pytest.mark.parametrize("repeat", [1, 2])
def test_training_wrappers_on_top(plan, repeat):
  """EpisodeWrapper + VmapWrapper over the plan reward, as brax's training wrappers stack them; each
  action repeat is one control step, so it advances the plan index once."""
  guided = PlanRewardWrapper(PointMassEnv(), plan, GUIDED)
  stack = VmapWrapper(EpisodeWrapper(guided, episode_length=N_STEPS * repeat, action_repeat=repeat))
  reset, step = jax.jit(stack.reset), jax.jit(stack.step)
  s = reset(jax.random.split(jax.random.PRNGKey(0), 2))
  # The deterministic start is the step plan's first state.
  np.testing.assert_array_equal(np.asarray(s.info[PLAN_INDEX]), [0, 0])
  for name in TERMS:
    assert f"loss/{name}" in s.info["episode_metrics"]
  total_reward = np.zeros(2)
  for i in range(N_STEPS):
    s = step(s, actions(10 + i, 2))
    total_reward += np.asarray(s.reward)
    np.testing.assert_array_equal(np.asarray(s.info[PLAN_INDEX]), [(i + 1) * repeat] * 2)
    if repeat == 1:
      np.testing.assert_allclose(np.asarray(s.reward), -np.asarray(s.metrics["loss/total"]), rtol=1e-6)
  np.testing.assert_array_equal(np.asarray(s.done), [1.0, 1.0])
  np.testing.assert_allclose(np.asarray(s.info["episode_metrics"]["sum_reward"]), total_reward, rtol=1e-5)


def test_unguided_targets_the_goal(plan):
  unguided = PlanRewardWrapper(PointMassEnv(), None, UNGUIDED, guided=False)

  @jax.jit
  @jax.vmap
  def reset_and_step(x, a):
    s0 = unguided.reset_to(x)
    return s0, unguided.step(s0, a)

  x0 = jp.stack([plan_state(plan, 0), plan_state(plan, 30)])
  s0, s1 = reset_and_step(x0, actions(20, 2))
  np.testing.assert_array_equal(np.asarray(s0.info[PLAN_INDEX]), [0, 0])
  np.testing.assert_array_equal(np.asarray(s1.info[PLAN_INDEX]), [0, 0])
  x1 = state_vectors(s1)
  expected = jax.vmap(lambda xi: loss(xi, unguided.target(0), GOAL, UNGUIDED, T))(x1)
  np.testing.assert_allclose(np.asarray(s1.reward), -np.asarray(expected), rtol=1e-5, atol=1e-6)
  # UNGUIDED has no plan terms, so the reward is the goal, velocity and gap terms only.
  m = s1.metrics
  by_hand = (30 * m["loss/og"] + 0.5 * m["loss/ov"] + 0.5 * m["loss/mv"] + m["loss/mo"])
  np.testing.assert_allclose(np.asarray(s1.reward), -np.asarray(by_hand), rtol=1e-5, atol=1e-6)


def test_bad_construction_raises(env, plan):
  with pytest.raises(BoxstepError, match="needs a plan"):
    PlanRewardWrapper(env, None, GUIDED, guided=True)
  with pytest.raises(BoxstepError, match="w_oo > 0 or w_mm > 0"):
    PlanRewardWrapper(env, plan, UNGUIDED, guided=True)
  with pytest.raises(BoxstepError, match="no finger target"):
    PlanRewardWrapper(env, None, GUIDED, guided=False)
  other_task = dataclasses.replace(T, step_height=0.15)
  with pytest.raises(BoxstepError, match="another task spec"):
    PlanRewardWrapper(env, step_plan(other_task), GUIDED)


def test_reward_gradient_wrt_action_is_finite_at_contact(env, plan, guided_rollout):
  """APG backpropagates −L through the step: with every term on, from a plan state whose gap is zero."""
  weights = GUIDED.replace(w_mv=0.5, w_mo=1.0)
  wrapper = PlanRewardWrapper(env, plan, weights)
  _, states = guided_rollout
  s0 = jax.tree.map(lambda leaf: leaf[1], states[0])  # plan state 10, reset by the compiled reset_to
  assert abs(float(s0.metrics["loss/mo"])) < 1e-6
  grad = jax.jit(jax.grad(lambda a, s: wrapper.step(s, a).reward))(jp.array([0.5, 0.1, 0.0]), s0)
  g = np.asarray(grad)
  assert np.all(np.isfinite(g)) and np.any(g != 0), g
