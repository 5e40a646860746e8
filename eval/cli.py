"""`boxstep eval --run runs/NAME [--checkpoint best|latest|start|EPOCH] [--episodes N] [--seed S]
[--horizon STEPS] [--region G1|G2] [--plan PLAN] [--json OUT [--force]]`: the checkpointed policy rolled out from G1
validation states (or G2 ones), on the run's own task or on another plan's; final box position error."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from boxstep_brax.errors import BoxstepError
from boxstep_brax.paths import check_output_file, write_json_atomic
from eval.evaluate import DEFAULT_EPISODES, DEFAULT_SEED, check_settings
from eval.rollout import DEFAULT_HORIZON


def add_arguments(p: argparse.ArgumentParser) -> None:
  p.add_argument("--run", required=True, help="run directory written by `boxstep train`")
  p.add_argument("--checkpoint", default="best", help="best (by the run's validation; default), latest, start "
                 "(the imitation start of a run with imitation_iterations > 0), or an epoch number")
  p.add_argument("--episodes", type=int, default=DEFAULT_EPISODES,
                 help=f"validation initial states drawn from G1 (default {DEFAULT_EPISODES})")
  p.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"seed of those states (default {DEFAULT_SEED})")
  p.add_argument("--horizon", type=int, default=DEFAULT_HORIZON,
                 help=f"control steps per episode (default {DEFAULT_HORIZON}, i.e. 15 s at 50 Hz)")
  p.add_argument("--region", default="G1", help="where the initial states are drawn: G1, the "
                 "floor before the step (validation, the default), or G2, on the step (either case)")
  p.add_argument("--plan", help="evaluate on another plan file's task and sampling regions than the run's own "
                 "(e.g. one made with `boxstep plan --task`: a policy tried on other frictions or sizes)")
  p.add_argument("--json", metavar="OUT", help="write every number to this JSON file (a new one, unless --force)")
  p.add_argument("--force", action="store_true", help="overwrite an existing --json file")


def check_json_target(path: str | os.PathLike, force: bool = False) -> Path:
  """Refuses a --json path that cannot be written, or that exists (without --force: it may be another
  evaluation, or a run's own file), before the (slow) rollout."""
  return check_output_file(path, "--json", overwrite=force, parent_must_exist=True)


def format_report(r: dict) -> str:
  from train.checkpoints import START_EPOCH
  epoch = ("the imitation start, before epoch 0" if r["checkpoint_epoch"] == START_EPOCH
           else f"epoch {r['checkpoint_epoch']}")
  lines = [
      f"run {r['run']} ({r['mode']}), checkpoint {r['checkpoint']} = {epoch}",
      f"{r['episodes']} episodes from {r.get('region', 'G1')} (seed {r['seed']}), {r['horizon_steps']} control steps "
      f"({r['horizon_s']:g} s) each",
      f"  final box position error to the goal [m]: mean {r['position_error_mean']:.4f}, "
      f"std {r['position_error_std']:.4f}, median {r['position_error_median']:.4f}, "
      f"min {r['position_error_min']:.4f}, max {r['position_error_max']:.4f}",
      f"  success rate (error < {r['success_threshold']:g} m): {100 * r['success_rate']:.1f} %",
      f"  final box angle off the nearest resting orientation [rad]: mean {r['final_theta_off_resting_mean']:.4f}",
  ]
  if "plan" in r:  # evaluated on another plan's task (--plan)
    changes = ", ".join(f"{k} {trained} -> {evaluated}" for k, (trained, evaluated) in r["task_changes"].items())
    lines.insert(2, f"  on the task of {r['plan']}, not the run's: {changes or 'same task'}")
  if "moving_at_end" in r:
    lines.append(f"  boxes still moving at the end (more than {100 * r['settled_travel']:g} cm in the last "
                 f"{r['settle_window_s']:g} s): {r['moving_at_end']}; at the goal and at rest: "
                 f"{100 * r['success_at_rest_rate']:.1f} %")
  if "end_place_counts" in r:
    c = r["end_place_counts"]
    lines.append(f"  boxes ended: {c['floor']} on the floor, {c['short']} on the step short of the goal, "
                 f"{c['goal']} at the goal, {c['past']} past it")
  if "finger_place_counts" in r:
    c = r["finger_place_counts"]
    lines.append(f"  fingers ended: {c['behind']} behind the box, {c['on_top']} on top of it, "
                 f"{c['elsewhere']} elsewhere")
  if r.get("physics_version_changes"):
    lines.append(f"  trained on other versions than this evaluation's ({', '.join(r['physics_version_changes'])}): "
                 "its numbers may differ from those of the run's own validation")
  if r["nonfinite_episodes"]:
    lines.append(f"  {r['nonfinite_episodes']} episodes ended in a non-finite state")
  return "\n".join(lines)


def run(args) -> int:
  from train.checkpoints import find_checkpoint, quiet_orbax
  quiet_orbax()
  check_settings(args.episodes, args.seed, args.horizon, args.region)
  json_path = check_json_target(args.json, args.force) if args.json else None
  if not Path(args.run).is_dir():
    raise BoxstepError(f"--run {args.run}: no such run directory")
  if args.plan is not None and not Path(args.plan).is_file():
    raise BoxstepError(f"--plan {args.plan}: no such plan file")
  find_checkpoint(args.run, args.checkpoint)  # a bad name or a missing epoch before the line below, reading nothing

  from eval.evaluate import evaluate_run

  print(f"evaluating {args.run} ({args.checkpoint}) on {args.episodes} episodes ...", flush=True)
  result = evaluate_run(args.run, args.checkpoint, args.episodes, args.seed, args.horizon, args.region,
                        plan_path=args.plan)
  print(format_report(result))
  if json_path is not None:
    write_json_atomic(json_path, result)
    print(f"json: {json_path}")
  return 0
