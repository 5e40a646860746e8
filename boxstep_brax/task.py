"""The one task spec: every size, mass, friction and limit of the box-over-a-step task.

The planner, the simulator and the evaluation all read a `TaskSpec`; geometry is never written twice.

Conventions (world frame W): x to the right, z up, the motion confined to the x-z plane. Angles are
rotations about the world +y axis (MuJoCo's hinge axis "0 1 0"): seen with x to the right and z up, a
positive angle turns a body *clockwise*, so tipping the box's top toward the step (+x) is θ > 0. A pose is
(x, z, θ) of the body's centre.

Why these numbers (the paper gives none). The box is a 0.5 m cube of 1 kg: section 5.1 samples finger
contacts at heights z_o ± 0.2 on a side face and x_o ± 0.2 on the top face, which needs a half side a little
over 0.2. The step riser stands 1.0 m in front of the box and is 0.2 m tall (40 % of the side): too tall to
slide up onto, so the box has to be pushed against the step edge and pivoted about it (which needs the
finger to push above the edge, at the upper part of the face, with about m·g of force), and low enough
that one finger can do that. The goal lies 2.5 m from the start on top of the step, so a box left at the
start is off by 2.5 (the paper's unguided error, 2.53, is of that size). Friction is 0.5 between the box
and the world and 1.0 at the finger, so that pivoting and pushing from above hold without slip while the
box slides when pushed low. (A finger friction of 0.3 also plans and pivots, and guided policies relocated their
finger far more often there, in 2 of 3 CPU seeds: results/cpu-2026-12-16-friction-cosine; not the default yet.)
The finger is a 5 cm sphere of 0.2 kg whose weight the arm compensates (gravcomp), with a force limit of 25 N
(about 2.5 m·g of the box) and a small torque limit with hinge armature and damping (an unlimited torque spins
the sphere up and the gradients go NaN). A 0.5 kg finger was tried: MJX and converged MuJoCo C then part ways by
~1e-1 within 0.6 s of a pivot about the step edge (0.2 kg: < 1e-3). The simulator steps at 10 ms; the policy
acts every second step (50 Hz).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from boxstep_brax.errors import TaskSpecError

Pose = tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class TaskSpec:
  # The box (a cube; only its x-z section matters).
  box_half: float = 0.25
  box_mass: float = 1.0
  # The finger: an actuated sphere.
  finger_radius: float = 0.05
  finger_mass: float = 0.2
  finger_hinge_armature: float = 1e-3
  finger_hinge_damping: float = 1e-2
  # The step fixture: its riser stands at x = step_x; it spans [step_x, step_x + step_length].
  step_x: float = 1.0
  step_height: float = 0.2
  step_length: float = 3.0
  # Coulomb friction of the box against floor and step, and of the finger against anything.
  floor_friction: float = 0.5
  finger_friction: float = 1.0
  gravity: float = 9.81
  # Start and goal box poses (x, z, θ). The goal's θ is free: only its position counts (paper, 5.1).
  start_pose: Pose = (0.0, 0.25, 0.0)
  goal_pose: Pose = (2.5, 0.45, 0.0)
  goal_threshold: float = 0.05
  # Where the finger starts: at the start box's pushing face, this high above the box centre.
  finger_start_height: float = 0.1
  # Section 5.1: admissible finger contacts lie within ±contact_span of the face centre.
  contact_span: float = 0.2
  max_contact_gap: float = 0.1
  # Time: simulator step and the number of simulator steps per control step.
  timestep: float = 0.01
  control_substeps: int = 2
  # Actuator limits: the policy's action in [-1, 1]^3 scales to these.
  force_limit: float = 25.0
  torque_limit: float = 0.02
  # Workspace bounds (x_min, x_max, z_max) that plans and samples must stay within.
  workspace: tuple[float, float, float] = (-1.0, 4.5, 2.0)

  def __post_init__(self):
    # JSON round trips give lists; keep tuples so the spec stays hashable.
    for name in ("start_pose", "goal_pose", "workspace"):
      object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))
    _validate(self)

  @property
  def control_dt(self) -> float:
    return self.timestep * self.control_substeps

  @property
  def step_end(self) -> float:
    return self.step_x + self.step_length

  @property
  def start_finger(self) -> Pose:
    """Finger pose touching the start box's face away from the step."""
    x, z, _ = self.start_pose
    return (x - self.box_half - self.finger_radius, z + self.finger_start_height, 0.0)

  def to_dict(self) -> dict[str, Any]:
    return dataclasses.asdict(self)

  def to_json(self) -> str:
    return json.dumps(self.to_dict(), sort_keys=True)

  def differences(self, other: "TaskSpec") -> dict[str, list]:
    """{field: [this spec's value, the other's]} for each field in which the two specs differ."""
    mine, theirs = self.to_dict(), other.to_dict()
    return {k: [v, theirs[k]] for k, v in mine.items() if theirs[k] != v}

  @classmethod
  def from_dict(cls, d: dict[str, Any]) -> "TaskSpec":
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
      raise TaskSpecError(f"task spec: unknown field(s) {', '.join(unknown)}")
    return cls(**d)


