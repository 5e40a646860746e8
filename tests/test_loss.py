"""Eq. (1): each term against a hand computation, the presets, finite gradients, the nearest plan state."""

import math

import jax
import jax.numpy as jp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boxstep_brax import DEFAULT_TASK, BoxstepError
from boxstep_brax.loss import (GUIDED, GUIDED_W_OG, UNGUIDED, LossWeights, loss, loss_terms, nearest_plan_index,
                               wrap_quarter_turn)
from plans import step_plan

T = DEFAULT_TASK
A, R = T.box_half, T.finger_radius
GOAL = jp.asarray(T.goal_pose)
ALL_ONES = LossWeights(w_og=1, w_oo=1, w_mm=1, w_ov=1, w_mv=1, w_mo=1, finger_angle_scale=1)

loss_jit = jax.jit(loss, static_argnames=("weights", "task"))
terms_jit = jax.jit(loss_terms, static_argnames=("weights", "task"))
grad_jit = jax.jit(jax.grad(loss), static_argnames=("weights", "task"))


def state(box, finger, v_box=(0, 0, 0), v_finger=(0, 0, 0)):
  return jp.asarray(np.r_[box, finger, v_box, v_finger], dtype=jp.float32)


def test_each_term_matches_hand_computation():
  # Box at (1, 0.5) turned 0.1 rad; finger 0.03 m left of its −x face (centre height): gap 0.03.
  x = state((1.0, 0.5, 0.1), (0.0, 0.0, 0.0), (0.5, -0.25, 2.0), (1.0, 2.0, -3.0))
  box_pose = jp.array([1.0, 0.5, 0.1])
  face_normal_world = jp.array([-math.cos(0.1), math.sin(0.1)])  # the box's −x axis in the world
  finger_xz = box_pose[:2] + (A + R + 0.03) * face_normal_world
  x = x.at[3:5].set(finger_xz)
  x_d = jp.array([0.8, 0.6, 0.1 + math.pi / 2 + 0.2, 0.0, 0.3, 0.5])
  terms = terms_jit(x, x_d, GOAL, ALL_ONES, T)
  fx, fz = float(finger_xz[0]), float(finger_xz[1])
  assert float(terms.og) == pytest.approx((1.0 - 2.5) ** 2 + (0.5 - 0.45) ** 2, rel=1e-5)
  # Box angle error: 0.1 − (0.1 + π/2 + 0.2) ≡ −0.2 modulo π/2.
  assert float(terms.oo) == pytest.approx(0.2 ** 2 + 0.1 ** 2 + 0.2 ** 2, rel=1e-4)
  assert float(terms.mm) == pytest.approx(fx ** 2 + (fz - 0.3) ** 2 + 0.5 ** 2, rel=1e-4)
  assert float(terms.ov) == pytest.approx(0.25 + 0.0625 + 4.0)
  assert float(terms.mv) == pytest.approx(1 + 4 + 9)
  assert float(terms.mo) == pytest.approx(0.03, abs=1e-5)
  total = float(loss_jit(x, x_d, GOAL, ALL_ONES, T))
  assert total == pytest.approx(sum(float(t) for t in terms), rel=1e-5)


def test_penetration_counts_as_positive_gap_term():
  x = state((0.0, 0.25, 0.0), (-A - R + 0.02, 0.25, 0.0))  # finger 2 cm into the face
  assert float(terms_jit(x, jp.zeros(6), GOAL, ALL_ONES, T).mo) == pytest.approx(0.02, abs=1e-5)


def test_finger_angle_wraps_at_two_pi_and_box_angle_at_quarter_turn():
  x = state((0.0, 0.25, 3 * math.pi / 2 + 0.05), (0.0, 0.0, 2 * math.pi - 0.1))
  terms = terms_jit(x, jp.zeros(6), GOAL, ALL_ONES, T)
  assert float(terms.oo) == pytest.approx(0.25 ** 2 + 0.05 ** 2, rel=1e-3)
  assert float(terms.mm) == pytest.approx(0.1 ** 2, rel=1e-3)
  no_finger_angle = ALL_ONES.replace(finger_angle_scale=0.0)
  assert float(terms_jit(x, jp.zeros(6), GOAL, no_finger_angle, T).mm) == pytest.approx(0.0, abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.floats(-20, 20, allow_nan=False))
def test_quarter_turn_wrap_is_the_nearest_equivalent_angle(theta):
  w = float(wrap_quarter_turn(jp.float32(theta)))
  assert -math.pi / 4 - 1e-5 <= w < math.pi / 4 + 1e-5
  k = (theta - w) / (math.pi / 2)
  assert k == pytest.approx(round(k), abs=1e-3)


