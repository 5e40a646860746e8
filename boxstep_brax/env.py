"""`BoxStepEnv`: the box, the finger and the step as a Brax `PipelineEnv` on the MJX backend.

Observation: the paper's 12-dim state (x_o, z_o, θ_o, x_m, z_m, θ_m, then their velocities) — exactly
qpos and qvel, because the bodies sit at the world origin with planar joints. Action: the finger wrench
(f_x, f_z, τ) as a vector in [-1, 1]^3, scaled to the task's force and torque limits.

The reward is neutral (zero) here: the plan-conditioned reward wrapper defines it. `state.metrics` carries
the box's position error to the goal.
"""

from __future__ import annotations

import warnings

import jax
import jax.numpy as jp
from brax.base import Contact, Motion, Transform
from brax.envs.base import PipelineEnv, State
from brax.io import mjcf
from brax.mjx.base import State as PipelineState
from mujoco import mjx

from boxstep_brax.errors import BoxstepError
from boxstep_brax.model import mj_model
from boxstep_brax.physics import DEFAULT_SOLVER_ITERATIONS, unrolled_step
from boxstep_brax.task import DEFAULT_TASK, TaskSpec

STATE_SIZE = 12
ACTION_SIZE = 3


def _brax_fields(sys, data):
  """The brax-level views (q, qd, x, xd) of an MJX data, as `brax.mjx.pipeline` computes them."""
  x = Transform(pos=data.xpos[1:], rot=data.xquat[1:])
  cvel = Motion(vel=data.cvel[1:, 3:], ang=data.cvel[1:, :3])
  offset = data.xpos[1:, :] - data.subtree_com[sys.body_rootid[1:]]
  xd = Transform.create(pos=offset).vmap().do(cvel)
  return data.replace(q=data.qpos, qd=data.qvel, x=x, xd=xd)


def _unforwarded_pipeline_state(sys, q: jax.Array, qd: jax.Array) -> PipelineState:
  """The pipeline state `brax.mjx.pipeline.init` builds, without its `mjx.forward`: qpos and qvel set, every
  field MuJoCo derives from them (body poses, contacts, constraint rows) as `mjx.make_data` leaves them."""
  data = mjx.make_data(sys).replace(qpos=q, qvel=qd)
  # Brax's contact type, as pipeline.init converts MJX's (privately, so restated here; tests/test_env.py holds
  # the two states to one structure, shapes and dtypes).
  c = data.contact
  body = jp.asarray(sys.geom_bodyid)
  contact = Contact(link_idx=(body[c.geom1] - 1, body[c.geom2] - 1), elasticity=jp.zeros(c.pos.shape[0]),
                    **c.__dict__)
  data = PipelineState(q=q, qd=qd, x=None, xd=None, **dict(data.__dict__, contact=contact))
  return _brax_fields(sys, data)


def run_policy(env, policy, state: State, steps: int) -> State:
  """The env state after `steps` control steps of `policy` (observation -> action) from `state`: forward
  only, nothing kept on the way (a `fori_loop`), for measures of where a rollout ends."""
  return jax.lax.fori_loop(0, steps, lambda _, s: env.step(s, policy(s.obs)), state)


def trajectory(env, controller, state: State, steps: int) -> jax.Array:
  """The observations (steps, 12) after each of `steps` control steps of `controller` (env state -> action)
  from `state`, the initial one excluded: the rollout the evaluation, DAgger and the imitation expert keep."""
  def body(s, _):
    s = env.step(s, controller(s))
    return s, s.obs
  return jax.lax.scan(body, state, None, length=steps)[1]


