"""From the tree's path to a `Plan`: finer time resolution (the paper's second CMGMP modification).

The path is a chain of edges, each a list of poses under one mode and one finger contact. Edges that share
a finger contact form a piece (continuous finger motion); a relocation separates pieces. Each piece is
resampled at the task's control rate: its path length (centre translation + box_half × rotation) divided
by the nominal box speed gives its duration, rounded up to whole control steps, and states are placed at
equal path length along it by screw interpolation between consecutive poses (exact for the planner's
constant-twist steps, so a box pivoting about a corner stays on it). A relocation takes one control step:
the box holds its pose while the finger jumps to the new contact; that state has `relocation=True` and the
all-sticking mode of the box's contacts (the environment alone holds the box there).

The finger's world pose follows its body-frame contact rigidly (it sticks to the box face), so its angle
θ_m is the box's rotation since the start.
"""

from __future__ import annotations

import math

import numpy as np

from boxstep_brax.plan import Plan
from boxstep_brax.task import TaskSpec
from planners import geometry as geo
from planners.modes import STICK, mode_label
from planners.params import PlannerParams
from planners.rrt import Edge

ALGORITHM = "cmgmp-planar"


def _pieces(edges: list[Edge]):
  """[(finger, waypoints (n+1, 3), labels (n,))], split where the finger relocates."""
  pieces = []
  for e in edges:
    if pieces and not e.relocated and pieces[-1][0] == e.finger:
      pieces[-1][1].extend(e.poses[1:])
      pieces[-1][2].extend([e.label] * (len(e.poses) - 1))
    else:
      pieces.append((e.finger, list(e.poses), [e.label] * (len(e.poses) - 1)))
  return [(f, np.array(w), l) for f, w, l in pieces]


def resample_piece(waypoints: np.ndarray, labels: list[str], rot_length: float, speed: float,
                   dt: float) -> tuple[np.ndarray, list[str]]:
  """States at equal path length along the waypoints, one per control step (both ends included)."""
  seg = geo.motion_length(waypoints[:-1], waypoints[1:], rot_length)
  keep = seg > 1e-12
  waypoints = np.concatenate([waypoints[:1], waypoints[1:][keep]])
  labels = [l for l, k in zip(labels, keep) if k]
  seg = seg[keep]
  cum = np.concatenate([[0.0], np.cumsum(seg)])
  steps = max(1, math.ceil(cum[-1] / speed / dt - 1e-9))
  taus = np.linspace(0.0, cum[-1], steps + 1)
  index = np.clip(np.searchsorted(cum, taus, side="right") - 1, 0, len(seg) - 1)
  twists = [geo.twist_between(waypoints[i], waypoints[i + 1]) for i in range(len(seg))]
  poses = np.stack([geo.advance(waypoints[i], twists[i], (tau - cum[i]) / seg[i]) for i, tau in zip(index, taus)])
  poses[-1] = waypoints[-1]
  return poses, [labels[i] for i in index]


def path_to_plan(edges: list[Edge], task: TaskSpec, params: PlannerParams, seed: int) -> Plan:
  env = geo.environment(task, params.contact_tol)
  a, r = task.box_half, task.finger_radius
  dt = task.control_dt
  box, modes, relocation, contact, fingers = [], [], [], [], []
  for k, (finger, waypoints, labels) in enumerate(_pieces(edges)):
    poses, piece_modes = resample_piece(waypoints, labels, a, params.nominal_speed, dt)
    relocated = k > 0
    if relocated:
      # The jump: the previous state's pose again, held by the environment alone.
      c = geo.detect_contacts(env, poses[0], a, params.contact_tol)
      piece_modes[0] = mode_label(c.names, (STICK,) * len(c))
    box.append(poses)
    modes += piece_modes
    relocation += [relocated] + [False] * (len(poses) - 1)
    contact.append(np.tile(finger.point_body(a), (len(poses), 1)))
    fingers.append(geo.finger_centres(poses, finger, a, r))
  box = np.concatenate(box)
  finger_xz = np.concatenate(fingers)
  finger = np.concatenate([finger_xz, (box[:, 2] - box[0, 2])[:, None]], axis=1)
  return Plan(t=np.arange(len(box)) * dt, box=box, finger=finger, contact_body=np.concatenate(contact),
              mode=np.array(modes, dtype=str), relocation=np.array(relocation, dtype=bool), task=task,
              planner={"algorithm": ALGORITHM, "params": params.to_dict()}, seed=int(seed))
