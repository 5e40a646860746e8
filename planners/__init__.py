"""The planar CMGMP planner (contact-mode guided motion planning) for the box-over-a-step task.

Modules, one concept each: `geometry` (contacts, penetration, screw motions), `modes` (exact contact-mode
enumeration and mode labels), `mechanics` (the quasi-dynamic QP), `rrt` (the search: steering, extension,
forward integration, finger relocation), `postprocess` (resampling at the control rate), `check` (the plan
checker), `draw` (the PNG), `cmgmp` (the entry point), `cli` (`boxstep plan`).
"""

from planners.check import check_plan
from planners.cmgmp import PlanningOutcome, plan_motion
from planners.params import PlannerParams

__all__ = ["check_plan", "plan_motion", "PlanningOutcome", "PlannerParams"]
