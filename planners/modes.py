"""Contact modes of the environment contacts, enumerated exactly, and their text labels.

Each environment contact is, for a box twist v:
  sep     separating:      n·J v > 0, no force;
  stick   sticking:        n·J v = 0 and t·J v = 0;
  slide+  sliding along +t: n·J v = 0 and t·J v > 0 (the box point moves along +t past the environment);
  slide-  sliding along −t: n·J v = 0 and t·J v < 0.
A mode (one label per contact) is feasible if some twist satisfies all of them, the strict inequalities
strictly. Enumeration is exact: every labelling is decided by an LP (SciPy's HiGHS) that maximises a slack
s ≤ 1 on the strict rows (twist bounded to the unit box); the mode exists iff s* > tol. Labellings are grown
one contact at a time and a labelling that is infeasible is not extended (adding a contact only adds
constraints). All labellings of one level are decided by one LP: the blocks are independent, so
maximising the sum of their slacks maximises each.

Mode label format (the plan file's `mode` strings): space-separated tokens `<contact>:<state>`, sorted by
contact name, where <contact> is `<box corner>@<surface>` (box corner c0..c3 on floor, riser, top, back,
floor2) or `<step edge>@<box face>` (edge or back_edge on face f0..f3), and <state> is sep, stick, slide+
or slide-; a box touching nothing is `free`. Example: `c0@floor:slide+ c1@floor:slide+`.
"""

from __future__ import annotations

import numpy as np
import scipy.optimize
import scipy.sparse

SEP, STICK, SLIDE_POS, SLIDE_NEG = "sep", "stick", "slide+", "slide-"
STATES = (SEP, STICK, SLIDE_POS, SLIDE_NEG)
FREE = "free"

Mode = tuple[str, ...]


def _rows_of(labelling: Mode, normal: np.ndarray, tangent: np.ndarray):
  """(equality rows, strict rows) on v for one labelling; strict rows mean row·v ≥ s."""
  eq, strict = [], []
  for state, n, t in zip(labelling, normal, tangent):
    if state == SEP:
      strict.append(n)
    else:
      eq.append(n)
      if state == STICK:
        eq.append(t)
      elif state == SLIDE_POS:
        strict.append(t)
      else:
        strict.append(-t)
  return eq, strict


def _feasible(labellings: list[Mode], normal: np.ndarray, tangent: np.ndarray, tol: float) -> np.ndarray:
  """Which labellings admit a twist (one batched LP over blocks (v_j, s_j))."""
  eq_r, eq_c, eq_v, ub_r, ub_c, ub_v = [], [], [], [], [], []
  n_eq = n_ub = 0
  for j, lab in enumerate(labellings):
    base = 4 * j
    eq, strict = _rows_of(lab, normal, tangent)
    for row in eq:
      eq_r += [n_eq] * 3; eq_c += [base, base + 1, base + 2]; eq_v += list(row); n_eq += 1
    for row in strict:  # −row·v + s ≤ 0
      ub_r += [n_ub] * 4; ub_c += [base, base + 1, base + 2, base + 3]; ub_v += list(-row) + [1.0]
      n_ub += 1
  n_var = 4 * len(labellings)
  cost = np.zeros(n_var)
  cost[3::4] = -1.0
  bounds = np.tile([[-1.0, 1.0]] * 3 + [[0.0, 1.0]], (len(labellings), 1))
  kwargs = {}
  if n_eq:
    kwargs.update(A_eq=scipy.sparse.csr_matrix((eq_v, (eq_r, eq_c)), shape=(n_eq, n_var)), b_eq=np.zeros(n_eq))
  if n_ub:
    kwargs.update(A_ub=scipy.sparse.csr_matrix((ub_v, (ub_r, ub_c)), shape=(n_ub, n_var)),
                  b_ub=np.zeros(n_ub))
  res = scipy.optimize.linprog(cost, bounds=bounds, method="highs", **kwargs)
  if res.status != 0:  # v = 0, s = 0 is always feasible: anything else is a solver failure
    raise RuntimeError(f"mode enumeration LP failed: {res.message}")
  return res.x[3::4] > tol


def enumerate_modes(normal_rows: np.ndarray, tangent_rows: np.ndarray, tol: float = 1e-7) -> list[Mode]:
  """All feasible modes of contacts with the given velocity rows (K, 3) each; [()] for no contact."""
  normal_rows = np.asarray(normal_rows, dtype=float).reshape(-1, 3)
  tangent_rows = np.asarray(tangent_rows, dtype=float).reshape(-1, 3)
  key = (np.round(normal_rows, 10).tobytes(), np.round(tangent_rows, 10).tobytes(), len(normal_rows), tol)
  return list(_enumerate_cached(key, normal_rows.copy(), tangent_rows.copy(), tol))


_CACHE: dict = {}


def _enumerate_cached(key, normal_rows, tangent_rows, tol) -> tuple[Mode, ...]:
  # Poses that differ only by a translation (the box sliding on the floor) have identical rows: the
  # enumeration is done once for them.
  if key in _CACHE:
    return _CACHE[key]
  modes: list[Mode] = [()]
  for i in range(len(normal_rows)):
    candidates = [m + (s,) for m in modes for s in STATES]
    ok = _feasible(candidates, normal_rows[: i + 1], tangent_rows[: i + 1], tol)
    modes = [m for m, good in zip(candidates, ok) if good]
  if len(_CACHE) > 20000:
    _CACHE.clear()
  _CACHE[key] = tuple(modes)
  return _CACHE[key]


def contacting(mode: Mode) -> tuple[bool, ...]:
  """The contacting/separating pattern of a mode."""
  return tuple(s != SEP for s in mode)


def all_sticking(mode: Mode) -> bool:
  return all(s in (SEP, STICK) for s in mode)


def mode_label(names, mode: Mode) -> str:
  """The text label of a mode (see the module docstring for the format)."""
  if not names:
    return FREE
  return " ".join(f"{n}:{s}" for n, s in sorted(zip(names, mode)))


def parse_mode_label(label: str) -> dict[str, str]:
  """Contact name -> state of a mode label; raises ValueError on a malformed label."""
  label = str(label).strip()
  if label == FREE:
    return {}
  out = {}
  for token in label.split():
    name, sep, state = token.rpartition(":")
    if not sep or not name or "@" not in name or state not in STATES or name in out:
      raise ValueError(f"malformed mode token {token!r}")
    out[name] = state
  if not out:
    raise ValueError("empty mode label")
  return out
