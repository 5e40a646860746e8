"""The CMGMP tracking baselines (Table 3, columns 1-2) on the real plan of seed 0."""

import jax
import jax.numpy as jp
import numpy as np
import pytest

from eval.baselines import plan_targets, run_baselines, teleport_finger
from eval.rollout import final_metrics, make_env


@pytest.fixture(scope="module")
def plan():
  from planners.cmgmp import default_plan
  return default_plan().plan


@pytest.fixture(scope="module")
def trajectories(plan):
  return run_baselines(plan)  # the env's physics (6 Newton iterations, float64), default gains


def test_targets_follow_the_plan_and_hold_across_relocations(plan):
  t = plan_targets(plan, settle_steps=7, press_depth=0.0)
  n = len(plan)
  assert t.position.shape == t.velocity.shape == t.teleport_to.shape == (n - 1 + 7, 2)
  assert t.plan_steps == n - 1
  np.testing.assert_allclose(t.start[:5], np.r_[plan.box[0], plan.finger[0, :2]])
  reloc = np.flatnonzero(plan.relocation)
  assert len(reloc) > 0 and np.array_equal(np.flatnonzero(t.relocation), reloc)
  for k in reloc:
    np.testing.assert_allclose(t.position[k - 1], plan.finger[k - 1, :2])  # the jump is no motion
    np.testing.assert_allclose(t.velocity[k - 1], 0.0)
    np.testing.assert_allclose(t.teleport_to[k], plan.finger[k, :2])
  ordinary = np.setdiff1d(np.arange(n - 1), reloc - 1)
  np.testing.assert_allclose(t.position[ordinary], plan.finger[ordinary + 1, :2])
  np.testing.assert_allclose(t.position[n - 1:], np.repeat(plan.finger[-1:, :2], 7, 0))
  assert not t.relocation[n - 1:].any()


def test_press_depth_moves_targets_into_the_box(plan):
  flat, pressed = plan_targets(plan, 0, 0.0), plan_targets(plan, 0, 0.04)
  np.testing.assert_allclose(np.linalg.norm(flat.position - pressed.position, axis=1), 0.04, atol=1e-9)
  np.testing.assert_allclose(pressed.teleport_to, flat.teleport_to)  # teleports land on the planned contact


def test_teleport_sets_finger_position_and_rest(plan):
  with jax.enable_x64(True):
    env = make_env(plan.task, 6, True)
    # jitted: MJX op by op took ~60 s here (a one-off timing, not a bench)
    state = jax.jit(env.reset_to)(jp.asarray(plan_targets(plan).start).at[9].set(0.3))
    moved = jax.jit(teleport_finger)(state, jp.array([-0.5, 0.6]))
  np.testing.assert_allclose(np.asarray(moved.pipeline_state.qpos[3:5]), [-0.5, 0.6])
  np.testing.assert_allclose(np.asarray(moved.pipeline_state.qvel[3:6]), 0.0)
  np.testing.assert_allclose(np.asarray(moved.obs[:3]), np.asarray(state.obs[:3]))


def test_relocation_brings_the_box_closer_to_the_goal_than_tracking_through(plan, trajectories):
  with_r = final_metrics(trajectories["relocation"][-1:], plan.task)["position_error"][0]
  without = final_metrics(trajectories["no_relocation"][-1:], plan.task)["position_error"][0]
  assert np.isfinite([with_r, without]).all()
  assert with_r < without
  assert with_r < 0.25, with_r  # the plan is tracked up onto the step
  # Where the plan relocates, the finger is at its new planned contact after that step (with relocation).
  k = int(np.flatnonzero(plan.relocation)[0])
  gap = np.linalg.norm(trajectories["relocation"][k, 3:5] - plan.finger[k, :2])
  assert gap < np.linalg.norm(trajectories["no_relocation"][k, 3:5] - plan.finger[k, :2])
  assert gap < 0.05

