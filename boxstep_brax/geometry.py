"""Planar geometry of the task: floor height h, finger-box gap g, resting heights, admissible contacts.

Pure JAX, jit- and vmap-able. Points are (x, z) in the world frame; a pose is (x, z, θ) with θ about +y
(see `boxstep_brax.task` for the sign: positive θ turns a body clockwise seen with x right, z up).
"""

from __future__ import annotations

import jax.numpy as jp

from boxstep_brax.task import TaskSpec


def rotation(theta):
  """World-from-body rotation in the x-z plane for a rotation θ about +y."""
  c, s = jp.cos(theta), jp.sin(theta)
  return jp.array([[c, s], [-s, c]])


def to_body(pose, point):
  """A world point expressed in the frame of a body at `pose`."""
  pose, point = jp.asarray(pose), jp.asarray(point)
  return rotation(pose[2]).T @ (point - pose[:2])


def to_world(pose, point_body):
  pose, point_body = jp.asarray(pose), jp.asarray(point_body)
  return pose[:2] + rotation(pose[2]) @ point_body


def wrap_angle(theta):
  """Angle wrapped to [-π, π)."""
  return (theta + jp.pi) % (2 * jp.pi) - jp.pi


def floor_height(x, task: TaskSpec):
  """h(x): height of the surface beneath x (the step top over [step_x, step_end], else the floor)."""
  x = jp.asarray(x)
  on_step = (x >= task.step_x) & (x <= task.step_end)
  return jp.where(on_step, task.step_height, 0.0)


def resting_z(x, task: TaskSpec):
  """Centre height of an axis-aligned box (θ ∈ {0°, 90°}) resting at x without penetrating anything.

  The support is the highest surface under the box's footprint [x - a, x + a], so a box straddling the step
  edge rests on the step's corner, not inside it.
  """
  x = jp.asarray(x)
  a = task.box_half
  over_step = (x + a > task.step_x) & (x - a < task.step_end)
  return jp.where(over_step, task.step_height, 0.0) + a


def box_sdf(pose, point, half):
  """Signed distance from a world point to the boundary of a square of half side `half` at `pose`."""
  q = jp.abs(to_body(pose, point)) - half
  is_out = jp.any(q > 0)
  # The inner where keeps the norm's gradient finite at the boundary, where max(q, 0) is all zeros.
  outside = jp.where(is_out, jp.linalg.norm(jp.where(is_out, jp.maximum(q, 0.0), 1.0)), 0.0)
  inside = jp.minimum(jp.max(q), 0.0)
  return outside + inside


def finger_gap(box_pose, finger_xz, task: TaskSpec):
  """g(x): distance from the finger's sphere surface to the box surface (negative when penetrating)."""
  return box_sdf(box_pose, finger_xz, task.box_half) - task.finger_radius


def state_gap(state, task: TaskSpec):
  """g of a 12-dim state (x_o, z_o, θ_o, x_m, z_m, θ_m, velocities)."""
  state = jp.asarray(state)
  return finger_gap(state[0:3], state[3:5], task)


def finger_on_pushing_side(box_pose, s, gap, task: TaskSpec):
  """Finger centre near the box's vertical face away from the step (section 5.1).

  `s` in [-1, 1] places the contact at height z_o + s·contact_span; `gap` is the finger-face distance.
  Valid for boxes at rest (θ ∈ {0°, 90°}): the face is then vertical.
  """
  box_pose = jp.asarray(box_pose)
  x = box_pose[0] - task.box_half - task.finger_radius - gap
  z = box_pose[1] + s * task.contact_span
  return jp.stack([x, z])


def finger_on_top(box_pose, s, gap, task: TaskSpec):
  """Finger centre above the box's top face at x_o + s·contact_span (section 5.1, box on the step)."""
  box_pose = jp.asarray(box_pose)
  x = box_pose[0] + s * task.contact_span
  z = box_pose[1] + task.box_half + task.finger_radius + gap
  return jp.stack([x, z])
