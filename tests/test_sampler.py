"""Algorithm 1: sampled states lie in their region, rest without penetration, touch admissibly, and cover G."""

import math

import jax
import jax.numpy as jp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boxstep_brax import DEFAULT_TASK, BoxstepError
from boxstep_brax import geometry as geo
from boxstep_brax.sampler import (DEFAULT_SAMPLER, SamplerConfig, sample_batch, sample_states,
                                  sampling_regions)
from plans import floor_only_plan, standing_plan, step_plan, top_only_plan

T = DEFAULT_TASK
A, R = T.box_half, T.finger_radius
C = DEFAULT_SAMPLER
TOL = 1e-4
BATCH = 64


@pytest.fixture(scope="module")
def regions():
  return sampling_regions(step_plan())


def test_regions_of_the_step_plan(regions):
  assert regions.G == pytest.approx((T.start_pose[0], T.goal_pose[0]))
  assert regions.G1 == pytest.approx((T.start_pose[0], T.step_x - A))
  assert regions.G2 == pytest.approx((T.step_x + A, T.goal_pose[0]))


def test_past_goal_extends_g_and_g2_beyond_the_goal_as_far_as_the_step_goes(regions):
  past = sampling_regions(step_plan(), past_goal=0.5)
  assert past.G == pytest.approx((T.start_pose[0], T.goal_pose[0] + 0.5))
  assert past.G2 == pytest.approx((T.step_x + A, T.goal_pose[0] + 0.5))
  assert past.G1 == regions.G1  # validation's region is the paper's
  far = sampling_regions(step_plan(), past_goal=100.0)
  assert far.G[1] == far.G2[1] == pytest.approx(T.step_x + T.step_length - A)
  x = np.asarray(sample_states(jax.random.PRNGKey(4), past, T, "G2", 256))
  check_states(x, past.G2)
  assert np.mean(x[:, 0] > T.goal_pose[0]) > 0.1
  for bad in (-0.1, float("nan")):
    with pytest.raises(BoxstepError, match="past_goal"):
      sampling_regions(step_plan(), past_goal=bad)


def test_g2_overhang_starts_at_the_riser_and_its_overhanging_boxes_rest_on_the_step(regions):
  wide = sampling_regions(step_plan(), g2_overhang=True)
  assert wide.G2 == pytest.approx((T.step_x, T.goal_pose[0]))
  assert (wide.G, wide.G1) == (regions.G, regions.G1)
  x = np.asarray(sample_states(jax.random.PRNGKey(3), wide, T, "G2", 512))
  check_states(x, wide.G2)
  over = x[:, 0] < T.step_x + A  # the rear overhangs the floor
  assert 0.05 < over.mean() < 0.3
  assert np.all(x[over, 1] >= T.step_height + A - TOL)  # on the step top, not down on the floor
  side = x[over, 3] < x[over, 0] - A
  assert 0.2 < side.mean() < 0.8  # the finger behind the box (in the air past the riser) or on its top


def box_corners(x):
  """(n, 4, 2) world corners of each state's box."""
  body = np.array([[-A, -A], [A, -A], [A, A], [-A, A]])
  th = x[:, 2]
  c, s = np.cos(th)[:, None], np.sin(th)[:, None]
  wx = x[:, :1] + c * body[:, 0] + s * body[:, 1]
  wz = x[:, 1:2] - s * body[:, 0] + c * body[:, 1]
  return np.stack([wx, wz], axis=-1)


def penetration_of_world(points):
  """Depth of points below the floor or inside the step block (0 where outside)."""
  px, pz = points[..., 0], points[..., 1]
  below_floor = np.maximum(-pz, 0.0)
  in_step_x = (px > T.step_x) & (px < T.step_end)
  inside_step = np.where(in_step_x, np.maximum(T.step_height - pz, 0.0), 0.0)
  return np.maximum(below_floor, inside_step)


def check_states(x, interval, config=C):
  x = np.asarray(x, dtype=np.float64)
  assert x.shape[1] == 12 and np.all(np.isfinite(x))
  lo, hi = interval
  assert np.all(x[:, 0] >= lo - 1e-6) and np.all(x[:, 0] <= hi + 1e-6)
  # Resting orientations only.
  assert np.all(np.isclose(x[:, 2], 0.0) | np.isclose(x[:, 2], math.pi / 2))
  # No box corner in the floor or the step, and the step's edge not inside the box.
  assert penetration_of_world(box_corners(x)).max() <= TOL
  edge = jp.array([T.step_x, T.step_height])
  sdf_edge = np.asarray(jax.vmap(lambda b: geo.box_sdf(b, edge, A))(jp.asarray(x[:, :3])))
  assert sdf_edge.min() >= -TOL
  # Lifted by at most ε above the resting height.
  lift = x[:, 1] - np.asarray(geo.resting_z(jp.asarray(x[:, 0]), T))
  assert lift.min() >= -TOL and lift.max() <= config.lift(T) + TOL
  # The finger: gap in [0, max_contact_gap], no finger in the floor or step, θ_m = 0.
  gap = np.asarray(jax.vmap(lambda s: geo.state_gap(s, T))(jp.asarray(x)))
  assert gap.min() >= -TOL and gap.max() <= T.max_contact_gap + TOL
  finger_bottom = x[:, 3:5] - np.array([0.0, R])
  assert penetration_of_world(finger_bottom).max() <= TOL
  assert np.all(x[:, 5] == 0.0)
  check_velocities(x, config)