def load_task_file(path: str | Path | None, flag: str = "--task") -> TaskSpec:
  """The task spec in a JSON file (as `boxstep info --json` prints it), or the built-in task for None."""
  if path is None:
    return DEFAULT_TASK
  try:
    data = json.loads(Path(path).read_text())
  except OSError as e:
    raise TaskSpecError(f"{flag} {path}: cannot read ({e.strerror})") from None
  except json.JSONDecodeError as e:
    raise TaskSpecError(f"{flag} {path}: not valid JSON ({e})") from None
  if not isinstance(data, dict):
    raise TaskSpecError(f"{flag} {path}: must hold a JSON object")
  try:
    return TaskSpec.from_dict(data)
  except (TypeError, TaskSpecError) as e:
    raise TaskSpecError(f"{flag} {path}: {e}") from None


def _validate(t: TaskSpec) -> None:
  def need(cond: bool, field: str, why: str):
    if not cond:
      raise TaskSpecError(f"task spec: {field}={getattr(t, field)!r} is invalid: {why}")

  for name in ("box_half", "box_mass", "finger_radius", "finger_mass", "step_height",
               "step_length", "timestep", "force_limit", "torque_limit", "gravity",
               "contact_span", "max_contact_gap", "goal_threshold"):
    v = getattr(t, name)
    need(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, name, "must be a finite number > 0")
  for name in ("floor_friction", "finger_friction", "finger_hinge_armature", "finger_hinge_damping"):
    v = getattr(t, name)
    need(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0, name, "must be a finite number >= 0")
  need(isinstance(t.control_substeps, int) and t.control_substeps >= 1, "control_substeps",
       "must be an integer >= 1")
  need(t.finger_radius < t.box_half, "finger_radius", f"must be smaller than box_half={t.box_half}")
  need(t.step_height < 2 * t.box_half, "step_height",
       f"must be lower than the box side {2 * t.box_half} (one finger cannot lift it higher)")
  need(t.contact_span < t.box_half, "contact_span", f"must be smaller than box_half={t.box_half}")
  need(all(math.isfinite(v) for v in t.start_pose + t.goal_pose + t.workspace), "start_pose",
       "poses and workspace must be finite")
  x_min, x_max, z_max = t.workspace
  need(x_min < x_max and z_max > 0, "workspace", "needs x_min < x_max and z_max > 0")

  sx, sz, _ = t.start_pose
  need(x_min + t.box_half <= sx <= x_max - t.box_half, "start_pose", "x must lie inside the workspace")
  need(sx + t.box_half <= t.step_x, "start_pose",
       f"the start box must stand on the floor before the step (x + box_half <= step_x={t.step_x})")
  need(abs(sz - t.box_half) < 1e-6, "start_pose", f"z must be box_half={t.box_half} (resting on the floor)")
  need(sx - t.box_half - 2 * t.finger_radius >= x_min, "start_pose",
       "leaves no room in the workspace for the finger behind the box")

  gx, gz, _ = t.goal_pose
  need(x_min + t.box_half <= gx <= x_max - t.box_half, "goal_pose", "x must lie inside the workspace")
  on_step = t.step_x + t.box_half <= gx <= t.step_end - t.box_half
  need(on_step, "goal_pose",
       f"the goal box must stand wholly on the step top (x in [{t.step_x + t.box_half}, "
       f"{t.step_end - t.box_half}])")
  need(gz >= t.step_height + t.box_half - 1e-6, "goal_pose",
       f"z={gz} puts the box inside the step (needs >= {t.step_height + t.box_half})")
  need(gz + t.box_half <= z_max, "goal_pose", "z must lie inside the workspace")


DEFAULT_TASK = TaskSpec()
