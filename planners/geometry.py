"""Planar contact geometry of the box-over-a-step task, in numpy (the planner's hot path).

Conventions are those of `boxstep_brax.task` / `boxstep_brax.geometry`: points are (x, z) in the world, a
pose is (x, z, θ) of the box centre, θ is a rotation about +y (positive = clockwise seen with x right and
z up), the world-from-body rotation is [[c, s], [-s, c]].

A twist is v = (ẋ, ż, ω) of the box centre with ω = θ̇. A box point at world offset r from the centre then
moves with (ẋ + ω r_z, ż − ω r_x) (ω about +y), and a force f at r exerts the torque r_z f_x − r_x f_z about
+y: the wrench of f is (f_x, f_z, r_z f_x − r_x f_z), the transpose of the velocity map (power balance).

Box features, body frame (half side a): corners c0 = (−a, −a), c1 = (a, −a), c2 = (a, a), c3 = (−a, a);
faces f0 bottom (−z), f1 right (+x), f2 top (+z), f3 left (−x); face k runs from corner k to corner k+1.

The environment is the floor and the step solid [step_x, step_end] × (−∞, step_height], described by the
segments of its surface (outward normals) and its convex corners ("edges"). An environment contact is
either a box corner on a surface segment or an environment edge on a box face; its normal `n` points out of
the environment into the box (the direction of the contact force on the box), its tangent t = (n_z, −n_x).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from boxstep_brax.task import TaskSpec

CORNER_SIGNS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
FACE_NORMALS = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
# Face k's direction from corner k to corner k+1 (counter-clockwise in body coordinates).
FACE_TANGENTS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])


def rotation(theta: float) -> np.ndarray:
  """World-from-body rotation for θ about +y."""
  c, s = np.cos(theta), np.sin(theta)
  return np.array([[c, s], [-s, c]])


def to_world(pose: np.ndarray, points_body: np.ndarray) -> np.ndarray:
  """Body points (..., 2) of a box at `pose` in the world."""
  return pose[:2] + points_body @ rotation(pose[2]).T


def to_body(pose: np.ndarray, points_world: np.ndarray) -> np.ndarray:
  return (points_world - pose[:2]) @ rotation(pose[2])


def wrap_angle(theta):
  return (np.asarray(theta) + np.pi) % (2 * np.pi) - np.pi


def point_velocity_rows(offsets: np.ndarray, directions: np.ndarray) -> np.ndarray:
  """Rows mapping a twist to the velocity of box points (world offsets r) along unit directions d.

  d·(ẋ + ω r_z, ż − ω r_x) = [d_x, d_z, d_x r_z − d_z r_x]·v; the same row is the wrench of a unit force d.
  """
  r, d = np.atleast_2d(offsets), np.atleast_2d(directions)
  return np.stack([d[:, 0], d[:, 1], d[:, 0] * r[:, 1] - d[:, 1] * r[:, 0]], axis=1)


def tangent_of(normals: np.ndarray) -> np.ndarray:
  n = np.atleast_2d(normals)
  return np.stack([n[:, 1], -n[:, 0]], axis=1)


# ---------------------------------------------------------------------------------------------------------
# Rigid motions along a constant twist (screw motions in the plane).

def advance(pose: np.ndarray, twist: np.ndarray, dt: float = 1.0) -> np.ndarray:
  """The pose after moving with the constant twist for dt: a rotation about the instantaneous centre.

  Exact (not a first-order step), so a box pivoting about a sticking corner keeps that corner in place.
  """
  pose = np.asarray(pose, dtype=float)
  vx, vz, w = np.asarray(twist, dtype=float) * dt
  if abs(w) < 1e-12:
    return pose + np.array([vx, vz, 0.0])
  # Centre of rotation c: the point whose velocity vanishes, v + ω (p_z − c_z, −(p_x − c_x)) = 0.
  c = pose[:2] + np.array([vz / w, -vx / w])
  return np.concatenate([c + rotation(w) @ (pose[:2] - c), [pose[2] + w]])


def twist_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
  """The constant twist that carries pose a to pose b in unit time (θ taken as given, not wrapped)."""
  a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
  w = b[2] - a[2]
  if abs(w) < 1e-12:
    return np.array([b[0] - a[0], b[1] - a[1], 0.0])
  # b_p = c + R(w)(a_p − c)  ⇒  (I − R(w)) c = b_p − R(w) a_p.
  rot = rotation(w)
  c = np.linalg.solve(np.eye(2) - rot, b[:2] - rot @ a[:2])
  return np.array([w * (a[1] - c[1]), -w * (a[0] - c[0]), w])


def motion_length(a: np.ndarray, b: np.ndarray, rot_length: float) -> np.ndarray:
  """Path length of the box between poses: centre translation plus rot_length × rotation."""
  d = np.asarray(b) - np.asarray(a)
  return np.hypot(d[..., 0], d[..., 1]) + rot_length * np.abs(d[..., 2])


# ---------------------------------------------------------------------------------------------------------
# The environment.

@dataclasses.dataclass(frozen=True)
class Environment:
  """Floor and step of a task, as surface segments and convex edges (arrays, built once per task)."""

  seg_names: tuple[str, ...]
  seg_start: np.ndarray   # (S, 2)
  seg_dir: np.ndarray     # (S, 2) unit direction
  seg_len: np.ndarray     # (S,)
  seg_normal: np.ndarray  # (S, 2) outward (into free space)
  seg_lo: np.ndarray      # (S,) smallest admissible arc position of a corner contact
  seg_hi: np.ndarray      # (S,)
  edge_names: tuple[str, ...]
  edges: np.ndarray       # (E, 2) convex corners of the step
  step_x: float
  step_end: float
  step_height: float
  x_min: float
  x_max: float
  z_max: float
  pair_ids: dict = dataclasses.field(default_factory=dict, compare=False)  # pair name -> index


def environment(task: TaskSpec, tol: float = 1e-3) -> Environment:
  """The surface of floor + step. A corner contact may reach a segment's concave end (the floor meets
  the riser) within `tol`, but stops exactly at a convex end: beyond it the step edge touches a box face,
  which is the edge's own contact."""
  x0, x1, z_max = task.workspace
  sx, se, h = task.step_x, task.step_end, task.step_height
  up, left, right = (0.0, 1.0), (-1.0, 0.0), (1.0, 0.0)
  # (name, start, end, outward normal, start is concave, end is concave)
  segs = [("floor", (x0, 0.0), (sx, 0.0), up, False, True),
          ("riser", (sx, 0.0), (sx, h), left, True, False),
          ("top", (sx, h), (se, h), up, False, False),
          ("back", (se, h), (se, 0.0), right, False, True),
          ("floor2", (se, 0.0), (x1, 0.0), up, True, False)]
  start = np.array([s[1] for s in segs])
  end = np.array([s[2] for s in segs])
  length = np.linalg.norm(end - start, axis=1)
  lo = np.array([-tol if s[4] else 0.0 for s in segs])
  hi = length + np.array([tol if s[5] else 0.0 for s in segs])
  env = Environment(
      seg_names=tuple(s[0] for s in segs), seg_start=start, seg_dir=(end - start) / length[:, None],
      seg_len=length, seg_normal=np.array([s[3] for s in segs]), seg_lo=lo, seg_hi=hi,
      edge_names=("edge", "back_edge"), edges=np.array([[sx, h], [se, h]]),
      step_x=sx, step_end=se, step_height=h, x_min=x0, x_max=x1, z_max=z_max)
  env.pair_ids.update({n: i for i, n in enumerate(pair_names(env))})
  return env


