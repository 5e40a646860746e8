"""Policy rollouts in the MJX env and the final-state metrics of Table 3.

`policy_rollout` is a pure function of (params, normalizer, initial states): one `lax.scan` over control
steps (boxstep_brax.env.trajectory), vmapped over episodes. `compiled_rollout` jits it once per (task, solver
iterations, precision, horizon), with the parameters as arguments, so the guided and the unguided policy share one compile. The
whole trajectory comes back (E × T × 12 numbers, a few MB at most): the figures and the video read it, and
one compiled function serves the metrics and the pictures.
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from boxstep_brax.env import BoxStepEnv, trajectory
from boxstep_brax.task import TaskSpec
from train import networks

# 15 s at 50 Hz: the plan takes ~12 s to bring the box to the goal, and a guided policy follows the plan's
# pace (its target advances with time), so a 10 s horizon would cut it short; 3 s more let the box settle.
DEFAULT_HORIZON = 750


@functools.lru_cache(maxsize=None)
def make_env(task: TaskSpec, solver_iterations: int, float64: bool) -> BoxStepEnv:
  """The bare env (no reward wrapper: evaluation only reads the state)."""
  with jax.enable_x64(float64):
    return BoxStepEnv(task, solver_iterations=solver_iterations, float64=float64)


def policy_rollout(env: BoxStepEnv, params, normalizer, states, horizon: int):
  """Rolls the Table 2 policy out from initial states (E, 12) for `horizon` control steps.

  Returns the trajectory (E, horizon, 12): the state after each control step (the last is the final state).
  """
  policy = networks.make_policy(params, normalizer)
  return jax.vmap(lambda x0: trajectory(env, lambda s: policy(s.obs), env.reset_to(x0, forward=False), horizon))(states)


@functools.lru_cache(maxsize=None)
def compiled_rollout(task: TaskSpec, solver_iterations: int, float64: bool, horizon: int):
  """`policy_rollout` jitted for one env and horizon: (params, normalizer, states) -> trajectory.

  Call it inside `jax.enable_x64(float64)`.
  """
  env = make_env(task, solver_iterations, float64)
  return jax.jit(lambda params, normalizer, states: policy_rollout(env, params, normalizer, states, horizon))


def goal_errors(final_states, task: TaskSpec) -> np.ndarray:
  """Table 3's metric per episode: ‖(x_o, z_o) − goal‖ in metres of final 12-dim states (E, 12)."""
  return np.linalg.norm(np.asarray(final_states, dtype=float)[:, :2] - np.asarray(task.goal_pose[:2]), axis=1)


END_PLACES = ("floor", "short", "goal", "past")
"""Where an episode's box ends, in the order of the task: still on the floor (not up on the step), on the
step short of the goal, at the goal (the success threshold), on or off the step past the goal."""


def end_places(final_states, task: TaskSpec) -> list[str]:
  """`END_PLACES` of each final 12-dim state. Up on the step means the centre at least half a box side
  above the step's top face (a box leaning on the riser is not)."""
  s = np.asarray(final_states, dtype=float)
  error = goal_errors(s, task)
  on_step = (s[:, 0] >= task.step_x) & (s[:, 1] >= task.step_height + 0.9 * task.box_half)
  return ["goal" if e < task.goal_threshold else "past" if x > task.goal_pose[0] else
          "short" if up else "floor" for e, x, up in zip(error, s[:, 0], on_step)]


FINGER_PLACES = ("behind", "on_top", "elsewhere")


