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


DEFAULT_TRIES = 4
"""Seeds 0-3: what `boxstep plan` and `boxstep reproduce` search by default (~0.6 s a search here)."""


@dataclasses.dataclass(frozen=True)
class PlanTry:
  seed: int
  found: bool
  relocations: int | None  # None when no plan was found
  duration_s: float | None
  seconds: float


def plan_fewest_relocations(task: TaskSpec = DEFAULT_TASK, params: PlannerParams = PlannerParams(),
                            seeds=(0,), progress: Callable[[int, int, float], None] | None = None):
  """CMGMP once per seed; the outcome whose plan has the fewest finger relocations (the earliest seed among
  equals), and what each try found. The outcome has no plan only if no seed found one.

  Why fewest relocations: a relocation is the plan's one step that no dynamics can follow (the finger jumps
  to a new contact), so it is what a tracking controller and a plan-guided learner find hardest. On the
  default task most seeds plan a pivot and one relocation (top of the box to its left face); some plan a
  second relocation with an on-top friction push between them. (The guided learner has so far learnt the
  relocation on neither kind of plan: results/cpu-2026-12-15.)

  `progress(seed, samples_done, best_goal_distance)` is called after every sample of every try.
  """
  seeds = [int(s) for s in seeds]
  if not seeds:
    raise ValueError("plan_fewest_relocations: no seeds")
  best, fewest, tries = None, None, []
  for seed in seeds:
    report = None if progress is None else (lambda done, dist, seed=seed: progress(seed, done, dist))
    outcome = plan_motion(task, params, seed, report)
    plan = outcome.plan
    count = None if plan is None else int(plan.relocation.sum())
    tries.append(PlanTry(seed=seed, found=outcome.found, relocations=count,
                         duration_s=None if plan is None else float(plan.t[-1]), seconds=outcome.seconds))
    if best is None or (count is not None and (fewest is None or count < fewest)):
      best, fewest = outcome, count
  return best, tries


def default_plan(task: TaskSpec = DEFAULT_TASK, params: PlannerParams = PlannerParams()) -> PlanningOutcome:
  """The outcome `boxstep plan` gives without options: the fewest relocations over seeds 0 to DEFAULT_TRIES-1."""
  return plan_fewest_relocations(task, params, range(DEFAULT_TRIES))[0]
