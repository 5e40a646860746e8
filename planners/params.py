"""The planner's parameters (recorded in the plan file's header)."""

from __future__ import annotations

import dataclasses
from typing import Any

from boxstep_brax.errors import BoxstepError
from planners.mechanics import MechanicsConfig


@dataclasses.dataclass(frozen=True)
class PlannerParams:
  max_samples: int = 2000          # RRT iterations (goal-biased or uniform samples)
  goal_bias: float = 0.5           # probability of extending toward the goal
  eps_trans: float = 0.3           # steering clip on translation (m) and the longest edge (path length)
  eps_angle: float = 0.8           # steering clip on rotation (rad)
  step_length: float = 0.04        # forward-integration step (path length: metres + box_half × radians)
  max_modes: int = 2               # modes tried per extension (best projected progress first)
  relocation_tries: int = 10       # random finger contacts tried when the current one fails
  contact_tol: float = 1e-3        # a feature pair within this distance touches; deeper is penetration
  goal_tolerance_frac: float = 0.5 # a node counts as at the goal within this fraction of the task's threshold
  nominal_speed: float = 0.25      # box path speed (m/s) that sets the output's time stamps
  friction_margin: float = 0.05
  force_margin: float = 0.05
  force_reg: float = 1e-4
  inertia_gain: float = 0.0

  def __post_init__(self):
    def need(ok, name, why):
      if not ok:
        raise BoxstepError(f"planner parameter {name}={getattr(self, name)!r} is invalid: {why}")

    need(isinstance(self.max_samples, int) and self.max_samples >= 1, "max_samples", "must be an integer >= 1")
    need(0.0 <= self.goal_bias <= 1.0, "goal_bias", "must lie in [0, 1]")
    for name in ("eps_trans", "eps_angle", "step_length", "contact_tol", "nominal_speed"):
      need(getattr(self, name) > 0, name, "must be > 0")
    need(isinstance(self.max_modes, int) and self.max_modes >= 1, "max_modes", "must be an integer >= 1")
    need(isinstance(self.relocation_tries, int) and self.relocation_tries >= 0, "relocation_tries",
         "must be an integer >= 0")
    need(0 < self.goal_tolerance_frac <= 1, "goal_tolerance_frac", "must lie in (0, 1]")
    for name in ("friction_margin", "force_margin"):
      need(0 <= getattr(self, name) < 1, name, "must lie in [0, 1)")

  def mechanics(self) -> MechanicsConfig:
    return MechanicsConfig(friction_margin=self.friction_margin, force_margin=self.force_margin,
                           force_reg=self.force_reg, inertia_gain=self.inertia_gain)

  def to_dict(self) -> dict[str, Any]:
    return dataclasses.asdict(self)
