"""The targets a guided policy tracks: the plan's box and finger poses, each finger relocation spelled out.

CMGMP relocates the finger instantly: between two plan states the finger jumps to a new contact while the
box waits (`Plan.relocation`). A tracking controller can be made to jump too (the "EE relocation" baseline of
Table 3), but a policy must move the finger there, around the box. Tracking the jump as it stands asks for
the impossible: the finger target is on the far side of the box at once and the box target moves on a step
later, so the box term pulls the finger to keep pushing from where it is. Measured (CPU, 2026-12-15, plan
seed 1, 2000 epochs): the guided policy pivots the box onto the step, then stays on the box's top face at the
relocation and pushes there; from states sampled with the finger already behind the box it pushes the box
along the step.

`guidance_targets(plan, transit_speed)` inserts a transit at each relocation: the box target holds still
while the finger target travels at `transit_speed` (m/s, one target per control step) from the old contact
out to the box's outline grown by the finger radius and a clearance, along that outline the short way round
that stays clear of the floor and the step, and in to the new contact. With `transit_speed = 0` the targets
are the plan's own states, the paper's literal reading, and the trainer's default
(`TrainConfig.relocation_transit_speed`): the runs with transits (the run above continued 980 and then
1000 more epochs at 0.5 m/s) still ended with the box at the edge, although open-loop gradient descent
from the stuck state gets the finger round the box against a transit and not against the jump
(bench/probes/openloop_relocation.py; results/cpu-2026-12-15, "A plan with one relocation").
"""

from __future__ import annotations

import math

import numpy as np

from boxstep_brax.plan import Plan
from boxstep_brax.task import TaskSpec

DEFAULT_CLEARANCE = 0.05     # m between the finger's surface and the box's during a transit


def _rotation(theta: float) -> np.ndarray:
  # The same world-from-body convention as geometry.rotation (θ about +y), in NumPy: targets are data.
  c, s = math.cos(theta), math.sin(theta)
  return np.array([[c, s], [-s, c]])


def _perimeter_s(u: np.ndarray, b: float) -> float:
  """Arc length along the square [-b, b]² (counter-clockwise from (-b, -b)) of a point on its boundary."""
  x, z = u
  if abs(z + b) < 1e-9:
    return x + b
  if abs(x - b) < 1e-9:
    return 2 * b + (z + b)
  if abs(z - b) < 1e-9:
    return 4 * b + (b - x)
  return 6 * b + (b - z)


def _perimeter_point(s: float, b: float) -> np.ndarray:
  s = s % (8 * b)
  side, t = divmod(s, 2 * b)
  return [np.array([-b + t, -b]), np.array([b, -b + t]), np.array([b - t, b]), np.array([-b, b - t])][int(side)]


def _onto_outline(u: np.ndarray, b: float) -> np.ndarray:
  """The point of the square's boundary a body-frame point moves to: straight out through the nearest face
  from inside, the nearest boundary point from outside."""
  if np.max(np.abs(u)) >= b:
    return np.clip(u, -b, b)
  i = int(np.argmax(np.abs(u)))
  out = u.copy()
  out[i] = math.copysign(b, u[i]) if u[i] != 0 else b
  return out


def _walk(s0: float, s1: float, direction: int, b: float) -> list[np.ndarray]:
  """Body-frame corners passed walking the boundary from s0 to s1 (direction +1: counter-clockwise)."""
  perimeter = 8 * b
  length = (s1 - s0) % perimeter if direction > 0 else (s0 - s1) % perimeter
  corners, travelled = [], 0.0
  s = s0
  while True:
    to_corner = (2 * b - s % (2 * b)) if direction > 0 else (s % (2 * b) or 2 * b)
    if travelled + to_corner >= length - 1e-12:
      return corners
    travelled += to_corner
    s = (s + direction * to_corner) % perimeter
    corners.append(_perimeter_point(s, b))


def _resample(points: np.ndarray, spacing: float) -> np.ndarray:
  """Points strictly between the polyline's ends, `spacing` apart or a little less (evenly spread)."""
  seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
  cum = np.concatenate([[0.0], np.cumsum(seg)])
  n = max(int(math.ceil(cum[-1] / spacing)), 1)
  at = np.linspace(0.0, cum[-1], n + 1)[1:-1]
  return np.stack([np.interp(at, cum, points[:, k]) for k in range(2)], axis=1).reshape(-1, 2)


def _clear_of_ground(points: np.ndarray, task: TaskSpec) -> bool:
  x, z = points[:, 0], points[:, 1]
  on_step = (x >= task.step_x - task.finger_radius) & (x <= task.step_end + task.finger_radius)
  ground = np.where(on_step, task.step_height, 0.0)
  return bool(np.all(z >= ground + task.finger_radius - 1e-9))


def relocation_transit(box_pose, start, end, task: TaskSpec, speed: float,
                       clearance: float = DEFAULT_CLEARANCE) -> np.ndarray:
  """Finger positions (K, 2), one a control step, strictly between `start` and `end` (world (x, z)), around a
  box at rest at `box_pose`. Of the two ways round, the shorter of those that keep clear of the floor and
  the step (the shorter of both if neither does)."""
  box_pose = np.asarray(box_pose, dtype=float)
  start, end = np.asarray(start, dtype=float)[:2], np.asarray(end, dtype=float)[:2]
  rot = _rotation(float(box_pose[2]))
  b = task.box_half + task.finger_radius + clearance
  u0 = _onto_outline(rot.T @ (start - box_pose[:2]), b)
  u1 = _onto_outline(rot.T @ (end - box_pose[:2]), b)
  s0, s1 = _perimeter_s(u0, b), _perimeter_s(u1, b)
  spacing = speed * task.control_dt
  ways = []
  for direction in (1, -1):
    body = [u0, *_walk(s0, s1, direction, b), u1]
    world = np.stack([start, *[box_pose[:2] + rot @ u for u in body], end])
    points = _resample(world, spacing)
    ways.append((not _clear_of_ground(points, task), len(points), points))
  return min(ways, key=lambda w: (w[0], w[1]))[2]


def guidance_targets(plan: Plan, transit_speed: float,
                     clearance: float = DEFAULT_CLEARANCE) -> tuple[np.ndarray, np.ndarray]:
  """(targets (M, 6): box pose then finger pose, one a control step; in_transit (M,) bool).

  `transit_speed = 0`: the plan's states as they are (M = N, no transits)."""
  if not (math.isfinite(transit_speed) and transit_speed >= 0):
    raise ValueError(f"transit_speed must be a finite number >= 0, got {transit_speed!r}")
  configs = np.concatenate([plan.box, plan.finger], axis=1).astype(float)
  if transit_speed == 0 or not plan.relocation.any():
    return configs, np.zeros(len(configs), dtype=bool)
  rows, transit = [], []
  for k in range(len(plan)):
    if k > 0 and plan.relocation[k]:
      path = relocation_transit(plan.box[k - 1], plan.finger[k - 1], plan.finger[k], plan.task, transit_speed,
                                clearance)
      held = np.tile(plan.box[k - 1], (len(path), 1))
      angle = np.full((len(path), 1), plan.finger[k - 1, 2])
      rows.append(np.concatenate([held, path, angle], axis=1))
      transit.append(np.ones(len(path), dtype=bool))
    rows.append(configs[k:k + 1])
    transit.append(np.zeros(1, dtype=bool))
  return np.concatenate(rows), np.concatenate(transit)