def test_presets_switch_the_right_terms_on():
  assert (UNGUIDED.w_og, UNGUIDED.w_ov, UNGUIDED.w_mv, UNGUIDED.w_mo) == (30, 0.5, 0.5, 1)
  assert UNGUIDED.w_oo == UNGUIDED.w_mm == 0 and not UNGUIDED.uses_plan
  assert (GUIDED.w_oo, GUIDED.w_mm, GUIDED.w_ov, GUIDED.w_mv, GUIDED.w_mo) == (25, 2, 0.125, 0, 0)
  assert GUIDED.w_og == GUIDED_W_OG == 0 and GUIDED.uses_plan
  # The sphere's angle is not tracked by default; the box's is.
  assert GUIDED.finger_angle_scale == UNGUIDED.finger_angle_scale == 0 and GUIDED.box_angle_scale == 1
  # One state whose every term is 1 (unit velocities, a unit gap, unit pose errors): L is Σ w_i.
  x = state((2.5, 1.45, 0.0), (2.5, 1.45 + A + R + 1.0, 0.0), (1, 0, 0), (0, 1, 0))
  x_d = jp.array([2.5, 0.45, 0.0, 2.5, 1.45 + A + R, 0.0])
  terms = terms_jit(x, x_d, GOAL, ALL_ONES, T)
  np.testing.assert_allclose(np.array(terms), 1.0, rtol=1e-5)
  for w in (UNGUIDED, GUIDED, GUIDED.replace(w_og=7.0)):
    expected = w.w_og + w.w_oo + w.w_mm + w.w_ov + w.w_mv + w.w_mo
    assert float(loss_jit(x, x_d, GOAL, w, T)) == pytest.approx(expected, rel=1e-5)


def test_weights_are_validated():
  with pytest.raises(BoxstepError, match="w_og"):
    LossWeights(w_og=-1.0)
  with pytest.raises(BoxstepError, match="w_mo"):
    LossWeights(w_mo=float("nan"))


# Finger positions relative to a box at the origin, θ = 0: on the face at zero gap, at the face itself
# (gap −r), in the corner region at zero gap, at the box centre, on the corner, and far away.
SPECIAL_FINGERS = [(-A - R, 0.0), (-A, 0.0), (-A - R / math.sqrt(2), A + R / math.sqrt(2)), (0.0, 0.0),
                   (-A, A), (0.0, A + R), (3.0, -2.0)]


@pytest.mark.parametrize("weights", [UNGUIDED, GUIDED, ALL_ONES], ids=["unguided", "guided", "all"])
@pytest.mark.parametrize("finger", SPECIAL_FINGERS)
def test_gradient_is_finite_at_special_points(weights, finger):
  x = state((0.0, 0.0, 0.0), (*finger, 0.0))
  # Targets at the wrap cuts too: angle differences of exactly ±π/4 (box) and π (finger).
  x_d = jp.array([0.1, 0.2, math.pi / 4, -0.4, 0.0, math.pi])
  g = grad_jit(x, x_d, GOAL, weights, T)
  assert np.all(np.isfinite(np.asarray(g)))
  if finger == (-A - R, 0.0):
    assert float(terms_jit(x, x_d, GOAL, weights, T).mo) == pytest.approx(0.0, abs=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-3, 3, allow_nan=False, width=32), min_size=18, max_size=18))
def test_gradient_is_finite_everywhere(values):
  x, x_d = jp.asarray(values[:12], jp.float32), jp.asarray(values[12:], jp.float32)
  assert np.all(np.isfinite(np.asarray(grad_jit(x, x_d, GOAL, ALL_ONES, T))))


@pytest.fixture(scope="module")
def plan():
  return step_plan()


def plan_configs(plan):
  return jp.concatenate([jp.asarray(plan.box), jp.asarray(plan.finger)], axis=1)


def test_nearest_plan_state_of_a_plan_state_is_itself(plan):
  configs = plan_configs(plan)
  states = jp.concatenate([configs, jp.zeros((len(plan), 6))], axis=1)
  found = jax.jit(jax.vmap(lambda x: nearest_plan_index(x, configs, GUIDED)))(states)
  np.testing.assert_array_equal(np.asarray(found), np.arange(len(plan)))


def test_nearest_plan_state_uses_the_quarter_turn_symmetry(plan):
  # The plan's top segment has θ = π/2; a box there at θ = 0 is the same body in the same place.
  configs = plan_configs(plan)
  k = len(plan) - 5
  x = jp.concatenate([configs[k], jp.zeros(6)]).at[2].set(0.0)
  assert int(nearest_plan_index(x, configs, GUIDED)) == k


def test_nearest_plan_state_needs_plan_weights(plan):
  with pytest.raises(BoxstepError, match="w_oo = w_mm = 0"):
    nearest_plan_index(jp.zeros(12), plan_configs(plan), UNGUIDED)
