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

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jp
import numpy as np

from boxstep_brax.geometry import rotation
from boxstep_brax.plan import Plan
from boxstep_brax.task import TaskSpec

DEFAULT_CLEARANCE = 0.05     # m between the finger's surface and the box's during a transit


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


# -- the path round the box (JAX) --------------------------------------------------------------------------
#
# One path for both uses: the plan's own relocations above (sampled once, on the host, into the target table)
# and an episode's own transit (`episode_transit`, computed at the reset from the state, inside the compiled
# epoch). An episode can start with the finger where no plan state has it: Algorithm 1 puts it on the top face
# of a box anywhere on the step, where the nearest plan state is on the push along the step, its finger behind
# the box. Tracking that straight away pulls the finger through the box; its own transit takes the finger
# round the box where it stands, which the box target holds, to the target's contact.


class Transit(NamedTuple):
  """A path round a box at `box` (pose) from `start` to `end` (world (x, z)); `length` 0: no transit."""
  box: jax.Array
  start: jax.Array
  end: jax.Array
  p0: jax.Array          # body-frame points where the path meets and leaves the outline
  p1: jax.Array
  s0: jax.Array          # perimeter coordinate of p0, and the way round (+1 counter-clockwise)
  direction: jax.Array
  l0: jax.Array          # lengths: in to the outline, along it, out to the end
  arc: jax.Array
  l1: jax.Array
  half: jax.Array        # the outline's half side

  @property
  def length(self):
    return self.l0 + self.arc + self.l1


def _perimeter_s_jax(u, b):
  x, z = u[0], u[1]
  tol = 1e-6 * b
  return jp.where(jp.abs(z + b) < tol, x + b,
                  jp.where(jp.abs(x - b) < tol, 3 * b + z,
                           jp.where(jp.abs(z - b) < tol, 5 * b - x, 7 * b - z)))


def _perimeter_point_jax(s, b):
  s = jp.mod(s, 8 * b)
  side = jp.clip(jp.floor(s / (2 * b)), 0, 3)
  t = s - side * 2 * b
  corners = jp.stack([jp.stack([-b + t, -b]), jp.stack([b, -b + t]), jp.stack([b - t, b]), jp.stack([-b, b - t])])
  return corners[side.astype(jp.int32)]


def _onto_outline_jax(u, b):
  outside = jp.max(jp.abs(u)) >= b
  i = jp.argmax(jp.abs(u))
  pushed = u.at[i].set(jp.where(u[i] < 0, -b, b))
  return jp.where(outside, jp.clip(u, -b, b), pushed)


def path_point(tr: Transit, d):
  """The world (x, z) at distance `d` along the transit (clamped to its ends)."""
  rot = rotation(tr.box[2])
  world = lambda u: tr.box[:2] + rot @ u  # noqa: E731
  w0, w1 = world(tr.p0), world(tr.p1)
  into = tr.start + (w0 - tr.start) * jp.clip(d / jp.maximum(tr.l0, 1e-12), 0.0, 1.0)
  along = world(_perimeter_point_jax(tr.s0 + tr.direction * jp.clip(d - tr.l0, 0.0, tr.arc), tr.half))
  out = w1 + (tr.end - w1) * jp.clip((d - tr.l0 - tr.arc) / jp.maximum(tr.l1, 1e-12), 0.0, 1.0)
  return jp.where(d <= tr.l0, into, jp.where(d <= tr.l0 + tr.arc, along, out))


def _clear_of_ground_jax(points, task: TaskSpec):
  x, z = points[:, 0], points[:, 1]
  on_step = (x >= task.step_x - task.finger_radius) & (x <= task.step_end + task.finger_radius)
  ground = jp.where(on_step, task.step_height, 0.0)
  return jp.all(z >= ground + task.finger_radius - 1e-9)


