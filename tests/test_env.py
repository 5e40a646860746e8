"""The Brax env: registration, wrappers, behaviour under constant pushes, gradients through contact."""

import warnings

import jax
import jax.numpy as jp
import numpy as np
import pytest
from brax import envs

import boxstep_brax
from boxstep_brax import BoxStepEnv, BoxstepError


def rollout_fn(env, steps):
  """jit'd (state12, actions (steps, 3)) -> box poses (steps, 3) of the env."""
  def run(s, actions):
    state = env.reset_to(s)

    def body(state, a):
      state = env.step(state, a)
      return state, state.obs[:3]

    return jax.lax.scan(body, state, actions)[1]
  return jax.jit(run)


@pytest.fixture(scope="module")
def rollout50(env32):
  return rollout_fn(env32, 50)  # 1 s at 50 Hz


def test_registered_with_brax_and_wraps_for_training():
  env = envs.get_environment(boxstep_brax.ENV_NAME)
  assert isinstance(env, BoxStepEnv)
  wrapped = envs.training.wrap(env, episode_length=8, action_repeat=1)
  reset = jax.jit(wrapped.reset)
  step = jax.jit(wrapped.step)
  state = reset(jax.random.split(jax.random.PRNGKey(0), 4))
  state = step(state, jp.zeros((4, env.action_size)))
  assert state.obs.shape == (4, 12)
  assert state.metrics["goal_error"].shape == (4,)
  np.testing.assert_allclose(np.asarray(state.metrics["goal_error"]), 2.5, atol=0.01)


def test_push_on_the_side_moves_the_box_toward_the_step(rollout50, env32):
  s = env32.start_state()
  # 6 N, 0.35 m above the floor: above μmg = 4.9 N (it slides), below the 7 N that would tip it.
  push = jp.tile(jp.array([6.0 / 25.0, 0.0, 0.0]), (50, 1))
  box = np.asarray(rollout50(s, push))
  assert box[-1, 0] - box[0, 0] > 0.1
  assert abs(box[-1, 1] - 0.25) < 0.01 and abs(box[-1, 2]) < 0.05  # slid flat on the floor


def test_push_from_the_top_presses_without_motion(rollout50, env32, task):
  s = jp.array([2.5, 0.45, 0.0, 2.5, 0.45 + task.box_half + task.finger_radius + 0.001, 0.0] + [0.0] * 6)
  press = jp.tile(jp.array([0.0, -0.5, 0.0]), (50, 1))
  box = np.asarray(rollout50(s, press))
  assert np.abs(box[-1] - box[0]).max() < 2e-3


def test_a_reset_without_its_forward_pass_steps_to_the_same_states_to_the_bit():
  # The trainer's and the evaluation's rollouts start with reset_to(x, forward=False): the first step's own
  # forward pass recomputes everything the reset's would have. Finger against the box's side, pushing: contact.
  env = BoxStepEnv(solver_iterations=1)
  x = env.start_state()
  with_forward, without = jax.eval_shape(env.reset_to, x), jax.eval_shape(lambda x: env.reset_to(x, forward=False), x)
  assert jax.tree_util.tree_structure(with_forward) == jax.tree_util.tree_structure(without)
  assert jax.tree_util.tree_leaves(with_forward) == jax.tree_util.tree_leaves(without)  # shapes and dtypes

  def rollout(forward):
    def body(state, a):
      state = env.step(state, a)
      return state, state.obs
    final, obs = jax.lax.scan(body, env.reset_to(x, forward=forward), jp.tile(jp.array([0.4, 0.0, 0.0]), (3, 1)))
    # Every field of the last pipeline state (MJX's contacts, constraint rows and body poses among them) but
    # Brax's `contact`: a copy `brax.mjx.pipeline.init` makes of the reset's contacts, which no step updates.
    return obs, final.pipeline_state.replace(contact=None)

  (obs, final), (obs_without, final_without) = jax.jit(lambda: (rollout(True), rollout(False)))()
  np.testing.assert_array_equal(np.asarray(obs), np.asarray(obs_without))
  for a, b in zip(jax.tree_util.tree_leaves(final), jax.tree_util.tree_leaves(final_without), strict=True):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
  assert np.abs(np.asarray(obs[-1, :3] - x[:3])).max() > 0  # the box moved: the push is in contact


def _action_gradient(float64):
  with jax.enable_x64(float64):
    env = BoxStepEnv(float64=float64)
    s = env.start_state()

    def loss(actions):
      state = env.reset_to(s)

      def body(state, a):
        state = env.step(state, a)
        return state, state.metrics["goal_error"]

      return jp.mean(jax.lax.scan(body, state, actions)[1])

    actions = jp.tile(jp.array([0.4, 0.0, 0.0]), (32, 1))
    value, grad = jax.jit(jax.value_and_grad(loss))(actions)
    return float(value), np.asarray(grad)


@pytest.mark.parametrize("float64", [False, True], ids=["float32", "float64"])
def test_gradient_through_contact_is_finite_and_nonzero(float64):
  value, grad = _action_gradient(float64)
  assert np.isfinite(value)
  assert np.all(np.isfinite(grad))
  # Pushing harder on the box brings it closer to the goal: d(loss)/d(f_x) < 0 early in the rollout.
  assert grad[:, 0].sum() < 0
  assert np.abs(grad).max() > 1e-4


def test_float64_flag_must_match_jax():
  with jax.enable_x64(False):
    with pytest.raises(BoxstepError, match="jax_enable_x64"):
      BoxStepEnv(float64=True)


def test_bad_solver_iterations_refused():
  with pytest.raises(BoxstepError, match="solver_iterations"):
    BoxStepEnv(solver_iterations=0)


def test_building_the_env_prints_no_brax_maintenance_warning():
  # The warning would print in the middle of every trainer's progress bar (boxstep_brax/env.py says why it goes).
  with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    BoxStepEnv()
  assert not [w for w in caught if "Brax System" in str(w.message)]
