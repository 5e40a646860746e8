"""The planner's entry point: `plan_motion(task, params, seed)` runs the search and builds the plan."""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

from boxstep_brax.plan import Plan
from boxstep_brax.task import DEFAULT_TASK, TaskSpec
from planners.params import PlannerParams
from planners.postprocess import path_to_plan
from planners.rrt import Planner, SearchResult


@dataclasses.dataclass(frozen=True)
class PlanningOutcome:
  task: TaskSpec
  plan: Plan | None           # None when no node reached the goal within the sample budget
  search: SearchResult
  seconds: float              # wall time of the search and post-processing

  @property
  def found(self) -> bool:
    return self.plan is not None

  def best_distance(self) -> float:
    """How close (position) the best node got to the goal."""
    return self.search.best_distance(self.task)

  def best_pose(self) -> np.ndarray:
    return self.search.nodes[self.search.best_node].pose


def plan_motion(task: TaskSpec = DEFAULT_TASK, params: PlannerParams = PlannerParams(), seed: int = 0,
                progress: Callable[[int, float], None] | None = None) -> PlanningOutcome:
  """CMGMP from the task's start pose to its goal position; deterministic for a given seed.

  `progress(samples_done, best_goal_distance)` is called after every sample.
  """
  start = time.perf_counter()
  search = Planner(task, params, seed).search(progress)
  plan = path_to_plan(search.path(), task, params, seed) if search.goal_node is not None else None
  return PlanningOutcome(task=task, plan=plan, search=search, seconds=time.perf_counter() - start)
