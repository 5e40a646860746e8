"""The plan checker: does a plan describe a motion the quasi-static model allows, ending at the goal?

Per state: the box does not penetrate floor or step (beyond tol) and stays in the workspace; the finger
sphere does not penetrate them; the finger touches the box (|gap| ≤ tol) at its recorded body-frame contact;
every contact the mode label names as touching is touching (and within its features); some forces hold the
box quasi-statically in that mode — environment forces in their friction cones (on the cone, opposing the
slip, where sliding), the finger force in its cone and within the actuator limit, gravity balanced —
decided by an LP (HiGHS) with no margin; and the motion to the next state agrees with the mode (no slip at
sticking contacts, slip in the labelled direction at sliding ones). At a relocation state the environment
alone must also hold the box (the finger is away), all its contacts sticking. Between consecutive states
the box and (except on arrival at a relocation) the finger move at most `max_step`. The last box position
lies within the task's goal threshold.
"""
from __future__ import annotations

import numpy as np
import scipy.optimize
import scipy.sparse

from boxstep_brax.plan import Plan
from planners import geometry as geo
from planners.modes import SEP, SLIDE_POS, STICK, parse_mode_label


def _balance_lp(pose, contacts: geo.Contacts, states, finger_point, finger_normal, task):
  """The LP of quasi-static balance (no margins) as (A_eq, b_eq, A_ub, b_ub, bounds), or None if there
  is no force at all to hold the box."""
  touching = [i for i, s in enumerate(states) if s != SEP]
  r_env = contacts.offsets(pose)
  n_var = 2 * len(touching) + (2 if finger_point is not None else 0)
  if n_var == 0:
    return None
  cols, eq_extra, A_ub, b_ub, bounds = [], [], [], [], []

  def cone(j, mu):
    for sign in (1.0, -1.0):
      row = np.zeros(n_var); row[j + 1] = sign; row[j] = -mu
      A_ub.append(row); b_ub.append(0.0)

  for k, i in enumerate(touching):
    n = contacts.normals[i]
    t = geo.tangent_of(n)[0]
    cols += [geo.point_velocity_rows(r_env[i], n)[0], geo.point_velocity_rows(r_env[i], t)[0]]
    bounds += [(0, None), (None, None)]
    j = 2 * k
    if states[i] == STICK:
      cone(j, task.floor_friction)
    else:  # sliding: friction on the cone, against the slip
      row = np.zeros(n_var); row[j + 1] = 1.0
      row[j] = task.floor_friction if states[i] == SLIDE_POS else -task.floor_friction
      eq_extra.append(row)
  if finger_point is not None:
    j = 2 * len(touching)
    t = geo.tangent_of(finger_normal)[0]
    r = finger_point - pose[:2]
    cols += [geo.point_velocity_rows(r, finger_normal)[0], geo.point_velocity_rows(r, t)[0]]
    bounds += [(0, None), (None, None)]
    cone(j, task.finger_friction)
    for axis in range(2):
      for sign in (1.0, -1.0):
        row = np.zeros(n_var); row[j] = sign * finger_normal[axis]; row[j + 1] = sign * t[axis]
        A_ub.append(row); b_ub.append(task.force_limit)
  A_eq = np.vstack([np.array(cols).T] + eq_extra)
  b_eq = np.concatenate([[0.0, task.box_mass * task.gravity, 0.0], np.zeros(len(eq_extra))])
  A_ub = np.array(A_ub).reshape(-1, n_var)
  return A_eq, b_eq, A_ub, np.array(b_ub), bounds


def _feasible(lps) -> bool:
  """Whether every LP is feasible, decided together: the blocks share no variable."""
  A_eq = scipy.sparse.block_diag([lp[0] for lp in lps], format="csr")
  A_ub = scipy.sparse.block_diag([lp[2] for lp in lps], format="csr")
  res = scipy.optimize.linprog(np.zeros(A_eq.shape[1]), A_ub=A_ub if A_ub.shape[0] else None,
                               b_ub=np.concatenate([lp[3] for lp in lps]) if A_ub.shape[0] else None,
                               A_eq=A_eq, b_eq=np.concatenate([lp[1] for lp in lps]),
                               bounds=[b for lp in lps for b in lp[4]], method="highs")
  return res.status == 0


def _infeasible(lps: dict[int, tuple], batch: int = 64) -> list[int]:
  """Indices of the infeasible LPs: batches first, single LPs only inside a failing batch."""
  keys = sorted(lps)
  bad = []
  for b in range(0, len(keys), batch):
    chunk = keys[b:b + batch]
    if not _feasible([lps[k] for k in chunk]):
      bad += [k for k in chunk if not _feasible([lps[k]])]
  return bad


def _slip_problems(where, pose, next_pose, contacts: geo.Contacts, labels, tol) -> list[str]:
  """The motion to the next state must agree with the mode: a sticking contact's box point does not
  slip, a sliding one slips the labelled way (or not at all), within tol/2 per state."""
  out = []
  for name, state, point, normal in zip(contacts.names, labels, contacts.points, contacts.normals):
    if state == SEP:
      continue
    moved = next_pose[:2] + geo.rotation(next_pose[2]) @ geo.to_body(pose, point[None])[0]
    slip = float(geo.tangent_of(normal)[0] @ (moved - point))
    if (state == STICK and abs(slip) > tol / 2) or (state == SLIDE_POS and slip < -tol / 2) or (
        state not in (STICK, SLIDE_POS) and slip > tol / 2):
      out.append(f"{where}: contact {name} is labelled {state} but slips {slip:+.4f} m to the next state")
  return out


