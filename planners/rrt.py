"""The CMGMP search: an RRT over box poses whose edges follow one contact mode under quasi-static mechanics.

Each iteration either extends the nearest not-yet-goal-extended node toward the goal (probability
`goal_bias`; each node at most once) or extends the nearest node toward a uniform sample. An extension
steers (clips the difference to eps_trans / eps_angle: the desired twist v*), projects v* onto every
feasible environment contact mode, keeps per contacting/separating pattern the all-sticking mode and the
best sliding one, and, in the order of their progress toward the target until `max_modes` edges are made,
chooses a finger contact (the parent's if
the mechanics QP holds the box with it, else a random relocation, allowed only where the environment alone
holds the box) and integrates forward. Distances: translation + box_half × rotation toward samples,
translation only toward the goal (the paper's modification: orientation is free at the goal).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from boxstep_brax.errors import BoxstepError
from boxstep_brax.task import TaskSpec
from planners import geometry as geo
from planners.mechanics import project_twists, solve_mechanics, statically_stable, twist_weight
from planners.modes import SEP, Mode, all_sticking, contacting, enumerate_modes, mode_label
from planners.params import PlannerParams


@dataclasses.dataclass(frozen=True)
class Edge:
  """A motion under one mode with one finger contact; poses[0] is the parent's pose."""

  poses: np.ndarray
  label: str
  finger: geo.FingerContact
  relocated: bool


@dataclasses.dataclass
class Node:
  pose: np.ndarray
  contacts: geo.Contacts
  finger: geo.FingerContact | None
  parent: int
  edge: Edge | None
  goal_extended: bool = False
  modes: list[Mode] | None = None
  stable: bool | None = None


@dataclasses.dataclass
class SearchResult:
  nodes: list[Node]
  goal_node: int | None
  samples: int
  best_node: int

  def best_distance(self, task: TaskSpec) -> float:
    return float(np.linalg.norm(self.nodes[self.best_node].pose[:2] - np.asarray(task.goal_pose[:2])))

  def path(self) -> list[Edge]:
    """Edges from the root to the goal node."""
    edges, i = [], self.goal_node
    while i is not None and i >= 0 and self.nodes[i].edge is not None:
      edges.append(self.nodes[i].edge)
      i = self.nodes[i].parent
    return edges[::-1]


def check_task_plannable(task: TaskSpec) -> None:
  """Refuses tasks the planner cannot work on, with one clear line."""
  env = geo.environment(task)
  a = task.box_half
  goal = np.asarray(task.goal_pose, dtype=float)
  x_min, x_max, z_max = task.workspace
  if not (x_min + a <= goal[0] <= x_max - a and goal[1] + a <= z_max):
    raise BoxstepError(f"task goal {tuple(goal[:2])} lies outside the workspace {task.workspace}")
  if geo.solid_depth(env, goal[None, :2])[0] > -a + 1e-9:
    raise BoxstepError(f"task goal {tuple(goal[:2])} puts the box inside the step or floor")
  start = np.asarray(task.start_pose, dtype=float)
  if geo.penetration(env, start, a) > 1e-6:
    raise BoxstepError(f"task start pose {tuple(start)} penetrates the floor or step")