class BoxStepEnv(PipelineEnv):
  """A finger (an actuated sphere) pushes a box from the floor onto a step, in the x-z plane."""

  def __init__(self, task: TaskSpec = DEFAULT_TASK, solver_iterations: int = DEFAULT_SOLVER_ITERATIONS,
               float64: bool | None = None, backend: str = "mjx", **kwargs):
    if backend != "mjx":
      raise BoxstepError(f"BoxStepEnv runs on the 'mjx' backend only, not {backend!r}")
    if not isinstance(solver_iterations, int) or solver_iterations < 1:
      raise BoxstepError(f"solver_iterations must be an integer >= 1, got {solver_iterations!r}")
    x64 = bool(jax.config.jax_enable_x64)
    if float64 is not None and bool(float64) != x64:
      raise BoxstepError(
          f"float64={float64} but jax_enable_x64 is {x64}: set JAX_ENABLE_X64={int(bool(float64))} "
          "(or build the env inside `with jax.enable_x64(...)`)")
    self.task = task
    self.solver_iterations = solver_iterations
    self.float64 = x64
    with warnings.catch_warnings():
      # Brax warns on every load that its System is unmaintained; we use it on purpose (only as the MJX model's
      # carrier; the physics is MJX's), and the warning, printed once per trainer, breaks the progress bars.
      warnings.filterwarnings("ignore", message="Brax System, piplines and environments", category=UserWarning)
      sys = mjcf.load_model(mj_model(task, iterations=1))
    super().__init__(sys=sys, backend="mjx", n_frames=task.control_substeps, **kwargs)
    self._action_scale = jp.array([task.force_limit, task.force_limit, task.torque_limit])
    self._goal = jp.array(task.goal_pose[:2])

  # -- states ---------------------------------------------------------------------------------------

  def start_state(self) -> jax.Array:
    """The task's start as a 12-dim state: box at its start pose, finger at its face, at rest."""
    t = self.task
    return jp.array(t.start_pose + t.start_finger + (0.0,) * 6)

  def reset(self, rng: jax.Array) -> State:
    del rng  # the start is deterministic; sampled resets go through `reset_to`
    return self.reset_to(self.start_state())

  def reset_to(self, state_vector: jax.Array, forward: bool = True) -> State:
    """An env state at a given 12-dim state, with forward kinematics and contacts computed.

    `forward=False` leaves out that `mjx.forward`: the pipeline state's derived fields (body poses,
    contacts) are then blank until the first step, which computes them from qpos and qvel anyway (the
    rollout is the same to the bit, tests/test_env.py). Rollouts in the trainer and the evaluation start so:
    the epoch's two resets took ~11 s of its 36 s of tracing at K = 6 on CPU (bench/RESULTS.md, 2026-12-20).
    """
    state_vector = jp.asarray(state_vector, dtype=float)
    q, qd = state_vector[:6], state_vector[6:]
    pipeline_state = self.pipeline_init(q, qd) if forward else _unforwarded_pipeline_state(self.sys, q, qd)
    obs = self._obs(pipeline_state)
    zero = jp.zeros((), dtype=obs.dtype)
    return State(pipeline_state=pipeline_state, obs=obs, reward=zero, done=zero,
                 metrics={"goal_error": self._goal_error(pipeline_state)}, info={})

  def step(self, state: State, action: jax.Array) -> State:
    ctrl = jp.clip(action, -1.0, 1.0) * self._action_scale
    pipeline_state = self.pipeline_step(state.pipeline_state, ctrl)
    metrics = dict(state.metrics, goal_error=self._goal_error(pipeline_state))
    return state.replace(pipeline_state=pipeline_state, obs=self._obs(pipeline_state),
                         reward=jp.zeros_like(state.reward), metrics=metrics)

  # -- physics --------------------------------------------------------------------------------------

  def pipeline_step(self, pipeline_state, action: jax.Array):
    """`n_frames` simulator steps, each with K Newton iterations unrolled (see `physics`)."""
    def frame(data, _):
      return unrolled_step(self.sys, data.replace(ctrl=action), self.solver_iterations), None

    data, _ = jax.lax.scan(frame, pipeline_state, (), self._n_frames)
    return _brax_fields(self.sys, data)

  def _obs(self, pipeline_state) -> jax.Array:
    return jp.concatenate([pipeline_state.qpos, pipeline_state.qvel])

  def _goal_error(self, pipeline_state) -> jax.Array:
    return jp.linalg.norm(pipeline_state.qpos[:2] - self._goal)

  @property
  def observation_size(self) -> int:
    return STATE_SIZE

  @property
  def action_size(self) -> int:
    return ACTION_SIZE
