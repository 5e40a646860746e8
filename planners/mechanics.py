"""Quasi-dynamic mechanics of the box under one contact mode: the QP of CMGMP (see shared/CMGMP.md).

Variables: the box twist v = (ẋ, ż, ω), a (normal, tangential) force pair for every touching environment
contact, and the finger's (normal, tangential) force. Minimise ½(v − v*)ᵀW(v − v*) + ε‖f‖² subject to
  sticking:  n·Jv = 0, t·Jv = 0, |f_t| ≤ μ(1 − margin) f_n, f_n ≥ 0;
  sliding±:  n·Jv = 0, ±t·Jv ≥ 0, f_t = ∓μ f_n (Coulomb: friction opposes the slip), f_n ≥ 0;
  separating: n·Jv ≥ 0, no force;
  finger:    f_n ≥ 0, |f_t| ≤ μ_finger(1 − margin) f_n, each world component within the actuator limit
             force_limit(1 − margin), no velocity rows (the finger follows the box: its dynamics are
             ignored, which is why the plan is only quasi-dynamically feasible);
  balance:   Σ Jᵀf + w_gravity = (M/h) v.
`inertia_gain` is M/h in 1/s (scaled by the box mass and inertia); 0, the default, is the quasi-static
limit h → ∞: the finger force then holds the box in equilibrium at every state, which is what the plan
checker verifies and what a tracking controller needs. The margins keep forces strictly inside the friction
cones and the force limit so that a state between two solved ones stays feasible.

Solved with `qpsolvers` on the Clarabel interior-point backend.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import qpsolvers
import scipy.sparse

from boxstep_brax.task import TaskSpec
from planners.geometry import Contacts, FingerContact, point_velocity_rows, rotation, tangent_of
from planners.modes import SEP, SLIDE_NEG, SLIDE_POS, STICK, Mode



def _clarabel(problem):
  # An infeasible QP is an answer here ("this mode cannot be held"), not something to warn about.
  with warnings.catch_warnings():
    warnings.simplefilter("ignore", UserWarning)
    return qpsolvers.solve_problem(problem, solver="clarabel")


@dataclasses.dataclass(frozen=True)
class MechanicsConfig:
  friction_margin: float = 0.05   # sticking and finger cones shrunk by this fraction
  force_margin: float = 0.05      # finger force limit shrunk by this fraction
  force_reg: float = 1e-4         # ε on ‖f‖²: picks the smallest forces among equal twists
  inertia_gain: float = 0.0       # M/h of the quasi-dynamic model (0: quasi-static)


@dataclasses.dataclass(frozen=True)
class MechanicsResult:
  twist: np.ndarray         # (3,)
  env_forces: np.ndarray    # (K, 2) world force of each environment contact on the box
  finger_force: np.ndarray  # (2,) world force of the finger on the box (zeros without a finger)


def twist_weight(task: TaskSpec) -> np.ndarray:
  """W: a rotation counts as the arc length it moves a point at box_half from the centre."""
  return np.array([1.0, 1.0, task.box_half ** 2])


def _solve(P, q, G, h, A, b, lb=None):
  problem = qpsolvers.Problem(scipy.sparse.csc_matrix(P), q, scipy.sparse.csc_matrix(G) if G is not None else None,
                              h, scipy.sparse.csc_matrix(A) if A is not None else None, b, lb, None)
  solution = _clarabel(problem)
  if not solution.found or solution.x is None or not np.all(np.isfinite(solution.x)):
    return None
  x = solution.x
  # Clarabel reports "almost solved" cases as found; keep only truly feasible points.
  if A is not None and np.max(np.abs(A @ x - b), initial=0.0) > 1e-6:
    return None
  if G is not None and np.max(G @ x - h, initial=0.0) > 1e-6:
    return None
  if lb is not None and np.max(lb - x, initial=0.0) > 1e-6:
    return None
  return x


def solve_mechanics(pose: np.ndarray, contacts: Contacts, mode: Mode, finger: FingerContact | None,
                    v_star: np.ndarray, task: TaskSpec, cfg: MechanicsConfig = MechanicsConfig(),
                    finger_force: np.ndarray | None = None):
  """The QP above; returns a MechanicsResult, or None when the mode cannot be held with this finger.

  With `finger_force` (world) the finger's force is prescribed instead of chosen: the QP then answers
  whether the box can move in this mode under that push (with inertia_gain > 0, a net force moves it).
  """
  pose = np.asarray(pose, dtype=float)
  W = twist_weight(task)
  mu, mu_f = task.floor_friction, task.finger_friction
  mu_stick = mu * (1 - cfg.friction_margin)
  touching = [i for i, s in enumerate(mode) if s != SEP]
  n_env = 2 * len(touching)
  n_fin = 2 if finger is not None else 0
  nx = 3 + n_env + n_fin
  N = contacts.normal_rows(pose)
  T = contacts.tangent_rows(pose)

  P = np.diag(np.concatenate([W, np.full(n_env + n_fin, 2 * cfg.force_reg)]))
  q = np.zeros(nx)
  q[:3] = -W * np.asarray(v_star, dtype=float)
  lb = np.full(nx, -np.inf)

  A_rows, b_rows, G_rows, h_rows = [], [], [], []

  def row(entries):
    r = np.zeros(nx)
    for idx, val in entries:
      r[idx] += val
    return r

  # Balance: Σ wrench(f) − (M/h) v = −w_gravity.
  mass_diag = np.array([task.box_mass, task.box_mass, task.box_mass * (2 * task.box_half) ** 2 / 6])
  balance = np.zeros((3, nx))
  balance[:, :3] = -cfg.inertia_gain * np.diag(mass_diag)

  for i, s in enumerate(mode):
    n_row, t_row = N[i], T[i]
    if s == SEP:
      G_rows.append(row([(k, -n_row[k]) for k in range(3)])); h_rows.append(0.0)
      continue
    j = 3 + 2 * touching.index(i)
    balance[:, j] = n_row          # wrench of a unit normal force
    balance[:, j + 1] = t_row      # wrench of a unit tangential force
    lb[j] = 0.0
    A_rows.append(row([(k, n_row[k]) for k in range(3)])); b_rows.append(0.0)
    if s == STICK:
      A_rows.append(row([(k, t_row[k]) for k in range(3)])); b_rows.append(0.0)
      G_rows.append(row([(j + 1, 1.0), (j, -mu_stick)])); h_rows.append(0.0)
      G_rows.append(row([(j + 1, -1.0), (j, -mu_stick)])); h_rows.append(0.0)
    elif s in (SLIDE_POS, SLIDE_NEG):
      sign = 1.0 if s == SLIDE_POS else -1.0
      G_rows.append(row([(k, -sign * t_row[k]) for k in range(3)])); h_rows.append(0.0)
      A_rows.append(row([(j + 1, 1.0), (j, sign * mu)])); b_rows.append(0.0)
    else:
      raise ValueError(f"unknown contact state {s!r}")

  if finger is not None:
    j = 3 + n_env
    point = pose[:2] + rotation(pose[2]) @ finger.point_body(task.box_half)
    n_w = finger.normal_world(pose)
    t_w = tangent_of(n_w)[0]
    r = point - pose[:2]
    balance[:, j] = point_velocity_rows(r, n_w)[0]
    balance[:, j + 1] = point_velocity_rows(r, t_w)[0]
    lb[j] = 0.0
    mu_fs = mu_f * (1 - cfg.friction_margin)
    G_rows.append(row([(j + 1, 1.0), (j, -mu_fs)])); h_rows.append(0.0)
    G_rows.append(row([(j + 1, -1.0), (j, -mu_fs)])); h_rows.append(0.0)
    f_max = task.force_limit * (1 - cfg.force_margin)
    for axis in range(2):
      for sign in (1.0, -1.0):
        G_rows.append(row([(j, sign * n_w[axis]), (j + 1, sign * t_w[axis])])); h_rows.append(f_max)
    if finger_force is not None:
      for axis in range(2):
        A_rows.append(row([(j, n_w[axis]), (j + 1, t_w[axis])])); b_rows.append(float(finger_force[axis]))

  gravity = np.array([0.0, -task.box_mass * task.gravity, 0.0])
  A = np.vstack([balance] + A_rows)
  b = np.concatenate([-gravity, b_rows])
  G = np.vstack(G_rows) if G_rows else None
  h = np.array(h_rows) if G_rows else None
  x = _solve(P, q, G, h, A, b, lb)
  if x is None:
    return None
  env_forces = np.zeros((len(mode), 2))
  for i in touching:
    j = 3 + 2 * touching.index(i)
    env_forces[i] = x[j] * contacts.normals[i] + x[j + 1] * tangent_of(contacts.normals[i])[0]
  finger_force = np.zeros(2)
  if finger is not None:
    j = 3 + n_env
    finger_force = x[j] * n_w + x[j + 1] * t_w
  return MechanicsResult(twist=x[:3], env_forces=env_forces, finger_force=finger_force)


def statically_stable(pose: np.ndarray, contacts: Contacts, task: TaskSpec,
                      cfg: MechanicsConfig = MechanicsConfig()) -> bool:
  """Whether the environment alone holds the box at rest (all contacts sticking, no finger)."""
  if len(contacts) == 0:
    return False
  return solve_mechanics(pose, contacts, (STICK,) * len(contacts), None, np.zeros(3), task, cfg) is not None


def project_twists(pose: np.ndarray, contacts: Contacts, modes: list[Mode], v_star: np.ndarray,
                   task: TaskSpec) -> np.ndarray:
  """Kinematic projection of v* onto the closure of each mode's twist cone (one batched QP): (M, 3)."""
  if not modes:
    return np.zeros((0, 3))
  pose = np.asarray(pose, dtype=float)
  W = twist_weight(task)
  N, T = contacts.normal_rows(pose), contacts.tangent_rows(pose)
  M = len(modes)
  nx = 3 * M
  P = scipy.sparse.diags(np.tile(W, M))
  q = -np.tile(W * np.asarray(v_star, dtype=float), M)
  A_rows, G_rows = [], []
  for m, mode in enumerate(modes):
    base = 3 * m
    for s, n_row, t_row in zip(mode, N, T):
      if s == SEP:
        G_rows.append((base, -n_row))
        continue
      A_rows.append((base, n_row))
      if s == STICK:
        A_rows.append((base, t_row))
      elif s == SLIDE_POS:
        G_rows.append((base, -t_row))
      else:
        G_rows.append((base, t_row))

  def stack(rows):
    if not rows:
      return None
    data = np.concatenate([r for _, r in rows])
    cols = np.concatenate([np.arange(b, b + 3) for b, _ in rows])
    rr = np.repeat(np.arange(len(rows)), 3)
    return scipy.sparse.csc_matrix((data, (rr, cols)), shape=(len(rows), nx))

  A, G = stack(A_rows), stack(G_rows)
  problem = qpsolvers.Problem(scipy.sparse.csc_matrix(P), q, G, np.zeros(len(G_rows)) if G is not None else None,
                              A, np.zeros(len(A_rows)) if A is not None else None)
  solution = _clarabel(problem)
  if not solution.found or solution.x is None:
    # The feasible set always contains v = 0: a failure here is numerical; no mode makes progress.
    return np.zeros((M, 3))
  return solution.x.reshape(M, 3)


def responses(pose: np.ndarray, contacts: Contacts, modes: list[Mode], finger: FingerContact,
              finger_force: np.ndarray, task: TaskSpec, cfg: MechanicsConfig) -> dict[Mode, np.ndarray]:
  """The modes in which the box can respond to a prescribed finger push, and the twist in each."""
  out = {}
  for mode in modes:
    res = solve_mechanics(pose, contacts, mode, finger, np.zeros(3), task, cfg, finger_force=finger_force)
    if res is not None:
      out[mode] = res.twist
  return out