def default_max_step(plan: Plan) -> float:
  """Largest plausible motion per state: three times the nominal speed times the control step."""
  speed = plan.planner.get("params", {}).get("nominal_speed", 1.0) if isinstance(plan.planner, dict) else 1.0
  dt = float(np.min(np.diff(plan.t))) if len(plan.t) > 1 else plan.task.control_dt
  return 3.0 * float(speed) * max(dt, plan.task.control_dt)


def check_plan(plan: Plan, tol: float = 2e-3, max_step: float | None = None) -> list[str]:
  """Problems found in the plan (empty when it passes), one line each, naming the state."""
  task = plan.task
  env = geo.environment(task)
  a, radius = task.box_half, task.finger_radius
  max_step = default_max_step(plan) if max_step is None else max_step
  problems: list[str] = []
  pairs = geo.pair_index(env)
  balance_lps: dict[int, tuple] = {}
  relocation_lps: dict[int, tuple] = {}
  for k in range(len(plan)):
    pose = np.asarray(plan.box[k], dtype=float)
    where = f"state {k} (t={plan.t[k]:.3f} s)"
    depth = geo.penetration(env, pose, a)
    if depth > tol:
      problems.append(f"{where}: the box penetrates floor/step by {depth:.4f} m")
    if geo.outside_workspace(env, geo.box_corners(pose, a)):
      problems.append(f"{where}: the box leaves the workspace")
    centre = np.asarray(plan.finger[k, :2], dtype=float)
    clearance = geo.solid_distance(env, centre[None])[0] - radius
    if clearance < -tol:
      problems.append(f"{where}: the finger penetrates floor/step by {-clearance:.4f} m")
    contact = geo.finger_contact_from_point(plan.contact_body[k], a, tol)
    if contact is None:
      problems.append(f"{where}: contact point {plan.contact_body[k]} is not on the box surface")
      finger_point = None
    else:
      contact = geo.FingerContact(contact.face, float(np.clip(contact.u, -a, a)))
      expected = geo.finger_centres(pose, contact, a, radius)[0]
      finger_point = pose[:2] + geo.rotation(pose[2]) @ contact.point_body(a)
      gap = geo.box_sdf(pose, centre[None], a)[0] - radius
      if not plan.relocation[k] and abs(gap) > tol:
        problems.append(f"{where}: the finger is not in contact (gap {gap:.4f} m)")
      if np.linalg.norm(expected - centre) > tol:
        problems.append(f"{where}: the finger is not at its recorded contact point")
    try:
      states = parse_mode_label(plan.mode[k])
    except ValueError as e:
      problems.append(f"{where}: bad mode label {plan.mode[k]!r} ({e})")
      continue
    unknown = [n for n in states if n not in pairs]
    if unknown:
      problems.append(f"{where}: mode names unknown contacts {unknown}")
      continue
    names = tuple(states)
    contacts, inside = geo.contacts_by_name(env, pose, a, names)
    labels = tuple(states[n] for n in names)
    for n, s, g, ok in zip(names, labels, contacts.gaps, inside):
      if s != SEP and (abs(g) > tol or not ok):
        problems.append(f"{where}: contact {n} is labelled {s} but does not touch (gap {g:.4f} m)")
    if plan.relocation[k]:
      # The finger jumps here: the environment alone must hold the box, every contact sticking.
      resting = geo.detect_contacts(env, pose, a, tol)
      lp = _balance_lp(pose, resting, (STICK,) * len(resting), None, None, task)
      if lp is None:
        problems.append(f"{where}: relocation where the environment alone does not hold the box")
      else:
        relocation_lps[k] = lp
    if finger_point is not None:
      lp = _balance_lp(pose, contacts, labels, finger_point, contact.normal_world(pose), task)
      if lp is None:
        problems.append(f"{where}: no quasi-static forces hold the box in mode '{plan.mode[k]}'")
      else:
        balance_lps[k] = lp
    if k + 1 < len(plan):
      problems += _slip_problems(where, pose, np.asarray(plan.box[k + 1], dtype=float), contacts, labels, tol)
    if k > 0:
      step = float(geo.motion_length(plan.box[k - 1], pose, a))
      if step > max_step:
        problems.append(f"{where}: the box jumps {step:.4f} m from the previous state")
      finger_step = float(np.linalg.norm(plan.finger[k, :2] - plan.finger[k - 1, :2]))
      if not plan.relocation[k] and finger_step > max_step + tol:
        problems.append(f"{where}: the finger jumps {finger_step:.4f} m without a relocation")
  for k in _infeasible(relocation_lps):
    problems.append(f"state {k} (t={plan.t[k]:.3f} s): relocation where the environment alone does not "
                    "hold the box")
  for k in _infeasible(balance_lps):
    problems.append(f"state {k} (t={plan.t[k]:.3f} s): no quasi-static forces hold the box in mode "
                    f"'{plan.mode[k]}'")
  problems.sort(key=lambda line: int(line.split()[1]))  # "state k (...)": in state order
  goal_error = float(np.linalg.norm(plan.box[-1, :2] - np.asarray(task.goal_pose[:2])))
  if goal_error > task.goal_threshold:
    problems.append(f"last state: the box ends {goal_error:.4f} m from the goal "
                    f"(threshold {task.goal_threshold})")
  return problems
