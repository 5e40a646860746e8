import dataclasses

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest

from boxstep_brax import DEFAULT_TASK, TaskSpec, TaskSpecError
from boxstep_brax import geometry
from boxstep_brax.model import ASSET_XML, mj_model, mjcf_xml, REFERENCE_ITERATIONS


@pytest.mark.parametrize("field,value", [
    ("box_half", -0.1), ("box_mass", 0.0), ("finger_radius", 0.3), ("step_height", -0.2),
    ("goal_pose", (1.5, 0.1, 0.0)),      # inside the step
    ("goal_pose", (0.5, 0.25, 0.0)),     # on the floor, not on the step
    ("goal_pose", (9.0, 0.45, 0.0)),     # outside the workspace
    ("timestep", float("nan")), ("control_substeps", 0), ("floor_friction", -1.0),
])
def test_impossible_spec_is_refused_naming_the_field(field, value):
  with pytest.raises(TaskSpecError, match=field):
    dataclasses.replace(DEFAULT_TASK, **{field: value})


def test_spec_round_trips_through_dict():
  assert TaskSpec.from_dict(DEFAULT_TASK.to_dict()) == DEFAULT_TASK
  with pytest.raises(TaskSpecError, match="unknown field"):
    TaskSpec.from_dict({**DEFAULT_TASK.to_dict(), "colour": "red"})


def test_shipped_xml_is_the_generated_one():
  # The plain .xml for the viewer must not go stale against the generator.
  assert ASSET_XML.read_text() == mjcf_xml(DEFAULT_TASK, iterations=REFERENCE_ITERATIONS, ls_iterations=50)
  m = mujoco.MjModel.from_xml_path(str(ASSET_XML))
  assert (m.nq, m.nv, m.nu) == (6, 6, 3)


def test_model_reads_the_spec():
  t = dataclasses.replace(DEFAULT_TASK, box_half=0.3, step_height=0.25, force_limit=10.0,
                          start_pose=(0.0, 0.3, 0.0), goal_pose=(2.5, 0.55, 0.0))
  m = mj_model(t)
  box = m.geom("box")
  step = m.geom("step")
  np.testing.assert_allclose(box.size, [0.3, 0.3, 0.3])
  np.testing.assert_allclose(step.size[2] * 2, 0.25)
  np.testing.assert_allclose(m.actuator_ctrlrange[0], [-10, 10])
  assert m.opt.iterations == 1


def test_floor_height_on_both_sides_of_the_step_edge(task):
  e = task.step_x
  h = jax.vmap(lambda x: geometry.floor_height(x, task))(jp.array([e - 1e-3, e + 1e-3, task.step_end + 1e-3]))
  np.testing.assert_allclose(np.asarray(h), [0.0, task.step_height, 0.0])
  # A box straddling the edge rests on the step's corner, not inside it.
  assert float(geometry.resting_z(e - 0.1, task)) == pytest.approx(task.step_height + task.box_half)
  assert float(geometry.resting_z(e - task.box_half - 1e-3, task)) == pytest.approx(task.box_half)


def test_gap_agrees_with_mujoco_distance(task):
  m = mj_model(task)
  d = mujoco.MjData(m)
  box_id, finger_id = m.geom("box").id, m.geom("finger").id
  rng = np.random.default_rng(0)
  gap = jax.jit(lambda s: geometry.state_gap(s, task))
  fromto = np.zeros(6)
  compared = 0
  for _ in range(60):
    box = np.array([rng.uniform(-0.5, 0.5), rng.uniform(0.3, 1.0), rng.uniform(-np.pi, np.pi)])
    finger = box[:2] + rng.uniform(-0.5, 0.5, 2)
    d.qpos[:] = np.concatenate([box, finger, [0.0]])
    mujoco.mj_forward(m, d)
    dist = mujoco.mj_geomDistance(m, d, finger_id, box_id, 1.0, fromto)
    ours = float(gap(jp.array(np.concatenate([box, finger, [0.0], np.zeros(6)]))))
    if dist < 1.0 and ours > 0:  # mj_geomDistance reports distances up to distmax, positive only
      assert ours == pytest.approx(dist, abs=1e-4)
      compared += 1
  assert compared >= 20


def test_gap_gradient_is_finite_at_contact(task):
  s = jp.array([0.0, 0.25, 0.0, -0.30, 0.25, 0.0] + [0.0] * 6)
  g, dg = jax.value_and_grad(lambda s: geometry.state_gap(s, task))(s)
  assert abs(float(g)) < 1e-6
  assert np.all(np.isfinite(np.asarray(dg)))
