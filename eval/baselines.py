"""Table 3's first two columns: the CMGMP plan tracked by a PD position controller on the finger.

The controller follows the plan's finger positions (x_m, z_m) one control step ahead:
  f = Kp (p_target − p) + Kd (v_target − v),  τ = −Kθ θ̇_m,
clipped to the force and torque limits (the env's action is that wrench over its limits, in [-1, 1]).
The plan's θ_m is the box angle carried along (a sphere's angle changes no contact), so it is not tracked;
the small torque only stops the sphere spinning up.

At a plan relocation the finger jumps to a new contact (CMGMP assumes instantaneous relocation):
  with relocation:    the finger's qpos is set to its new planned position and its qvel to zero, in the
                      MJX state, at that control step;
  without relocation: no teleport — the PD target jumps and the finger is driven there through whatever is
                      in the way.
Both start at the plan's first state and, after the plan's last state, hold its last finger position for
`settle_steps` more control steps so the box comes to rest; the metric is the box's final position error.

Everything is pure JAX: `plan_targets` turns the plan into arrays, `track_plan` is one `lax.scan` over them
with `relocate` a traced flag, so both baselines share one compile.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jp
import numpy as np

from boxstep_brax.env import BoxStepEnv
from boxstep_brax.errors import BoxstepError
from boxstep_brax.plan import Plan
from boxstep_brax.task import TaskSpec
from eval.rollout import final_metrics, make_env, settling_metrics

# 3 s at 50 Hz after the plan ends: the plan is quasi-static, so the box should be near rest already.
DEFAULT_SETTLE_STEPS = 150


@dataclasses.dataclass(frozen=True)
class PDGains:
  """Position-control gains. Kp·dt²/m and Kd·dt/m stay well below the explicit-integration limits for
  finger masses 0.2-0.5 kg at dt = 20 ms; Kp = 300 N/m gives the box's sliding friction (~5 N) at ~2 cm of
  lag."""

  kp: float = 300.0        # N/m
  kd: float = 15.0         # N s/m
  k_theta: float = 2e-3    # N m s/rad, damping of the sphere's spin
  # The target sits this far inside the box along the plan's contact normal. A target exactly at the
  # contact (as planned) asks for no normal force, but the quasi-static plan needs one — most of all when
  # the finger drags the box along the step from its top face by friction; Kp·press_depth is that force.
  # Measured on the plan of seed 0 (K = 6, float64): 0.03-0.06 m give 0.027-0.058 m final error with
  # relocation and 1.46-1.49 m without; at 0.00-0.02 m both stall at the step edge (1.49-1.98 m).
  press_depth: float = 0.04  # m, 12 N at Kp = 300 N/m


@dataclasses.dataclass(frozen=True)
class PlanTargets:
  """The plan as arrays over control steps k = 0 … L−1 (L = plan length − 1 + settle steps).

  position[k], velocity[k]: the finger's PD target during step k (the plan's next finger position; at the
  step into a relocation, the current one — the jump is a teleport, or left to the PD, not a velocity);
  relocation[k]: the finger is relocated at the start of step k, to teleport_to[k] (the plan's finger at
  state k; elsewhere teleport_to is just the planned finger position at the start of step k).
  """

  start: np.ndarray       # (12,) the plan's first state, at rest
  position: np.ndarray    # (L, 2)
  velocity: np.ndarray    # (L, 2)
  relocation: np.ndarray  # (L,) bool
  teleport_to: np.ndarray  # (L, 2)
  plan_steps: int         # control steps that follow the plan; the rest hold its last finger position


def contact_normals(plan: Plan) -> np.ndarray:
  """(N, 2) unit normals of the planned finger contacts, from the box surface toward the finger centre."""
  c, s = np.cos(plan.box[:, 2]), np.sin(plan.box[:, 2])
  cb = plan.contact_body
  # World from body for a rotation θ about +y (see boxstep_brax.geometry.rotation).
  contact = plan.box[:, :2] + np.stack([c * cb[:, 0] + s * cb[:, 1], -s * cb[:, 0] + c * cb[:, 1]], 1)
  d = plan.finger[:, :2] - contact
  return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)


def plan_targets(plan: Plan, settle_steps: int = DEFAULT_SETTLE_STEPS, press_depth: float = 0.0) -> PlanTargets:
  task = plan.task
  dt = np.diff(plan.t)
  if not np.allclose(dt, task.control_dt, rtol=1e-6, atol=1e-9):
    raise BoxstepError(f"plan: states are not at the control rate ({task.control_dt:g} s; the plan's time "
                       f"steps span {dt.min():.4g}-{dt.max():.4g} s)")
  if not isinstance(settle_steps, int) or settle_steps < 0:
    raise BoxstepError(f"settle_steps must be an integer >= 0, got {settle_steps!r}")
  planned = np.asarray(plan.finger[:, :2], dtype=float)
  finger = planned - press_depth * contact_normals(plan)
  reloc = np.asarray(plan.relocation, dtype=bool)
  n = len(plan)
  # Step k goes from plan state k to k+1, unless k+1 is a relocation: then hold k (the jump is not motion).
  nxt = np.where(reloc[1:, None], finger[:-1], finger[1:])
  vel = (nxt - finger[:-1]) / task.control_dt
  hold = np.repeat(finger[-1:], settle_steps, axis=0)
  position = np.concatenate([nxt, hold])
  velocity = np.concatenate([vel, np.zeros_like(hold)])
  # Relocation at plan state k takes effect at the start of step k (the state then should be plan state k).
  relocation = np.concatenate([reloc[:-1], np.zeros(settle_steps, bool)])
  relocation[0] = False  # the start is the plan's first state already
  # Teleports and the start put the finger where it was planned, touching the box, not pressed into it.
  teleport_to = np.concatenate([planned[:-1], np.repeat(planned[-1:], settle_steps, axis=0)])
  start = np.concatenate([plan.box[0], planned[0], [0.0], np.zeros(6)])
  return PlanTargets(start=start, position=position, velocity=velocity, relocation=relocation,
                     teleport_to=teleport_to, plan_steps=n - 1)


def pd_action(obs, target_position, target_velocity, task: TaskSpec, gains: PDGains):
  """The PD wrench on the finger as an env action in [-1, 1]^3 (clipped to the limits)."""
  p, v, omega = obs[3:5], obs[9:11], obs[11]
  force = gains.kp * (target_position - p) + gains.kd * (target_velocity - v)
  torque = -gains.k_theta * omega
  limits = jp.array([task.force_limit, task.force_limit, task.torque_limit])
  return jp.clip(jp.concatenate([force, torque[None]]) / limits, -1.0, 1.0)


def teleport_finger(state, finger_xz):
  """The env state with the finger moved to (x_m, z_m) at rest; the next step's forward pass recomputes
  kinematics and contacts from qpos, so only qpos and qvel change."""
  ps = state.pipeline_state
  qpos = ps.qpos.at[3:5].set(finger_xz)
  qvel = ps.qvel.at[3:6].set(0.0)
  ps = ps.replace(qpos=qpos, qvel=qvel, q=qpos, qd=qvel)
  return state.replace(pipeline_state=ps, obs=jp.concatenate([qpos, qvel]))


def track_plan(env: BoxStepEnv, start, position, velocity, relocation, teleport_to, relocate,
               gains: PDGains = PDGains()):
  """Tracks plan targets from `start`; returns the trajectory (L, 12) of states after each step.

  `relocate` (a bool, may be traced) turns the teleport at relocation steps on or off.
  """
  task = env.task

  def body(state, xs):
    target_p, target_v, reloc_here, new_xz = xs
    moved = teleport_finger(state, new_xz)
    state = jax.tree_util.tree_map(lambda a, b: jp.where(relocate & reloc_here, a, b), moved, state)
    state = env.step(state, pd_action(state.obs, target_p, target_v, task, gains))
    return state, state.obs

  _, traj = jax.lax.scan(body, env.reset_to(start, forward=False), (position, velocity, relocation, teleport_to))
  return traj


@functools.lru_cache(maxsize=None)
def compiled_tracker(task: TaskSpec, solver_iterations: int, float64: bool, gains: PDGains = PDGains()):
  """`track_plan` jitted for one env: (start, position, velocity, relocation, teleport_to, relocate) ->
  trajectory."""
  env = make_env(task, solver_iterations, float64)
  return jax.jit(lambda *a: track_plan(env, *a, gains=gains))


def run_baselines(plan: Plan, solver_iterations: int = 6, float64: bool = True,
                  settle_steps: int = DEFAULT_SETTLE_STEPS, gains: PDGains = PDGains()) -> dict:
  """Both tracking baselines on a plan: {'relocation': traj (L, 12), 'no_relocation': traj (L, 12)}."""
  targets = plan_targets(plan, settle_steps, gains.press_depth)
  with jax.enable_x64(float64):
    fn = compiled_tracker(plan.task, solver_iterations, float64, gains)
    args = (targets.start, targets.position, targets.velocity, targets.relocation, targets.teleport_to)
    out = {name: np.asarray(fn(*args, jp.asarray(flag))) for name, flag in
           (("relocation", True), ("no_relocation", False))}
  return out


def baseline_metrics(track, task: TaskSpec) -> dict:
  """Table 3's numbers for one tracked trajectory (L, 12) of `run_baselines`: its final state's metrics, whether
  the box is at rest at the end, and its length in control steps."""
  track = np.asarray(track)
  return {**final_metrics(track[-1:], task), **settling_metrics(track[None], task), "control_steps": len(track)}