def solid_depth(env: Environment, points: np.ndarray) -> np.ndarray:
  """How deep world points lie inside floor or step (≤ 0: outside); (N, 2) -> (N,)."""
  p = np.atleast_2d(points)
  floor = -p[:, 1]
  inside_step = np.minimum.reduce([p[:, 0] - env.step_x, env.step_end - p[:, 0], env.step_height - p[:, 1]])
  return np.maximum(floor, inside_step)


def solid_distance(env: Environment, points: np.ndarray) -> np.ndarray:
  """Signed distance from world points to floor ∪ step (negative inside); (N, 2) -> (N,)."""
  p = np.atleast_2d(points)
  dx = np.maximum.reduce([env.step_x - p[:, 0], np.zeros(len(p)), p[:, 0] - env.step_end])
  dz = np.maximum(p[:, 1] - env.step_height, 0.0)
  to_step = np.where((dx > 0) | (dz > 0), np.hypot(dx, dz),
                     -np.minimum.reduce([p[:, 0] - env.step_x, env.step_end - p[:, 0],
                                         env.step_height - p[:, 1]]))
  return np.minimum(p[:, 1], to_step)


def box_sdf(pose: np.ndarray, points: np.ndarray, half: float) -> np.ndarray:
  """Signed distance from world points to a square box (negative inside); (N, 2) -> (N,)."""
  q = np.abs(to_body(pose, np.atleast_2d(points))) - half
  outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
  return outside + np.minimum(q.max(axis=1), 0.0)


