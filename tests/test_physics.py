"""The differentiable step against converged MuJoCo C, and the basic behaviour of the env's physics."""

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from boxstep_brax.model import REFERENCE_ITERATIONS, mj_model
from boxstep_brax.physics import DEFAULT_SOLVER_ITERATIONS, unrolled_step

GAP = 0.002  # start bodies just apart: an exactly-touching start gives solver-dependent first impulses
STEPS = 100  # 1 s

# name: (qpos0, ctrl, steps compared)
CASES = {
    # 8 N at the centre height: the box slides on the floor (8 N > μmg = 4.9 N) without tipping.
    "slide": ([0.0, 0.25, 0.0, -0.30 - GAP, 0.25, 0.0], [8.0, 0.0, 0.0], STEPS),
    # 13 N high on the face of a box standing against the riser: it pivots about the step edge. Tipping
    # away from a balance amplifies any difference exponentially (MJX at 100 iterations departs from C as
    # much), so the comparison covers the first 0.6 s, by which the box has turned by > 0.02 rad.
    "pivot": ([0.75 - GAP, 0.25, 0.0, 0.45 - 2 * GAP, 0.40, 0.0], [13.0, 0.0, 0.0], 60),
    # The box resting on the step top, the finger away: nothing moves.
    "rest_step": ([2.5, 0.45, 0.0, 2.0, 0.6, 0.0], [0.0, 0.0, 0.0], STEPS),
}


def reference_rollout(task, qpos0, ctrl, steps):
  m = mj_model(task, iterations=REFERENCE_ITERATIONS, ls_iterations=50)
  d = mujoco.MjData(m)
  d.qpos[:] = qpos0
  out = []
  for _ in range(steps):
    d.ctrl[:] = ctrl
    mujoco.mj_step(m, d)
    out.append(d.qpos.copy())
  return np.array(out)


def unrolled_rollouts(task, qpos0, ctrl, steps, float64):
  """Rollouts of the env's differentiable step for a batch of cases, in one compile."""
  with jax.enable_x64(float64):
    dtype = jp.float64 if float64 else jp.float32
    mx = mjx.put_model(mj_model(task, iterations=1))

    def rollout(q0, u):
      d = mjx.make_data(mx).replace(qpos=q0)

      def body(d, _):
        d = unrolled_step(mx, d.replace(ctrl=u), DEFAULT_SOLVER_ITERATIONS)
        return d, d.qpos

      return jax.lax.scan(body, d, None, length=steps)[1]

    out = jax.jit(jax.vmap(rollout))(jp.asarray(qpos0, dtype), jp.asarray(ctrl, dtype))
    assert out.dtype == dtype
    return np.asarray(out, dtype=np.float64)


@pytest.fixture(scope="module", params=[False, True], ids=["float32", "float64"])
def trajectories(request, task):
  names = list(CASES)
  qpos0 = np.array([CASES[n][0] for n in names])
  ctrl = np.array([CASES[n][1] for n in names])
  ours = unrolled_rollouts(task, qpos0, ctrl, STEPS, request.param)
  return {n: ours[i] for i, n in enumerate(names)}


@pytest.mark.parametrize("case", list(CASES))
def test_unrolled_step_matches_converged_mujoco(trajectories, task, case):
  qpos0, ctrl, steps = CASES[case]
  ref = reference_rollout(task, qpos0, ctrl, steps)
  ours = trajectories[case][:steps]
  pos_err = np.abs(ours[:, [0, 1, 3, 4]] - ref[:, [0, 1, 3, 4]]).max()
  ang_err = np.abs(ours[:, 2] - ref[:, 2]).max()
  assert pos_err < 1e-3, f"{case}: position off by {pos_err:.2e} m"
  assert ang_err < 1e-2, f"{case}: box angle off by {ang_err:.2e} rad"
  if case == "slide":
    assert ref[-1, 0] - qpos0[0] > 0.3  # it really slid
  if case == "pivot":
    assert ref[-1, 2] > 0.02  # it really turned about the edge


def test_box_at_rest_stays_put(task):
  # On the floor and on the step top, finger away; drift measured after the contacts settle (0.1 s).
  qpos0 = np.array([[0.0, 0.25, 0.0, -1.0, 0.6, 0.0], [2.5, 0.45, 0.0, 2.0, 0.6, 0.0]])
  ours = unrolled_rollouts(task, qpos0, np.zeros((2, 3)), 200, float64=False)
  drift = np.abs(ours[:, -1, :3] - ours[:, 10, :3]).max()
  assert drift < 1e-3, f"box drifted {drift:.2e} over 2 s at rest"


def _calls(jaxpr, name):
  return [e for e in jaxpr.eqns if e.primitive.name in ("pjit", "jit") and e.params.get("name") == name]


def test_the_step_is_traced_once_per_program_and_its_solver_iteration_once_per_step(task):
  # What makes an epoch's trace shorter (boxstep_brax/physics.py): every call of the step in a program shares
  # one traced jaxpr, and so do the K - 1 solver iterations inside it.
  mx = mjx.put_model(mj_model(task, iterations=1))
  d = mjx.make_data(mx)
  program = jax.make_jaxpr(lambda d: unrolled_step(mx, unrolled_step(mx, d, DEFAULT_SOLVER_ITERATIONS),
                                                   DEFAULT_SOLVER_ITERATIONS))(d).jaxpr
  steps = _calls(program, "unrolled_step")
  assert len(steps) == 2 and steps[0].params["jaxpr"] is steps[1].params["jaxpr"]
  solves = _calls(steps[0].params["jaxpr"].jaxpr, "solve")
  assert len(solves) == DEFAULT_SOLVER_ITERATIONS - 1
  assert len({id(e.params["jaxpr"]) for e in solves}) == 1