class Planner:
  """One search (holds the task, parameters, the tree and the random generator)."""

  def __init__(self, task: TaskSpec, params: PlannerParams, seed: int):
    check_task_plannable(task)
    self.task, self.params = task, params
    self.rng = np.random.default_rng(seed)
    self.env = geo.environment(task, params.contact_tol)
    self.cfg = params.mechanics()
    self.a = task.box_half
    self.W = twist_weight(task)
    self.goal = np.asarray(task.goal_pose, dtype=float)
    self.goal_reach = params.goal_tolerance_frac * task.goal_threshold
    start = np.asarray(task.start_pose, dtype=float)
    # The root keeps the finger where the task starts it (the env's initial finger), if it can push there.
    start_contact = geo.finger_contact_from_point(
        np.array([-self.a, task.finger_start_height]), self.a)
    self.nodes: list[Node] = [Node(start, self._contacts(start), start_contact, -1, None)]
    self._poses = [start]

  # -- geometry helpers -----------------------------------------------------------------------------------
  def _contacts(self, pose):
    return geo.detect_contacts(self.env, pose, self.a, self.params.contact_tol)

  def _distance(self, pose, target, to_goal):
    d = np.linalg.norm(np.asarray(pose)[..., :2] - target[:2], axis=-1)
    if to_goal:
      return d
    return d + self.a * np.abs(geo.wrap_angle(np.asarray(pose)[..., 2] - target[2]))

  def _steer(self, pose, target, to_goal):
    dp = target[:2] - pose[:2]
    n = np.linalg.norm(dp)
    if n > self.params.eps_trans:
      dp *= self.params.eps_trans / n
    dth = 0.0 if to_goal else float(np.clip(geo.wrap_angle(target[2] - pose[2]),
                                            -self.params.eps_angle, self.params.eps_angle))
    return np.array([dp[0], dp[1], dth])

  def _length(self, v):
    return math.hypot(v[0], v[1]) + self.a * abs(v[2])

  def _pose_ok(self, pose, finger, active_names):
    """'ok', or why a pose cannot be on an edge: the box penetrates, the finger penetrates or leaves the
    workspace, or a touching contact left its features' extent."""
    if geo.penetration(self.env, pose, self.a) > self.params.contact_tol:
      return "penetration"
    if geo.outside_workspace(self.env, geo.box_corners(pose, self.a)):
      return "workspace"
    if geo.finger_clearance(self.env, pose, finger, self.a, self.task.finger_radius)[0] < -self.params.contact_tol:
      return "finger"
    centre = geo.finger_centres(pose, finger, self.a, self.task.finger_radius)
    if geo.outside_workspace(self.env, centre, self.task.finger_radius):
      return "finger"
    if active_names:
      _, inside = geo.contacts_by_name(self.env, pose, self.a, active_names)
      if not np.all(inside):
        return "vanished"
    return "ok"

  def _project(self, pose, active_names):
    """Back onto the mode's contact manifold: the touching contacts' gaps to zero (smallest W-weighted
    correction, Gauss-Newton). A constant-twist step keeps them only to first order: a corner sliding
    on the floor while the box turns would otherwise lift off (or sink in) by the second-order term."""
    if not active_names:
      return pose
    winv = 1.0 / self.W
    for _ in range(3):
      c, _ = geo.contacts_by_name(self.env, pose, self.a, active_names)
      if np.max(np.abs(c.gaps)) < 1e-10:
        break
      rows = c.normal_rows(pose)
      dq = winv * (rows.T @ np.linalg.lstsq((rows * winv) @ rows.T, -c.gaps, rcond=None)[0])
      pose = pose + dq
    return pose

  def _on_manifold(self, pose, active_names) -> bool:
    if not active_names:
      return True
    c, _ = geo.contacts_by_name(self.env, pose, self.a, active_names)
    return bool(np.all(np.abs(c.gaps) <= 0.1 * self.params.contact_tol))

  # -- extension ------------------------------------------------------------------------------------------
  def _candidate_modes(self, node: Node, v_star):
    if node.modes is None:
      node.modes = enumerate_modes(node.contacts.normal_rows(node.pose), node.contacts.tangent_rows(node.pose))
    # A box touching nothing would rest on the finger alone (balanced on a sphere): never planned.
    modes = [m for m in node.modes if any(s != SEP for s in m)]
    if not modes:
      return []
    proj = project_twists(node.pose, node.contacts, modes, v_star, self.task)
    ref = math.sqrt(float(v_star @ (self.W * v_star)))
    progress = proj @ (self.W * v_star) / max(ref, 1e-12)
    best: dict = {}
    for m, p in zip(modes, progress):
      kind = (contacting(m), all_sticking(m))
      if p > best.get(kind, (None, -np.inf))[1]:
        best[kind] = (m, p)
    ranked = sorted(best.values(), key=lambda mp: -mp[1])
    return [m for m, p in ranked if p > 0.05 * ref]

  def _stable(self, node: Node) -> bool:
    if node.stable is None:
      node.stable = statically_stable(node.pose, node.contacts, self.task, self.cfg)
    return node.stable

  def _finger_for(self, node: Node, mode: Mode, v_star):
    """(finger, relocated) that holds the box in this mode at the node, or None."""
    if node.finger is not None:
      if solve_mechanics(node.pose, node.contacts, mode, node.finger, v_star, self.task, self.cfg) is not None:
        return node.finger, False
    if self.params.relocation_tries == 0 or not self._stable(node):
      return None
    span = self.task.contact_span
    for _ in range(self.params.relocation_tries):
      finger = geo.FingerContact(face=int(self.rng.integers(4)), u=float(self.rng.uniform(-span, span)))
      if self._pose_ok(node.pose, finger, ()) != "ok":
        continue
      if solve_mechanics(node.pose, node.contacts, mode, finger, v_star, self.task, self.cfg) is not None:
        return finger, True
    return None

  def _integrate(self, node: Node, mode: Mode, finger, target, to_goal):
    """Poses along the mode from the node toward the target (forward integration of the QP twist)."""
    p = self.params
    names = node.contacts.names
    active = tuple(n for n, s in zip(names, mode) if s != SEP)
    pose = node.pose.copy()
    poses = [pose]
    traveled = 0.0
    max_steps = int(math.ceil(p.eps_trans / p.step_length)) + 2
    for _ in range(max_steps):
      d_now = float(self._distance(pose, target, to_goal))
      if d_now < 1e-4:
        break
      v_star = self._steer(pose, target, to_goal)
      contacts, _ = geo.contacts_by_name(self.env, pose, self.a, names)
      res = solve_mechanics(pose, contacts, mode, finger, v_star, self.task, self.cfg)
      if res is None:
        if len(poses) > 1:
          poses.pop()  # the last pose cannot be held in this mode: the edge ends before it
        break
      v = res.twist
      vlen = self._length(v)
      if vlen < 1e-9:
        break
      alpha = min(p.step_length, p.eps_trans - traveled, d_now) / vlen
      new = self._project(geo.advance(pose, v, alpha), active)
      if not self._on_manifold(new, active):
        break  # the projection cannot keep the mode's contacts (its twist is degenerate here)
      status = self._pose_ok(new, finger, active)
      if status != "ok":
        # Bisect to the last admissible fraction of the step: a new contact ends the edge touching.
        lo, hi = 0.0, 1.0
        for _ in range(12):
          mid = 0.5 * (lo + hi)
          cand = self._project(geo.advance(pose, v, alpha * mid), active)
          if self._pose_ok(cand, finger, active) == "ok":
            lo = mid
          else:
            hi = mid
        if lo * alpha * vlen < 1e-5:
          break
        new = self._project(geo.advance(pose, v, alpha * lo), active)
        if not self._on_manifold(new, active):
          break
      if float(self._distance(new, target, to_goal)) >= d_now - 1e-7:
        break
      traveled += float(geo.motion_length(pose, new, self.a))
      poses.append(new)
      pose = new
      if status != "ok" or traveled >= p.eps_trans - 1e-9:
        break
    if len(poses) > 1:
      # The end pose must be holdable too (the next QP above checked every other pose).
      contacts, _ = geo.contacts_by_name(self.env, poses[-1], self.a, names)
      if solve_mechanics(poses[-1], contacts, mode, finger, self._steer(poses[-1], target, to_goal),
                         self.task, self.cfg) is None:
        poses.pop()
    return np.array(poses)

  def extend(self, index: int, target, to_goal: bool) -> list[int]:
    node = self.nodes[index]
    v_star = self._steer(node.pose, target, to_goal)
    if not np.any(v_star):
      return []
    children = []
    for mode in self._candidate_modes(node, v_star):
      choice = self._finger_for(node, mode, v_star)
      if choice is None:
        continue
      finger, relocated = choice
      poses = self._integrate(node, mode, finger, target, to_goal)
      if len(poses) < 2 or geo.motion_length(poses[0], poses[-1], self.a) < 1e-3:
        continue
      edge = Edge(poses=poses, label=mode_label(node.contacts.names, mode), finger=finger, relocated=relocated)
      end = poses[-1]
      self.nodes.append(Node(end, self._contacts(end), finger, index, edge))
      self._poses.append(end)
      children.append(len(self.nodes) - 1)
      if len(children) >= self.params.max_modes:
        break
    return children

  # -- the loop -------------------------------------------------------------------------------------------
  def _sample(self):
    x_min, x_max, _ = self.task.workspace
    z_top = self.task.step_height + math.sqrt(2) * self.a
    return np.array([self.rng.uniform(x_min + self.a, x_max - self.a), self.rng.uniform(0.0, z_top),
                     self.rng.uniform(-math.pi, math.pi)])

  def search(self, progress: Callable[[int, float], None] | None = None) -> SearchResult:
    goal_d = [float(self._distance(self.nodes[0].pose, self.goal, True))]
    best = 0
    for sample in range(1, self.params.max_samples + 1):
      poses = np.array(self._poses)
      open_goal = [i for i, n in enumerate(self.nodes) if not n.goal_extended]
      if open_goal and self.rng.random() < self.params.goal_bias:
        index = min(open_goal, key=lambda i: goal_d[i])
        self.nodes[index].goal_extended = True
        children = self.extend(index, self.goal, True)
      else:
        target = self._sample()
        index = int(np.argmin(self._distance(poses, target, False)))
        children = self.extend(index, target, False)
      for c in children:
        goal_d.append(float(self._distance(self.nodes[c].pose, self.goal, True)))
        if goal_d[c] < goal_d[best]:
          best = c
      if progress is not None:
        progress(sample, goal_d[best])
      if goal_d[best] <= self.goal_reach:
        return SearchResult(self.nodes, best, sample, best)
    return SearchResult(self.nodes, None, self.params.max_samples, best)
