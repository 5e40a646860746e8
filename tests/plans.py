"""Synthetic plans for tests: real `Plan` objects built by hand, so tests need no planner.

The default plan: the box slides on the floor to the riser, pivots a quarter turn about the step's top
edge (which lies on its front face), then slides on the step top to the goal; the finger stays at the
box's face away from the step, `finger_start_height` above the face centre, throughout.
"""

from __future__ import annotations

import numpy as np

from boxstep_brax.plan import Plan
from boxstep_brax.task import DEFAULT_TASK, TaskSpec


def rotation(theta: float) -> np.ndarray:
  """World-from-body rotation for θ about +y (same convention as `geometry.rotation`)."""
  c, s = np.cos(theta), np.sin(theta)
  return np.array([[c, s], [-s, c]])


def finger_behind(box: np.ndarray, task: TaskSpec) -> tuple[np.ndarray, np.ndarray]:
  """Finger poses touching each box's face on the −x side of the box frame, and that contact point."""
  contact = np.array([-task.box_half, task.finger_start_height])
  centre_body = contact + np.array([-task.finger_radius, 0.0])
  xz = np.stack([b[:2] + rotation(b[2]) @ centre_body for b in box])
  # Like the CMGMP plans, the finger's θ_m follows the box's θ (its contact frame).
  finger = np.concatenate([xz, box[:, 2:3]], axis=1)
  return finger, np.tile(contact, (len(box), 1))


def plan_from_boxes(box: np.ndarray, modes: list[str], task: TaskSpec = DEFAULT_TASK) -> Plan:
  box = np.asarray(box, dtype=float)
  finger, contact = finger_behind(box, task)
  n = len(box)
  return Plan(t=np.arange(n) * task.control_dt, box=box, finger=finger, contact_body=contact,
              mode=np.array(modes, dtype=str), relocation=np.zeros(n, dtype=bool), task=task)


def floor_slide(x_from: float, x_to: float, n: int, task: TaskSpec = DEFAULT_TASK) -> np.ndarray:
  x = np.linspace(x_from, x_to, n)
  return np.stack([x, np.full(n, task.box_half), np.zeros(n)], axis=1)


def step_plan(task: TaskSpec = DEFAULT_TASK, n_floor: int = 20, n_pivot: int = 12, n_top: int = 20) -> Plan:
  """Floor slide from the start to the riser, pivot over the edge, slide on the top to the goal."""
  a = task.box_half
  x0 = task.start_pose[0]
  floor = floor_slide(x0, task.step_x - a, n_floor, task)
  edge = np.array([task.step_x, task.step_height])
  centre_from_edge = floor[-1, :2] - edge
  # Start past θ = 0 so that no pivot state repeats the last floor state.
  thetas = np.linspace(0.0, np.pi / 2, n_pivot + 1)[1:]
  pivot = np.stack([np.r_[edge + rotation(th) @ centre_from_edge, th] for th in thetas])
  x_top = np.linspace(pivot[-1, 0], task.goal_pose[0], n_top + 1)[1:]
  top = np.stack([x_top, np.full(n_top, pivot[-1, 1]), np.full(n_top, np.pi / 2)], axis=1)
  box = np.concatenate([floor, pivot, top])
  modes = ["slide"] * n_floor + ["pivot"] * n_pivot + ["slide"] * n_top
  return plan_from_boxes(box, modes, task)


def floor_only_plan(task: TaskSpec = DEFAULT_TASK, x_to: float = 0.5, n: int = 10) -> Plan:
  """A plan that never reaches the step (G2 is empty)."""
  return plan_from_boxes(floor_slide(task.start_pose[0], x_to, n, task), ["slide"] * n, task)


def standing_plan(task: TaskSpec = DEFAULT_TASK, n: int = 5) -> Plan:
  """A plan whose box never moves (G is a single point)."""
  x0 = task.start_pose[0]
  return plan_from_boxes(floor_slide(x0, x0, n, task), ["stick"] * n, task)


def top_only_plan(task: TaskSpec = DEFAULT_TASK, n: int = 10) -> Plan:
  """A plan that starts on the step (G1 is empty)."""
  a = task.box_half
  x = np.linspace(task.step_x + a, task.goal_pose[0], n)
  box = np.stack([x, np.full(n, task.step_height + a), np.zeros(n)], axis=1)
  return plan_from_boxes(box, ["slide"] * n, task)