def box_corners(pose: np.ndarray, half: float) -> np.ndarray:
  return to_world(pose, half * CORNER_SIGNS)


def penetration(env: Environment, pose: np.ndarray, half: float) -> float:
  """Deepest overlap of the box with floor/step: box corners inside the solid, or step edges inside the
  box (two convex polygons overlap only if a vertex of one lies inside the other, or they cross, which
  for a square and a step lower than its side leaves a corner below the floor)."""
  corners = solid_depth(env, box_corners(pose, half)).max()
  edges = (-box_sdf(pose, env.edges, half)).max()
  return float(max(corners, edges))


def outside_workspace(env: Environment, points: np.ndarray, margin: float = 0.0) -> bool:
  p = np.atleast_2d(points)
  return bool(np.any(p[:, 0] - margin < env.x_min) or np.any(p[:, 0] + margin > env.x_max)
              or np.any(p[:, 1] + margin > env.z_max))


# ---------------------------------------------------------------------------------------------------------
# Environment contacts of a box pose.

@dataclasses.dataclass(frozen=True)
class Contacts:
  """Environment contacts of a box pose: names like 'c1@floor' or 'edge@f1', world points, normals."""

  names: tuple[str, ...]
  points: np.ndarray   # (K, 2) world
  normals: np.ndarray  # (K, 2) into the box
  gaps: np.ndarray     # (K,)

  def __len__(self):
    return len(self.names)

  def offsets(self, pose: np.ndarray) -> np.ndarray:
    return self.points - np.asarray(pose)[:2]

  def normal_rows(self, pose: np.ndarray) -> np.ndarray:
    return point_velocity_rows(self.offsets(pose), self.normals)

  def tangent_rows(self, pose: np.ndarray) -> np.ndarray:
    return point_velocity_rows(self.offsets(pose), tangent_of(self.normals))


def pair_names(env: Environment) -> list[str]:
  """Names of every feature pair, in `_all_pairs` order: 'c<corner>@<segment>', then '<edge>@f<face>'."""
  return ([f"c{c}@{s}" for c in range(4) for s in env.seg_names]
          + [f"{e}@f{f}" for e in env.edge_names for f in range(4)])


def _all_pairs(env: Environment, pose: np.ndarray, half: float):
  """Every (box corner, segment) and (edge, box face) pair: names, points, normals, gaps, in-extent."""
  corners = box_corners(pose, half)                            # (4, 2)
  rel = corners[:, None, :] - env.seg_start[None, :, :]        # (4, S, 2)
  arc = np.einsum("csk,sk->cs", rel, env.seg_dir)
  gap_cs = np.einsum("csk,sk->cs", rel, env.seg_normal)
  in_cs = (arc >= env.seg_lo) & (arc <= env.seg_hi)
  n_cs = np.broadcast_to(env.seg_normal, gap_cs.shape + (2,))
  p_cs = np.broadcast_to(corners[:, None, :], gap_cs.shape + (2,))

  rot = rotation(pose[2])
  face_n = FACE_NORMALS @ rot.T                                # (4, 2) world outward normals
  face_t = FACE_TANGENTS @ rot.T
  face_c = pose[:2] + half * face_n                            # face centres
  rel_e = env.edges[:, None, :] - face_c[None, :, :]           # (E, 4, 2)
  gap_ef = np.einsum("efk,fk->ef", rel_e, face_n)
  along = np.einsum("efk,fk->ef", rel_e, face_t)
  in_ef = np.abs(along) <= half + 1e-9
  n_ef = np.broadcast_to(-face_n, gap_ef.shape + (2,))
  p_ef = np.broadcast_to(env.edges[:, None, :], gap_ef.shape + (2,))
  names = pair_names(env)
  points = np.concatenate([p_cs.reshape(-1, 2), p_ef.reshape(-1, 2)])
  normals = np.concatenate([n_cs.reshape(-1, 2), n_ef.reshape(-1, 2)])
  gaps = np.concatenate([gap_cs.ravel(), gap_ef.ravel()])
  inside = np.concatenate([in_cs.ravel(), in_ef.ravel()])
  return names, points, normals, gaps, inside


