"""The plan checker: does a plan describe a motion the quasi-static model allows, ending at the goal?

Per state: the box does not penetrate floor or step (beyond tol) and stays in the workspace; the finger
sphere does not penetrate them; the finger touches the box (|gap| ≤ tol) at its recorded body-frame contact;
every contact the mode label names as touching is touching (and within its features); and some forces
hold the box quasi-statically in that mode — environment forces in their friction cones (on the cone,
opposing the slip, where sliding), the finger force in its cone and within the actuator limit, gravity
balanced — decided by an LP (HiGHS) with no margin. At a relocation state the finger is not used: the
environment alone must hold the box, all its contacts sticking. Between consecutive states the box and
(except on arrival at a relocation) the finger move at most `max_step`. The last box position lies within
the task's goal threshold.
"""

from __future__ import annotations

import numpy as np
import scipy.optimize

from boxstep_brax.plan import Plan
from planners import geometry as geo
from planners.modes import SEP, SLIDE_POS, STICK, parse_mode_label


def _holdable(pose, contacts: geo.Contacts, states, finger_point, finger_normal, task) -> bool:
  """LP feasibility of quasi-static balance (no margins)."""
  touching = [i for i, s in enumerate(states) if s != SEP]
  r_env = contacts.offsets(pose)
  cols, A_eq_extra, A_ub, b_ub = [], [], [], []
  n_var = 2 * len(touching) + (2 if finger_point is not None else 0)
  bounds = []
  for k, i in enumerate(touching):
    n = contacts.normals[i]
    t = geo.tangent_of(n)[0]
    cols += [geo.point_velocity_rows(r_env[i], n)[0], geo.point_velocity_rows(r_env[i], t)[0]]
    bounds += [(0, None), (None, None)]
    j = 2 * k
    row = np.zeros(n_var)
    if states[i] == STICK:
      for sign in (1.0, -1.0):
        row = np.zeros(n_var); row[j + 1] = sign; row[j] = -task.floor_friction
        A_ub.append(row); b_ub.append(0.0)
    else:
      row[j + 1] = 1.0
      row[j] = task.floor_friction if states[i] == SLIDE_POS else -task.floor_friction
      A_eq_extra.append(row)
  if finger_point is not None:
    j = 2 * len(touching)
    t = geo.tangent_of(finger_normal)[0]
    r = finger_point - pose[:2]
    cols += [geo.point_velocity_rows(r, finger_normal)[0], geo.point_velocity_rows(r, t)[0]]
    bounds += [(0, None), (None, None)]
    for sign in (1.0, -1.0):
      row = np.zeros(n_var); row[j + 1] = sign; row[j] = -task.finger_friction
      A_ub.append(row); b_ub.append(0.0)
    for axis in range(2):
      for sign in (1.0, -1.0):
        row = np.zeros(n_var); row[j] = sign * finger_normal[axis]; row[j + 1] = sign * t[axis]
        A_ub.append(row); b_ub.append(task.force_limit)
  if n_var == 0:
    return False
  balance = np.array(cols).T  # (3, n_var)
  A_eq = np.vstack([balance] + A_eq_extra)
  b_eq = np.concatenate([[0.0, task.box_mass * task.gravity, 0.0], np.zeros(len(A_eq_extra))])
  res = scipy.optimize.linprog(np.zeros(n_var), A_ub=np.array(A_ub) if A_ub else None,
                               b_ub=np.array(b_ub) if b_ub else None, A_eq=A_eq, b_eq=b_eq, bounds=bounds,
                               method="highs")
  return res.status == 0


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
    contact = geo.finger_contact_from_point(plan.contact_body[k], a) if np.all(
        np.abs(np.abs(plan.contact_body[k]).max() - a) <= tol) else None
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
      if any(s != STICK for s in labels) or not _holdable(pose, contacts, labels, None, None, task):
        problems.append(f"{where}: relocation where the environment alone does not hold the box")
    elif finger_point is not None:
      normal = contact.normal_world(pose)
      if not _holdable(pose, contacts, labels, finger_point, normal, task):
        problems.append(f"{where}: no quasi-static forces hold the box in mode '{plan.mode[k]}'")
    if k > 0:
      step = float(geo.motion_length(plan.box[k - 1], pose, a))
      if step > max_step:
        problems.append(f"{where}: the box jumps {step:.4f} m from the previous state")
      finger_step = float(np.linalg.norm(plan.finger[k, :2] - plan.finger[k - 1, :2]))
      if not plan.relocation[k] and finger_step > max_step + tol:
        problems.append(f"{where}: the finger jumps {finger_step:.4f} m without a relocation")
  goal_error = float(np.linalg.norm(plan.box[-1, :2] - np.asarray(task.goal_pose[:2])))
  if goal_error > task.goal_threshold:
    problems.append(f"last state: the box ends {goal_error:.4f} m from the goal "
                    f"(threshold {task.goal_threshold})")
  return problems
