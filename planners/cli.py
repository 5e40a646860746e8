"""`boxstep plan`: plan the box motion with CMGMP (plan file + PNG), or check an existing plan file.

Exit status: 0 success; 1 no plan found within the sample budget, or a checked plan has problems;
2 bad input (one line on stderr, nothing written).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from boxstep_brax.errors import BoxstepError
from boxstep_brax.paths import check_output_file

DEFAULT_OUT = "plans/box_step.npz"


def add_arguments(p: argparse.ArgumentParser) -> None:
  from planners.cmgmp import DEFAULT_TRIES
  from planners.params import PlannerParams

  p.add_argument("--seed", type=int, default=0, help="random seed of the first search (default 0)")
  p.add_argument("--tries", type=int, default=DEFAULT_TRIES,
                 help=f"searches with seeds SEED, SEED+1, ...; keeps the plan with the fewest finger "
                 f"relocations, the earliest seed among equals (default {DEFAULT_TRIES})")
  p.add_argument("--out", default=DEFAULT_OUT, help=f"plan file to write (default {DEFAULT_OUT}); "
                 "the picture goes next to it with the suffix .png")
  p.add_argument("--max-samples", type=int, default=PlannerParams.max_samples,
                 help=f"RRT sample budget (default {PlannerParams.max_samples})")
  p.add_argument("--task", metavar="JSON", help="task spec as a JSON file (default: the built-in task)")
  p.add_argument("--force", action="store_true", help="overwrite existing output files")
  p.add_argument("--check", metavar="FILE", help="only check an existing plan file and report problems")
  p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _writable_target(path: Path, force: bool) -> None:
  """Refuses an output path that exists (without --force) or cannot be written, before any work."""
  check_output_file(path, "--out", overwrite=force)


def _check_file(path: str) -> int:
  from boxstep_brax.plan import load_plan
  from planners.check import check_plan

  plan = load_plan(path)
  problems = check_plan(plan)
  if not problems:
    print(f"{path}: ok ({len(plan)} states, {plan.t[-1]:.2f} s, {int(plan.relocation.sum())} relocations)")
    return 0
  print(f"{path}: {len(problems)} problem(s)")
  for line in problems[:20]:
    print(f"  {line}")
  if len(problems) > 20:
    print(f"  ... and {len(problems) - 20} more")
  return 1


def run(args) -> int:
  if args.check:
    return _check_file(args.check)

  from boxstep_brax.task import load_task_file
  from planners.params import PlannerParams
  from planners.rrt import check_task_plannable

  if args.seed < 0:
    raise BoxstepError(f"--seed must be a non-negative integer, got {args.seed}")
  if args.tries < 1:
    raise BoxstepError(f"--tries must be at least 1, got {args.tries}")
  if args.max_samples < 1:
    raise BoxstepError(f"--max-samples must be at least 1, got {args.max_samples}")
  out = Path(args.out)
  if out.suffix != ".npz":
    raise BoxstepError(f"--out {out}: a plan file must end in .npz")
  picture = out.with_suffix(".png")
  _writable_target(out, args.force)
  _writable_target(picture, args.force)
  task = load_task_file(args.task)
  check_task_plannable(task)
  params = PlannerParams(max_samples=args.max_samples)

  from tqdm import tqdm

  from boxstep_brax.plan import save_plan
  from planners.check import check_plan
  from planners.cmgmp import plan_fewest_relocations
  from planners.draw import draw_plan

  seeds = list(range(args.seed, args.seed + args.tries))
  bar = tqdm(total=params.max_samples * len(seeds), desc="CMGMP", unit="sample", file=sys.stderr,
             disable=args.no_progress, leave=False)

  def progress(seed: int, done: int, best: float) -> None:
    bar.update((seed - args.seed) * params.max_samples + done - bar.n)
    bar.set_postfix_str(f"seed {seed}: best {best:.3f} m from goal", refresh=False)

  try:
    outcome, tries = plan_fewest_relocations(task, params, seeds, progress)
  finally:
    bar.close()
  for t in tries:
    found = f"{t.relocations} relocation(s), {t.duration_s:.2f} s" if t.found else "no plan"
    print(f"  seed {t.seed}: {found} ({t.seconds:.2f} s of search)")
  search = outcome.search
  if not outcome.found:
    pose = outcome.best_pose()
    print(f"boxstep plan: no plan found within {params.max_samples} samples (seeds {seeds[0]}-{seeds[-1]}); "
          f"the best node of seed {seeds[0]} got to {outcome.best_distance():.3f} m from the goal (box at "
          f"x={pose[0]:.3f}, z={pose[1]:.3f}, θ={pose[2]:.3f})", file=sys.stderr)
    return 1
  plan = outcome.plan
  problems = check_plan(plan)
  if problems:
    print(f"boxstep plan: the plan fails its check ({len(problems)} problems; first: {problems[0]}); "
          "nothing written", file=sys.stderr)
    return 1
  out.parent.mkdir(parents=True, exist_ok=True)
  save_plan(plan, out)
  draw_plan(plan, picture)
  print(f"plan found in {outcome.seconds:.2f} s ({search.samples} samples, {len(search.nodes)} nodes, seed "
        f"{plan.seed}): {len(plan)} states, {plan.t[-1]:.2f} s at {task.control_dt:g} s steps, "
        f"{int(plan.relocation.sum())} relocations; check passed")
  print(f"plan:    {out}")
  print(f"picture: {picture}")
  return 0
