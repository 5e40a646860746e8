"""The plan type shared by the planner, the env, the trainer and the evaluation, and its file format.

A plan file is an `.npz` (no pickles) holding the arrays below plus `header`, a JSON string with the
schema version, the task spec it was planned for, the planner's parameters and the seed.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from boxstep_brax.errors import PlanFileError
from boxstep_brax.paths import write_atomic
from boxstep_brax.task import TaskSpec

SCHEMA_VERSION = 1
_ARRAYS = ("t", "box", "finger", "contact_body", "mode", "relocation")


@dataclasses.dataclass(frozen=True, eq=False)
class Plan:
  """A box motion with one finger, sampled at the control rate.

  t:            (N,) time stamps in seconds, strictly increasing.
  box:          (N, 3) box poses (x_o, z_o, θ_o).
  finger:       (N, 3) finger poses in the world frame (x_m, z_m, θ_m).
  contact_body: (N, 2) the finger's contact point on the box, in the box frame.
  mode:         (N,) the environment contact mode at each state, as a label.
  relocation:   (N,) True where the finger jumped to a new contact on arriving at this state.
  """

  t: np.ndarray
  box: np.ndarray
  finger: np.ndarray
  contact_body: np.ndarray
  mode: np.ndarray
  relocation: np.ndarray
  task: TaskSpec
  planner: dict[str, Any] = dataclasses.field(default_factory=dict)
  seed: int = 0

  def __post_init__(self):
    _validate_arrays({k: getattr(self, k) for k in _ARRAYS}, where="plan")

  def __len__(self) -> int:
    return int(self.t.shape[0])

  def header(self) -> dict[str, Any]:
    return {"schema_version": SCHEMA_VERSION, "task": self.task.to_dict(), "planner": self.planner,
            "seed": int(self.seed)}

  def equals(self, other: "Plan") -> bool:
    return self.header() == other.header() and all(
        np.array_equal(getattr(self, k), getattr(other, k)) for k in _ARRAYS)


def _validate_arrays(a: dict[str, np.ndarray], where: str) -> None:
  def bad(msg):
    raise PlanFileError(f"{where}: {msg}")

  n = np.shape(a["t"])[0] if np.ndim(a["t"]) == 1 else None
  if n is None:
    bad(f"'t' must be 1-D, got shape {np.shape(a['t'])}")
  if n < 2:
    bad(f"a plan needs at least 2 states, got {n}")
  shapes = {"box": (n, 3), "finger": (n, 3), "contact_body": (n, 2), "mode": (n,), "relocation": (n,)}
  for k, shape in shapes.items():
    if np.shape(a[k]) != shape:
      bad(f"'{k}' has shape {np.shape(a[k])}, expected {shape}")
  for k in ("t", "box", "finger", "contact_body"):
    if not np.issubdtype(np.asarray(a[k]).dtype, np.floating):
      bad(f"'{k}' must hold floats, got {np.asarray(a[k]).dtype}")
    if not np.all(np.isfinite(a[k])):
      bad(f"'{k}' holds non-finite values (NaN or inf)")
  if np.asarray(a["relocation"]).dtype != np.bool_:
    bad(f"'relocation' must be boolean, got {np.asarray(a['relocation']).dtype}")
  if np.asarray(a["mode"]).dtype.kind != "U":
    bad(f"'mode' must hold strings, got {np.asarray(a['mode']).dtype}")
  if not np.all(np.diff(a["t"]) > 0):
    bad("time stamps 't' must be strictly increasing")


def save_plan(plan: Plan, path: str | os.PathLike) -> Path:
  """Writes the plan atomically (a reader never sees a half-written file)."""
  path = Path(path)
  if path.suffix != ".npz":
    raise PlanFileError(f"{path}: a plan file must end in .npz")
  arrays = {k: np.asarray(getattr(plan, k)) for k in _ARRAYS}
  arrays["header"] = np.array(json.dumps(plan.header(), sort_keys=True))
  buffer = io.BytesIO()
  np.savez(buffer, **arrays)
  write_atomic(path, buffer.getvalue())
  return path


def load_plan(path: str | os.PathLike) -> Plan:
  """Reads and validates a plan file; any problem raises PlanFileError naming the file."""
  path = Path(path)
  where = str(path)
  if path.is_dir():
    raise PlanFileError(f"{where}: is a directory, not a plan file")
  if not path.is_file():
    raise PlanFileError(f"{where}: no such plan file")
  try:
    # np.load reads what is not a zip archive as an .npy array or else a pickle, and its errors then name those.
    with path.open("rb") as f:
      if f.read(4) != b"PK\x03\x04":
        raise PlanFileError(f"{where}: not a plan file (not an .npz archive)")
    z = np.load(path, allow_pickle=False)
    with z:
      missing = [k for k in _ARRAYS + ("header",) if k not in z.files]
      if missing:
        raise PlanFileError(f"{where}: not a plan file (missing {', '.join(missing)})")
      arrays = {k: z[k] for k in _ARRAYS}
      header_text = str(z["header"])
  except PlanFileError:
    raise
  except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError, NotImplementedError) as e:
    raise PlanFileError(f"{where}: not a readable plan file ({type(e).__name__}: {e})") from None
  try:
    header = json.loads(header_text)
  except json.JSONDecodeError as e:
    raise PlanFileError(f"{where}: header is not valid JSON ({e})") from None
  if not isinstance(header, dict):
    raise PlanFileError(f"{where}: header must be a JSON object")
  version = header.get("schema_version")
  if version != SCHEMA_VERSION:
    raise PlanFileError(f"{where}: schema version {version!r} is not supported (expected {SCHEMA_VERSION})")
  try:
    task = TaskSpec.from_dict(header["task"])
  except (KeyError, TypeError, ValueError) as e:
    raise PlanFileError(f"{where}: header holds no valid task spec ({e})") from None
  _validate_arrays(arrays, where)
  seed = header.get("seed", 0)
  planner = header.get("planner", {})
  if not isinstance(seed, int) or not isinstance(planner, dict):
    raise PlanFileError(f"{where}: header 'seed' must be an integer and 'planner' an object")
  return Plan(**arrays, task=task, planner=planner, seed=seed)


# What the commands that take `--task JSON` add to the refusal when they were given none.
PASS_TASK_HINT = "; pass the task spec it was planned for with --task JSON"


def check_plan_task(plan: Plan, task: TaskSpec, where: str = "plan", hint: str = "") -> None:
  """Refuses a plan made for another task spec; `hint` (e.g. which flag names the task) ends the message."""
  if plan.task != task:
    diff = ", ".join(task.differences(plan.task))
    raise PlanFileError(f"{where}: planned for another task spec (differs in {diff}){hint}")
