"""From the tree's path to a `Plan`: finer time resolution (the paper's second CMGMP modification).

The path is a chain of edges, each a list of poses under one mode and one finger contact. Consecutive
edges with the same finger contact and mode form a run; a mode switch or a relocation starts a new one, so
that every switch falls on a state and the mode at state k is the mode of the motion from k to k+1. Each
run is resampled at the task's control rate: its path length (centre translation + box_half × rotation) divided
by the nominal box speed gives its duration, rounded up to whole control steps, and states are placed at
equal path length along it by screw interpolation between consecutive poses (exact for the planner's
constant-twist steps, so a box pivoting about a corner stays on it). A relocation takes one control step:
the box holds its pose while the finger jumps to the new contact (the environment alone holds it there);
that state has `relocation=True`. As at every state, its mode label is the contact mode of the motion
from it to the next state.

The finger's world pose follows its body-frame contact rigidly (it sticks to the box face), so its angle
θ_m is the box's rotation since the start.
"""

from __future__ import annotations

import math

import numpy as np

from boxstep_brax.plan import Plan
from boxstep_brax.task import TaskSpec
from planners import geometry as geo
from planners.params import PlannerParams
from planners.rrt import Edge

ALGORITHM = "cmgmp-planar"


def _runs(edges: list[Edge]):
  """[(finger, waypoints (n+1, 3), label, relocated)]: consecutive edges with one finger contact and one
  mode merged; a new run starts at every mode switch and every relocation."""
  runs = []
  for e in edges:
    last = runs[-1] if runs else None
    if last is not None and not e.relocated and last[0] == e.finger and last[2] == e.label:
      last[1].extend(e.poses[1:])
    else:
      runs.append((e.finger, list(e.poses), e.label, e.relocated and last is not None))
  return [(f, np.array(w), label, r) for f, w, label, r in runs]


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
  a, r = task.box_half, task.finger_radius
  dt = task.control_dt
  box, modes, relocation, contact, fingers = [], [], [], [], []
  for k, (finger, waypoints, label, relocated) in enumerate(_runs(edges)):
    poses, run_modes = resample_piece(waypoints, [label] * (len(waypoints) - 1), a, params.nominal_speed, dt)
    if k > 0 and not relocated:
      # The previous run's last state starts this run: its mode is the mode of the motion from it.
      modes[-1] = run_modes[0]
      poses, run_modes = poses[1:], run_modes[1:]
    # After a relocation the run starts with the previous state's pose again, with the new finger contact
    # (the previous state keeps its mode: the box does not move between the two).
    box.append(poses)
    modes += run_modes
    relocation += [relocated] + [False] * (len(poses) - 1)
    contact.append(np.tile(finger.point_body(a), (len(poses), 1)))
    fingers.append(geo.finger_centres(poses, finger, a, r))
  box = np.concatenate(box)
  finger_xz = np.concatenate(fingers)
  finger = np.concatenate([finger_xz, (box[:, 2] - box[0, 2])[:, None]], axis=1)
  return Plan(t=np.arange(len(box)) * dt, box=box, finger=finger, contact_body=np.concatenate(contact),
              mode=np.array(modes, dtype=str), relocation=np.array(relocation, dtype=bool), task=task,
              planner={"algorithm": ALGORITHM, "params": params.to_dict()}, seed=int(seed))