def finger_places(final_states, task: TaskSpec) -> list[str]:
  """`FINGER_PLACES` of each final 12-dim state, relative to the box: behind it (its rear face, the side
  the task pushes from, within the box's height: where a plan's relocation puts the finger), on top of it
  (over the top face), or elsewhere (ahead of it, or away). A resting box is axis-aligned, so its
  outline is the square of side 2·box_half about its centre."""
  s = np.asarray(final_states, dtype=float)
  dx, dz = s[:, 3] - s[:, 0], s[:, 4] - s[:, 1]
  half, reach = task.box_half, task.box_half + 2 * task.finger_radius
  behind = (dx < -half) & (dx > -reach - task.max_contact_gap) & (np.abs(dz) <= half)
  on_top = (np.abs(dx) <= half + task.finger_radius) & (dz > half) & (dz < reach + task.max_contact_gap)
  return ["behind" if b else "on_top" if t else "elsewhere" for b, t in zip(behind, on_top)]


SETTLE_WINDOW_S = 1.0
SETTLED_TRAVEL = 0.01
"""A box that moved less than SETTLED_TRAVEL metres over the last SETTLE_WINDOW_S seconds of an episode is at
rest. Why: the error at the horizon alone counts a box that is being pushed through the goal at that moment
as a success (results/cpu-2026-12-16-goal-band: 4 of 64 at 15 s, none at 30 s)."""


def settling_metrics(states, task: TaskSpec) -> dict:
  """Whether each episode's box has come to rest, from its states (E, T + 1, 12): the initial state, then
  one per control step. The window is the last SETTLE_WINDOW_S seconds, or the whole episode if shorter."""
  s = np.asarray(states, dtype=float)
  window = min(s.shape[1] - 1, round(SETTLE_WINDOW_S / task.control_dt))
  travel = np.linalg.norm(s[:, -1, :2] - s[:, -1 - window, :2], axis=1)
  error = goal_errors(s[:, -1], task)
  moving = ~(travel < SETTLED_TRAVEL)  # a NaN is not at rest
  return {
      "settle_window_s": window * task.control_dt,
      "settled_travel": SETTLED_TRAVEL,
      "box_travel_in_window": [float(v) for v in travel],
      "moving_at_end": int(np.sum(moving)),
      "success_at_rest_rate": float(np.mean((error < task.goal_threshold) & ~moving)),
  }


def final_metrics(final_states, task: TaskSpec) -> dict:
  """Table 3's metric and what goes with it, from final 12-dim states (E, 12).

  position error: ‖(x_o, z_o) − goal‖ in metres (the goal's θ is free, paper 5.1); success: error below
  the task's goal threshold; orientation: final θ_o in radians, and its distance to the nearest resting
  orientation (a multiple of π/2: the box is a square); where each box ended (`end_places`) and where
  its finger ended (`finger_places`).
  """
  s = np.asarray(final_states, dtype=float)
  error = goal_errors(s, task)
  theta = s[:, 2]
  off_rest = np.abs((theta + np.pi / 4) % (np.pi / 2) - np.pi / 4)
  finite = np.isfinite(error)
  return {
      "episodes": int(len(s)),
      "position_error_mean": float(np.mean(error)),
      "position_error_std": float(np.std(error)),  # over episodes, ddof 0
      "std_ddof": 0,
      "position_error_median": float(np.median(error)),
      "position_error_min": float(np.min(error)),
      "position_error_max": float(np.max(error)),
      "position_error": [float(e) for e in error],
      "success_threshold": float(task.goal_threshold),
      "success_rate": float(np.mean(error < task.goal_threshold)),
      "nonfinite_episodes": int(np.sum(~finite)),
      "final_theta": [float(v) for v in theta],
      "final_theta_off_resting": [float(v) for v in off_rest],
      "final_theta_off_resting_mean": float(np.mean(off_rest)),
      "end_place": (places := end_places(s, task)),
      "end_place_counts": {p: places.count(p) for p in END_PLACES},
      "finger_place": (fingers := finger_places(s, task)),
      "finger_place_counts": {p: fingers.count(p) for p in FINGER_PLACES},
      "final_box_pose": [[float(v) for v in row[:3]] for row in s],
      "final_finger_pose": [[float(v) for v in row[3:6]] for row in s],
  }