def transit_round_box(box_pose, start, end, task: TaskSpec, clearance: float = DEFAULT_CLEARANCE,
                      ground_checks: int = 64) -> Transit:
  """The path round a box at rest at `box_pose` from `start` to `end` (world (x, z)): in to the box's outline
  grown by the finger radius and `clearance`, along it, out to `end`. Of the two ways round, the shorter of
  those that keep clear of floor and step (checked at `ground_checks` points), the shorter of both if neither."""
  box_pose, start, end = jp.asarray(box_pose), jp.asarray(start)[:2], jp.asarray(end)[:2]
  rot = rotation(box_pose[2])
  b = task.box_half + task.finger_radius + clearance
  u0 = _onto_outline_jax(rot.T @ (start - box_pose[:2]), b)
  u1 = _onto_outline_jax(rot.T @ (end - box_pose[:2]), b)
  s0, s1 = _perimeter_s_jax(u0, b), _perimeter_s_jax(u1, b)
  l0 = jp.linalg.norm(box_pose[:2] + rot @ u0 - start)
  l1 = jp.linalg.norm(end - box_pose[:2] - rot @ u1)
  perimeter = 8 * b

  def way(direction):
    arc = jp.mod(direction * (s1 - s0), perimeter)
    tr = Transit(box_pose, start, end, u0, u1, s0, jp.asarray(direction, s0.dtype), l0, arc, l1, jp.asarray(b, s0.dtype))
    points = jax.vmap(lambda f: path_point(tr, f * tr.length))(jp.linspace(0.0, 1.0, ground_checks))
    return tr, ~_clear_of_ground_jax(points, task)

  ccw, ccw_blocked = way(1.0)
  cw, cw_blocked = way(-1.0)
  # (blocked, length) in lexicographic order, ties to counter-clockwise.
  take_cw = (cw_blocked < ccw_blocked) | ((cw_blocked == ccw_blocked) & (cw.arc < ccw.arc))
  return jax.tree_util.tree_map(lambda a, c: jp.where(take_cw, c, a), ccw, cw)


def crosses_box(box_pose, start, end, task: TaskSpec, margin: float = 1e-3):
  """Whether the finger moving straight from `start` to `end` would pass through the box (its centre through
  the box grown by the finger radius, less `margin`: sliding along a face does not count)."""
  box_pose = jp.asarray(box_pose)
  rot = rotation(box_pose[2])
  a = rot.T @ (jp.asarray(start)[:2] - box_pose[:2])
  e = rot.T @ (jp.asarray(end)[:2] - box_pose[:2])
  h = task.box_half + task.finger_radius - margin
  p = e - a
  small = jp.abs(p) < 1e-12
  safe = jp.where(small, 1.0, p)
  t1, t2 = (-h - a) / safe, (h - a) / safe
  lo = jp.where(small, jp.where(jp.abs(a) < h, -jp.inf, jp.inf), jp.minimum(t1, t2))
  hi = jp.where(small, jp.where(jp.abs(a) < h, jp.inf, -jp.inf), jp.maximum(t1, t2))
  enter, leave = jp.max(lo), jp.min(hi)
  return (enter < leave) & (enter < 1.0) & (leave > 0.0)


def episode_transit(x0, target, task: TaskSpec, speed: float, clearance: float = DEFAULT_CLEARANCE):
  """(Transit, steps) for an episode starting at state `x0` whose first target is `target` (box pose,
  finger pose): the finger goes round the box, which stays where it is, to the target's contact point
  moved with the box (the target's finger offset from the target's box, added to the box's position).
  `steps` control steps at `speed` (m/s); 0 when the straight way does not pass through the box."""
  box, finger = x0[0:3], x0[3:5]
  end = box[:2] + target[3:5] - target[0:2]
  tr = transit_round_box(box, finger, end, task, clearance)
  steps = jp.ceil(tr.length / (speed * task.control_dt)).astype(jp.int32)
  return tr, jp.where(crosses_box(box, finger, end, task), steps, 0)


def relocation_transit(box_pose, start, end, task: TaskSpec, speed: float,
                       clearance: float = DEFAULT_CLEARANCE) -> np.ndarray:
  """Finger positions (K, 2), one a control step at `speed`, strictly between `start` and `end` along
  `transit_round_box`'s path: K + 1 steps of equal length. Host-side, in float64, for the target table."""
  with jax.enable_x64(True):
    args = tuple(jp.asarray(v, jp.float64) for v in (box_pose, start, end))
    tr = _host_transit(*args, task, clearance)
    length = float(tr.length)
    steps = max(math.ceil(length / (speed * task.control_dt)), 1)
    return np.asarray(_host_points(tr, steps), dtype=float).reshape(-1, 2)


# Compiled once per task (and once per point count): op by op, one transit took about 2 s on the host.
_host_transit = jax.jit(transit_round_box, static_argnums=(3, 4))


@functools.partial(jax.jit, static_argnums=1)
def _host_points(tr: Transit, steps: int):
  return jax.vmap(lambda j: path_point(tr, j * tr.length / steps))(jp.arange(1, steps))
