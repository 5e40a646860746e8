"""The planar CMGMP planner: geometry, exact mode enumeration, mechanics, the search, the checker.

The ten plans (seeds 0-9) are made once per session (about 1-2 s each on 2 cores) and shared.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from boxstep_brax.task import DEFAULT_TASK, TaskSpec
from planners import geometry as geo
from planners import mechanics as mech
from planners.check import check_plan
from planners.cmgmp import plan_fewest_relocations, plan_motion
from planners.modes import enumerate_modes, mode_label, parse_mode_label
from planners.params import PlannerParams

TASK = DEFAULT_TASK
A = TASK.box_half
TOL = 1e-3
SEEDS = range(10)


def contacts_at(pose, task: TaskSpec = TASK):
  env = geo.environment(task)
  return geo.detect_contacts(env, np.asarray(pose, dtype=float), task.box_half, TOL)


def labels_at(pose, task: TaskSpec = TASK) -> set[str]:
  pose = np.asarray(pose, dtype=float)
  c = contacts_at(pose, task)
  return {mode_label(c.names, m) for m in enumerate_modes(c.normal_rows(pose), c.tangent_rows(pose))}


def labels(*modes: str) -> set[str]:
  return set(modes)


# --- geometry ------------------------------------------------------------------------------------------------

def test_screw_motion_pivots_about_a_fixed_point():
  pose = np.array([0.3, 0.25, 0.0])
  corner = geo.box_corners(pose, A)[1]
  r = pose[:2] - corner
  twist = np.array([r[1], -r[0], 1.0])  # ω = 1 about the corner: centre velocity ω (r_z, −r_x)
  for angle in (0.3, 1.2, math.pi / 2):
    moved = geo.advance(pose, twist, angle)
    np.testing.assert_allclose(geo.box_corners(moved, A)[1], corner, atol=1e-12)
    np.testing.assert_allclose(geo.twist_between(pose, moved), twist * angle, atol=1e-12)
  # Positive θ tips the box's top toward +x (the task's convention).
  assert geo.box_corners(geo.advance(pose, twist, 0.1), A)[2][0] > geo.box_corners(pose, A)[2][0]


def test_contacts_and_penetration_on_the_floor_and_at_the_step():
  env = geo.environment(TASK)
  assert contacts_at(TASK.start_pose).names == ("c0@floor", "c1@floor")
  assert geo.penetration(env, np.array(TASK.start_pose), A) == pytest.approx(0.0, abs=1e-12)
  assert geo.penetration(env, np.array([0.0, A - 0.01, 0.0]), A) == pytest.approx(0.01)
  at_step = np.array([TASK.step_x - A, A, 0.0])
  assert set(contacts_at(at_step).names) == {"c0@floor", "c1@floor", "c1@riser", "edge@f1"}
  # Pushed 1 cm into the step: the step edge lies inside the box.
  assert geo.penetration(env, at_step + [0.01, 0, 0], A) == pytest.approx(0.01)
  # The finger behind the start box clears the floor; one below the box does not.
  behind = geo.FingerContact(face=3, u=-0.1)
  below = geo.FingerContact(face=0, u=0.0)
  assert geo.finger_clearance(env, np.array(TASK.start_pose), behind, A, TASK.finger_radius)[0] > 0
  assert geo.finger_clearance(env, np.array(TASK.start_pose), below, A, TASK.finger_radius)[0] < 0


# --- contact modes -------------------------------------------------------------------------------------------

def test_modes_box_flat_on_the_floor():
  # Two corners on the floor, normal velocities z ± aω, common tangential velocity x − aω.
  # Both touching: the tangential velocities are equal, so stick/stick, slide+/slide+, slide-/slide- only;
  # one lifting (ω of the right sign) leaves the other free: stick, slide+ or slide-; both lifting.
  assert labels_at(TASK.start_pose) == labels(
      "c0@floor:sep c1@floor:sep",
      "c0@floor:stick c1@floor:stick", "c0@floor:slide+ c1@floor:slide+", "c0@floor:slide- c1@floor:slide-",
      "c0@floor:sep c1@floor:stick", "c0@floor:sep c1@floor:slide+", "c0@floor:sep c1@floor:slide-",
      "c0@floor:stick c1@floor:sep", "c0@floor:slide+ c1@floor:sep", "c0@floor:slide- c1@floor:sep")


def test_modes_box_pivoting_on_one_corner():
  theta = 0.4
  z = A * (math.cos(theta) + math.sin(theta))  # lowest corner (c1 for θ > 0) on the floor
  pose = (0.2, z, theta)
  assert contacts_at(pose).names == ("c1@floor",)
  # One contact: every state is possible (lift off, pivot, slide either way while pivoting).
  assert labels_at(pose) == labels("c1@floor:sep", "c1@floor:stick", "c1@floor:slide+", "c1@floor:slide-")


def test_modes_box_against_the_step_corner():
  # v = (x, z, ω). Normal / tangential velocities (a = 0.25, the edge 0.05 below the centre):
  #   c0@floor  z + aω / x − aω       c1@floor  z − aω / x − aω
  #   c1@riser −x + aω / z − aω       edge@f1  −x + 0.05ω / z − aω
  # c1's floor normal is its riser tangent and its floor tangent the negated riser normal, so c1 is
  # (sep, sep), (sep, slide+), (slide-, sep) or (stick, stick) on (floor, riser); working through the edge
  # and c0 in each case gives exactly these ten modes (no sliding into the step, no lifting through it).
  h = TASK.step_height
  assert A - h == pytest.approx(0.05)
  pose = (TASK.step_x - A, A, 0.0)
  c, e = "c0@floor:", "c1@floor:"
  assert labels_at(pose) == labels(
      f"{c}sep {e}sep c1@riser:sep edge@f1:sep", f"{c}slide- {e}sep c1@riser:sep edge@f1:sep",
      f"{c}sep {e}sep c1@riser:sep edge@f1:slide+",
      f"{c}sep {e}sep c1@riser:slide+ edge@f1:sep", f"{c}stick {e}sep c1@riser:slide+ edge@f1:sep",
      f"{c}sep {e}sep c1@riser:slide+ edge@f1:slide+",
      f"{c}slide- {e}slide- c1@riser:sep edge@f1:sep",
      f"{c}sep {e}slide- c1@riser:sep edge@f1:sep",
      f"{c}sep {e}slide- c1@riser:sep edge@f1:stick",   # the pivot about the step edge
      f"{c}stick {e}stick c1@riser:stick edge@f1:stick")


def test_mode_labels_round_trip_and_reject_garbage():
  label = "c0@floor:slide+ c1@floor:slide+"
  assert parse_mode_label(label) == {"c0@floor": "slide+", "c1@floor": "slide+"}
  assert parse_mode_label("free") == {}
  for bad in ("", "c0@floor:glide", "c0floor:stick", "c0@floor:stick c0@floor:sep"):
    with pytest.raises(ValueError):
      parse_mode_label(bad)


# --- mechanics -----------------------------------------------------------------------------------------------

def floor_modes():
  pose = np.array(TASK.start_pose)
  c = contacts_at(pose)
  return pose, c, enumerate_modes(c.normal_rows(pose), c.tangent_rows(pose))


def by_label(c, modes):
  return {mode_label(c.names, m): m for m in modes}


def test_push_low_on_the_floor_slides_only_beyond_mu_m_g():
  pose, c, modes = floor_modes()
  low = geo.finger_contact_from_point(np.array([-A, -0.1]), A)
  mu_mg = TASK.floor_friction * TASK.box_mass * TASK.gravity
  cfg = mech.MechanicsConfig(inertia_gain=1.0)  # quasi-dynamic: a net force moves the box
  weak = mech.responses(pose, c, modes, low, np.array([0.8 * mu_mg, 0.0]), TASK, cfg)
  strong = mech.responses(pose, c, modes, low, np.array([1.2 * mu_mg, 0.0]), TASK, cfg)
  names = lambda r: {mode_label(c.names, m) for m in r}
  assert names(weak) == {"c0@floor:stick c1@floor:stick"}
  assert names(strong) == {"c0@floor:slide+ c1@floor:slide+"}
  (twist,) = strong.values()
  assert twist[0] > 0 and abs(twist[1]) < 1e-6 and abs(twist[2]) < 1e-6


def test_planning_qp_pushes_the_box_along_the_floor_with_a_feasible_force():
  pose, c, modes = floor_modes()
  slide = by_label(c, modes)["c0@floor:slide+ c1@floor:slide+"]
  low = geo.finger_contact_from_point(np.array([-A, -0.1]), A)
  res = mech.solve_mechanics(pose, c, slide, low, np.array([0.1, 0.0, 0.0]), TASK)
  assert res is not None
  np.testing.assert_allclose(res.twist, [0.1, 0.0, 0.0], atol=1e-6)
  total = res.env_forces.sum(axis=0) + res.finger_force
  np.testing.assert_allclose(total, [0.0, TASK.box_mass * TASK.gravity], atol=1e-5)
  # Friction on the box is exactly μ times the normal force, against the motion.
  np.testing.assert_allclose(res.env_forces[:, 0], -TASK.floor_friction * res.env_forces[:, 1], atol=1e-6)
  assert np.all(np.abs(res.finger_force) <= TASK.force_limit)


def test_pushing_high_with_finger_friction_tips_the_box():
  pose, c, modes = floor_modes()
  tip = by_label(c, modes)["c0@floor:sep c1@floor:stick"]
  r = pose[:2] - geo.box_corners(pose, A)[1]
  v_tip = 0.1 * np.array([r[1], -r[0], 1.0])  # rotation about the front corner c1, top toward the step
  high = geo.finger_contact_from_point(np.array([-A, 0.2]), A)
  low = geo.finger_contact_from_point(np.array([-A, -0.1]), A)
  res = mech.solve_mechanics(pose, c, tip, high, v_tip, TASK)
  assert res is not None
  np.testing.assert_allclose(res.twist, v_tip, atol=1e-6)
  assert res.finger_force[1] > 0  # the finger's friction lifts the back while it pushes
  # Without finger friction the horizontal push needed (m g a / 0.45 m) exceeds what the floor's
  # friction resists: the corner slides instead; pushing low has too short a lever.
  frictionless = dataclasses.replace(TASK, finger_friction=0.0)
  assert mech.solve_mechanics(pose, c, tip, high, v_tip, frictionless) is None
  assert mech.solve_mechanics(pose, c, tip, low, v_tip, TASK) is None


def test_prescribed_pushes_high_on_the_face_tip_slide_or_hold():
  # Quasi-dynamic responses to a given finger force at 0.2 above the centre: forward and up (the finger's
  # friction lifting the back) tips the box about its front corner; horizontal and strong slides it; weak
  # holds. Each response is the only mode in which the box can answer that push.
  pose, c, modes = floor_modes()
  high = geo.finger_contact_from_point(np.array([-A, 0.2]), A)
  cfg = mech.MechanicsConfig(inertia_gain=1.0)
  cases = {(3.5, 2.5): "c0@floor:sep c1@floor:stick", (5.5, 0.0): "c0@floor:slide+ c1@floor:slide+",
           (2.0, 1.0): "c0@floor:stick c1@floor:stick"}
  for force, expected in cases.items():
    response = mech.responses(pose, c, modes, high, np.array(force), TASK, cfg)
    assert {mode_label(c.names, m) for m in response} == {expected}, force
  (tip,) = mech.responses(pose, c, modes, high, np.array([3.5, 2.5]), TASK, cfg).values()
  assert tip[2] > 0  # clockwise: the top toward the step


def test_static_stability_without_finger():
  pose, c, _ = floor_modes()
  assert mech.statically_stable(pose, c, TASK)
  leaning = np.array([TASK.step_x - A + 0.02, 0.3, 0.3])  # tipped on the edge, centre behind it
  env = geo.environment(TASK)
  cs = geo.detect_contacts(env, leaning, A, 0.05)
  assert not mech.statically_stable(leaning, cs, TASK)


# --- the search ----------------------------------------------------------------------------------------------

@pytest.fixture(scope="session")
def outcomes():
  return {seed: plan_motion(TASK, PlannerParams(), seed) for seed in SEEDS}


@pytest.mark.parametrize("seed", SEEDS)
def test_plan_found_checked_and_on_top_of_the_step(outcomes, seed):
  outcome = outcomes[seed]
  assert outcome.found, f"seed {seed}: best node {outcome.search.best_distance(TASK):.3f} m from the goal"
  plan = outcome.plan
  assert check_plan(plan) == []
  last = plan.box[-1]
  assert np.linalg.norm(last[:2] - np.array(TASK.goal_pose[:2])) <= TASK.goal_threshold
  assert TASK.step_x + A - 1e-6 <= last[0] <= TASK.step_end - A
  assert last[1] == pytest.approx(TASK.step_height + A, abs=2e-3)
  np.testing.assert_allclose(plan.box[0], TASK.start_pose)
  # Over the edge: the box turned a quarter turn (it rests on a side face on the step).
  turn = (plan.box[-1, 2] - plan.box[0, 2]) / (math.pi / 2)
  assert abs(turn - round(turn)) < 0.02 and round(turn) != 0
  assert any("edge@f" in m and "edge@f1:sep" not in m for m in plan.mode)


def test_plans_at_the_control_rate_with_relocations_marked(outcomes):
  for outcome in outcomes.values():
    plan = outcome.plan
    np.testing.assert_allclose(np.diff(plan.t), TASK.control_dt, rtol=1e-9)
    assert not plan.relocation[0]
    for k in np.flatnonzero(plan.relocation):
      np.testing.assert_array_equal(plan.box[k], plan.box[k - 1])  # the box waits while the finger jumps
      assert not np.allclose(plan.contact_body[k], plan.contact_body[k - 1])
      resting = contacts_at(plan.box[k])
      assert mech.statically_stable(plan.box[k], resting, TASK)  # the environment alone holds it
    # Without a relocation, the finger's body-frame contact does not change.
    same = ~plan.relocation[1:]
    np.testing.assert_array_equal(plan.contact_body[1:][same], plan.contact_body[:-1][same])
    assert plan.planner["algorithm"] == "cmgmp-planar"


def test_search_is_deterministic_per_seed(outcomes):
  again = plan_motion(TASK, PlannerParams(), 0)
  assert again.plan.equals(outcomes[0].plan)


def test_the_plan_with_the_fewest_relocations_is_kept_earliest_seed_among_equals(outcomes):
  seeds = sorted(outcomes)
  best, tries = plan_fewest_relocations(TASK, PlannerParams(), seeds)
  counts = {seed: int(outcomes[seed].plan.relocation.sum()) for seed in seeds}
  assert [(t.seed, t.relocations) for t in tries] == list(counts.items())
  fewest = min(counts.values())
  assert best.plan.seed == min(seed for seed in seeds if counts[seed] == fewest)
  assert best.plan.equals(outcomes[best.plan.seed].plan)


def test_a_try_without_a_plan_is_kept_only_when_no_try_found_one(outcomes, monkeypatch):
  import planners.cmgmp
  failed = plan_motion(TASK, PlannerParams(max_samples=2), 0)
  assert not failed.found
  by_seed = {100: failed, 101: failed, 1: outcomes[1]}
  monkeypatch.setattr(planners.cmgmp, "plan_motion", lambda task, params, seed, progress=None: by_seed[seed])
  for order in ([100, 1], [1, 100]):
    best, tries = plan_fewest_relocations(TASK, PlannerParams(), order)
    assert best is outcomes[1] and sorted(t.found for t in tries) == [False, True]
  best, tries = plan_fewest_relocations(TASK, PlannerParams(), [100, 101])
  assert not best.found and best is failed


def test_no_plan_within_a_tiny_budget():
  outcome = plan_motion(TASK, PlannerParams(max_samples=2), 0)
  assert not outcome.found
  assert 0 < outcome.search.best_distance(TASK) < np.linalg.norm(
      np.array(TASK.goal_pose[:2]) - np.array(TASK.start_pose[:2]))


# --- the checker ---------------------------------------------------------------------------------------------

def altered(plan, **arrays):
  fields = {k: getattr(plan, k).copy() for k in ("t", "box", "finger", "contact_body", "mode", "relocation")}
  fields.update(arrays)
  return dataclasses.replace(plan, **fields)


def test_checker_finds_broken_plans(outcomes):
  plan = outcomes[0].plan
  k = len(plan) // 3
  box = plan.box.copy(); box[k, 1] -= 0.02
  assert any("penetrates" in p for p in check_plan(altered(plan, box=box)))
  finger = plan.finger.copy(); finger[k, 0] -= 0.05
  assert any("not in contact" in p for p in check_plan(altered(plan, finger=finger)))
  box = plan.box.copy(); box[k:, 0] += 0.1; box[k:, 1] += 0.1
  problems = check_plan(altered(plan, box=box))
  assert any("jumps" in p for p in problems)
  mode = plan.mode.copy(); mode[k] = "free"
  assert any("no quasi-static forces" in p for p in check_plan(altered(plan, mode=mode)))
  # Claiming the floor-pushing states stick, while the box slides along the floor.
  sliding = [i for i, m in enumerate(plan.mode) if m == "c0@floor:slide+ c1@floor:slide+"]
  assert sliding
  mode = plan.mode.copy(); mode[sliding[1]] = "c0@floor:stick c1@floor:stick"
  assert any("labelled stick but slips" in p for p in check_plan(altered(plan, mode=mode)))
  short = altered(plan, **{f: getattr(plan, f)[: len(plan) // 2] for f in
                           ("t", "box", "finger", "contact_body", "mode", "relocation")})
  assert any("from the goal" in p for p in check_plan(short))
  # A finger pushing 10 times harder than the actuator can: scale gravity up instead.
  heavy = dataclasses.replace(plan, task=dataclasses.replace(TASK, box_mass=10.0))
  assert any("no quasi-static forces" in p for p in check_plan(heavy))


def test_planner_refuses_unplannable_tasks():
  from boxstep_brax.errors import BoxstepError
  from planners.rrt import check_task_plannable

  bad = TaskSpec()
  object.__setattr__(bad, "goal_pose", (2.5, 0.3, 0.0))  # inside the step (bypassing the spec's check)
  with pytest.raises(BoxstepError, match="inside the step"):
    check_task_plannable(bad)
  object.__setattr__(bad, "goal_pose", (9.0, 0.45, 0.0))
  with pytest.raises(BoxstepError, match="outside the workspace"):
    check_task_plannable(bad)