def check_velocities(x, config):
  v_o, v_m = x[:, 6:9], x[:, 9:12]
  assert np.all(v_o[:, 0] >= -config.box_vx_back - TOL) and np.all(v_o[:, 0] <= config.box_vx_forward + TOL)
  assert np.all(np.abs(v_o[:, 2]) <= config.box_omega_max + TOL)
  # No bottom corner moves into the support, and the lift rate is bounded.
  sink = A * np.abs(v_o[:, 2]) - v_o[:, 1]
  assert sink.max() <= TOL
  assert np.all(v_o[:, 1] <= A * config.box_omega_max + config.box_vz_max + TOL)
  # Finger velocity within finger_rel_v_max of the box velocity at its contact (the contact lies within
  # half the box diagonal plus the gap of the centre).
  reach = A * math.sqrt(2) + T.max_contact_gap
  bound = np.hypot(*v_o[:, :2].T) + np.abs(v_o[:, 2]) * reach + config.finger_rel_v_max * math.sqrt(2)
  assert np.all(np.hypot(*v_m[:, :2].T) <= bound + TOL)
  assert np.all(np.abs(v_m[:, 2]) <= config.finger_omega_max + TOL)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), region=st.sampled_from(["G", "G1", "G2"]))
def test_sampled_states_are_admissible(regions, seed, region):
  x = sample_states(jax.random.PRNGKey(seed), regions, T, region, BATCH)
  check_states(x, regions.interval(region))


def test_contact_sets_per_region(regions):
  key = jax.random.PRNGKey(1)
  g1 = np.asarray(sample_states(key, regions, T, "G1", 256))
  g2 = np.asarray(sample_states(key, regions, T, "G2", 256))
  # On the floor: the finger is always at the face away from the step, within ±contact_span of z_o.
  assert np.all(g1[:, 3] < g1[:, 0] - A)
  assert np.all(np.abs(g1[:, 4] - g1[:, 1]) <= T.contact_span + TOL)
  # On the step: side contacts and top contacts both occur; top ones within ±contact_span of x_o.
  side = g2[:, 3] < g2[:, 0] - A
  top = g2[:, 4] > g2[:, 1] + A
  assert np.all(side ^ top) and 0.3 < side.mean() < 0.7
  assert np.all(np.abs(g2[top, 3] - g2[top, 0]) <= T.contact_span + TOL)
  assert np.all(np.abs(g2[side, 4] - g2[side, 1]) <= T.contact_span + TOL)
  # Both resting orientations occur.
  assert 0.3 < np.isclose(g1[:, 2], 0.0).mean() < 0.7


@pytest.mark.parametrize("region", ["G", "G1", "G2"])
def test_samples_cover_the_region(regions, region):
  x_o = np.asarray(sample_states(jax.random.PRNGKey(7), regions, T, region, 512))[:, 0]
  lo, hi = regions.interval(region)
  counts = np.histogram(x_o, bins=4, range=(lo, hi))[0]
  assert counts.sum() == 512 and counts.min() > 512 / 4 * 0.7, counts


def test_sampling_is_jittable_with_a_traced_region(regions):
  # The trainer picks G1 or G2 per epoch inside its own jit: the interval may be a traced array.
  intervals = jp.array([regions.G1, regions.G2])

  @jax.jit
  def draw(key, which):
    return sample_batch(key, intervals[which], 16, T)

  x = np.asarray(draw(jax.random.PRNGKey(3), 1))
  check_states(x, regions.G2)


def test_config_bounds_are_honoured(regions):
  config = SamplerConfig(lift_max=0.0, box_vx_back=0.0, box_vx_forward=0.0, box_omega_max=0.0, box_vz_max=0.0,
                         finger_rel_v_max=0.0, finger_omega_max=0.0)
  x = np.asarray(sample_states(jax.random.PRNGKey(5), regions, T, "G", 32, config))
  check_states(x, regions.G, config)
  np.testing.assert_allclose(x[:, 6:], 0.0, atol=1e-7)
  np.testing.assert_allclose(x[:, 1], np.asarray(geo.resting_z(jp.asarray(x[:, 0]), T)), atol=1e-6)


@pytest.mark.parametrize("plan_fn,message", [
    (standing_plan, "G is a single point"),
    (floor_only_plan, "G2 is empty"),
    (top_only_plan, "G1 is empty"),
])
def test_bad_plans_raise_clear_errors(plan_fn, message):
  with pytest.raises(BoxstepError, match=message):
    sampling_regions(plan_fn())


def test_bad_arguments_raise(regions):
  with pytest.raises(BoxstepError, match="region"):
    sample_states(jax.random.PRNGKey(0), regions, T, "G3", 4)
  with pytest.raises(BoxstepError, match="n must be"):
    sample_states(jax.random.PRNGKey(0), regions, T, "G", 0)
  with pytest.raises(BoxstepError, match="top_contact_prob"):
    SamplerConfig(top_contact_prob=1.5)


def test_region_membership_is_traceable(regions):
  x_o = jp.array([-0.1, 0.0, 0.5, 0.9, 1.3, 2.5, 2.6])
  inside = jax.jit(lambda x: regions.contains(x, "G"))(x_o)
  np.testing.assert_array_equal(np.asarray(inside), [False, True, True, True, True, True, False])
  np.testing.assert_array_equal(np.asarray(regions.contains(x_o, "G1")), [0, 1, 1, 0, 0, 0, 0])
  np.testing.assert_array_equal(np.asarray(regions.contains(x_o, "G2")), [0, 0, 0, 0, 1, 1, 0])
