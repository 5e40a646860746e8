"""The guided targets: the plan's states, with a finger transit round the box at each relocation."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from boxstep_brax.geometry import finger_gap, floor_height
from boxstep_brax.guidance import guidance_targets, relocation_transit
from boxstep_brax.task import DEFAULT_TASK as T

SPEED = 0.5


@pytest.fixture(scope="module")
def plan():
  from planners.cmgmp import plan_motion
  plan = plan_motion(seed=1).plan  # pivots onto the step, then one relocation from the box's top to its rear
  assert plan.relocation.sum() == 1
  return plan


def clear_of_box_and_ground(points, box_pose, margin=1e-9):
  with jax.enable_x64(True):
    gaps = np.array([float(finger_gap(np.asarray(box_pose), p, T)) for p in points])
  ground = np.asarray(floor_height(points[:, 0], T)) + T.finger_radius
  return bool(np.all(gaps >= -margin) and np.all(points[:, 1] >= ground - margin))


def test_speed_zero_gives_the_plan_states_as_they_are(plan):
  targets, in_transit = guidance_targets(plan, 0.0)
  np.testing.assert_array_equal(targets, np.concatenate([plan.box, plan.finger], axis=1))
  assert not in_transit.any()


def test_a_transit_holds_the_box_and_moves_the_finger_round_it_at_the_speed(plan):
  targets, in_transit = guidance_targets(plan, SPEED)
  # Outside the transit, the plan's own states in their order.
  np.testing.assert_array_equal(targets[~in_transit], np.concatenate([plan.box, plan.finger], axis=1))
  k = int(np.flatnonzero(plan.relocation)[0])
  transit = np.flatnonzero(in_transit)
  assert transit[0] == k and np.all(np.diff(transit) == 1)  # one block, where the plan jumped
  np.testing.assert_array_equal(targets[transit, 0:3], np.tile(plan.box[k - 1], (len(transit), 1)))
  # From the old contact to the new one, no step longer than speed × dt.
  finger = targets[transit[0] - 1:transit[-1] + 2, 3:5]
  np.testing.assert_allclose(finger[0], plan.finger[k - 1, :2])
  np.testing.assert_allclose(finger[-1], plan.finger[k, :2])
  steps = np.linalg.norm(np.diff(finger, axis=0), axis=1)
  assert steps.max() <= SPEED * T.control_dt + 1e-9
  length = steps.sum()
  straight = np.linalg.norm(plan.finger[k, :2] - plan.finger[k - 1, :2])
  assert length > straight  # round the box, not through it
  assert len(transit) + 1 == int(np.ceil(length / (SPEED * T.control_dt) - 1e-9))
  assert clear_of_box_and_ground(targets[transit, 3:5], plan.box[k - 1])


def side(box_pose, which):
  x, z = box_pose[:2]
  off = T.box_half + T.finger_radius
  return np.array({"left": (x - off, z), "right": (x + off, z), "top": (x, z + off)}[which])


def test_the_short_way_round_unless_it_goes_through_the_floor():
  box = np.array([0.0, T.box_half, 0.0])  # on the floor
  # Left face to top: the short way, over the top-left corner.
  path = relocation_transit(box, side(box, "left"), side(box, "top"), T, SPEED)
  assert path[:, 0].min() < box[0] - T.box_half and path[:, 0].max() <= box[0] + 1e-9
  # Left face to right face: both ways are as long; the one under the box is in the floor, so over the top.
  path = relocation_transit(box, side(box, "left"), side(box, "right"), T, SPEED)
  assert path[:, 1].max() > box[1] + T.box_half + T.finger_radius
  assert clear_of_box_and_ground(path, box)


def test_a_turned_box_is_walked_round_in_its_own_frame():
  box = np.array([0.0, 0.6, 0.3])  # held up in the air, turned: only the box is in the way
  theta = box[2]
  rot = np.array([[np.cos(theta), np.sin(theta)], [-np.sin(theta), np.cos(theta)]])
  start = box[:2] + rot @ np.array([-(T.box_half + T.finger_radius), 0.0])
  end = box[:2] + rot @ np.array([T.box_half + T.finger_radius, 0.0])
  path = relocation_transit(box, start, end, T, SPEED)
  assert clear_of_box_and_ground(path, box)


def test_bad_speed_is_refused(plan):
  for bad in (-0.1, float("nan"), float("inf")):
    with pytest.raises(ValueError, match="transit_speed"):
      guidance_targets(plan, bad)


def test_the_guided_reward_targets_the_transit(plan):
  from boxstep_brax.env import BoxStepEnv
  from boxstep_brax.loss import GUIDED
  from boxstep_brax.reward import PlanRewardWrapper

  env = BoxStepEnv(T, solver_iterations=1)
  with_transit = PlanRewardWrapper(env, plan, GUIDED, transit_speed=SPEED)
  targets, in_transit = guidance_targets(plan, SPEED)
  assert with_transit.plan_length == len(targets) == len(plan) + in_transit.sum()
  assert PlanRewardWrapper(env, plan, GUIDED, transit_speed=0.0).plan_length == len(plan)
  # A finger halfway round the box, the box where the plan left it: the nearest target is in the transit.
  middle = int(np.flatnonzero(in_transit)[in_transit.sum() // 2])
  x = np.concatenate([targets[middle], np.zeros(6)])
  assert int(with_transit.first_index(x)) == middle