def detect_contacts(env: Environment, pose: np.ndarray, half: float, tol: float) -> Contacts:
  """Pairs touching within tol (|gap| ≤ tol), one per (point, normal): a box corner resting exactly on a
  step edge is both 'corner on the top' and 'edge on the face', the same contact; the first is kept."""
  names, points, normals, gaps, inside = _all_pairs(env, np.asarray(pose, dtype=float), half)
  keep = []
  for i in np.flatnonzero(inside & (np.abs(gaps) <= tol)):
    duplicate = any(np.linalg.norm(points[i] - points[j]) <= 2 * tol and normals[i] @ normals[j] > 0.999
                    for j in keep)
    if not duplicate:
      keep.append(i)
  keep = np.array(keep, dtype=int)
  return Contacts(names=tuple(names[i] for i in keep), points=points[keep], normals=normals[keep],
                  gaps=gaps[keep])


def contacts_by_name(env: Environment, pose: np.ndarray, half: float,
                     names: tuple[str, ...]) -> tuple[Contacts, np.ndarray]:
  """The named contact pairs at a pose (tracking a node's contacts along an edge) and whether each is
  still within its features' extent."""
  _, points, normals, gaps, inside = _all_pairs(env, np.asarray(pose, dtype=float), half)
  idx = np.array([env.pair_ids[n] for n in names], dtype=int)
  return (Contacts(names=tuple(names), points=points[idx], normals=normals[idx], gaps=gaps[idx]),
          inside[idx])


def pair_index(env: Environment) -> dict[str, int]:
  return dict(env.pair_ids)


# ---------------------------------------------------------------------------------------------------------
# The finger.

@dataclasses.dataclass(frozen=True)
class FingerContact:
  """Where the finger touches the box: face k at arc position u from the face centre (body frame)."""

  face: int
  u: float

  def point_body(self, half: float) -> np.ndarray:
    return half * FACE_NORMALS[self.face] + self.u * FACE_TANGENTS[self.face]

  def centre_body(self, half: float, radius: float) -> np.ndarray:
    return self.point_body(half) + radius * FACE_NORMALS[self.face]

  def normal_world(self, pose: np.ndarray) -> np.ndarray:
    """Direction of the finger's push on the box (into the box)."""
    return -rotation(pose[2]) @ FACE_NORMALS[self.face]


def finger_contact_from_point(point_body: np.ndarray, half: float, tol: float = 1e-6) -> FingerContact | None:
  """Recovers the face and arc position of a body-frame contact point on the box surface (within tol)."""
  p = np.asarray(point_body, dtype=float)
  k = int(np.argmax(FACE_NORMALS @ p))
  u = float(FACE_TANGENTS[k] @ p)
  if abs(FACE_NORMALS[k] @ p - half) > tol or abs(u) > half + tol:
    return None
  return FingerContact(face=k, u=u)


def finger_centres(poses: np.ndarray, finger: FingerContact, half: float, radius: float) -> np.ndarray:
  """Finger sphere centres in the world for box poses (N, 3) -> (N, 2)."""
  poses = np.atleast_2d(poses)
  c = finger.centre_body(half, radius)
  cth, sth = np.cos(poses[:, 2]), np.sin(poses[:, 2])
  return poses[:, :2] + np.stack([cth * c[0] + sth * c[1], -sth * c[0] + cth * c[1]], axis=1)


def finger_clearance(env: Environment, poses: np.ndarray, finger: FingerContact, half: float,
                     radius: float) -> np.ndarray:
  """Distance from the finger sphere to floor/step at each box pose (negative: penetrating)."""
  return solid_distance(env, finger_centres(poses, finger, half, radius)) - radius
