"""The planar CMGMP planner (contact-mode guided motion planning) for the box-over-a-step task.

Modules, one concept each: `geometry` (contacts, penetration, screw motions), `modes` (exact contact-mode
enumeration and mode labels), `mechanics` (the quasi-dynamic QP), `rrt` (the search: steering, extension,
forward integration, finger relocation), `postprocess` (resampling at the control rate), `check` (the plan
checker), `draw` (the PNG), `cmgmp` (the entry point), `cli` (`boxstep plan`).

    from planners.cmgmp import plan_motion
    from planners.check import check_plan
    outcome = plan_motion(DEFAULT_TASK, PlannerParams(), seed=0)
    assert outcome.found and check_plan(outcome.plan) == []
    outcome = default_plan()  # what `boxstep plan` writes: seeds 0-3, the fewest relocations kept
"""

import importlib

# Imported on first use: `boxstep --help` locates `planners.cli`, which imports this package, and should
# not pay for SciPy and the QP solver.
_EXPORTS = {"check_plan": "planners.check", "plan_motion": "planners.cmgmp", "default_plan": "planners.cmgmp",
            "plan_fewest_relocations": "planners.cmgmp",
            "PlanningOutcome": "planners.cmgmp", "PlannerParams": "planners.params"}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
  if name in _EXPORTS:
    return getattr(importlib.import_module(_EXPORTS[name]), name)
  raise AttributeError(f"module 'planners' has no attribute {name!r}")
