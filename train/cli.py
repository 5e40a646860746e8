"""`boxstep train --mode guided|unguided --plan PLAN --out runs/NAME [--config FILE] [--set k=v …]
[--resume | --init-from RUN [--init-checkpoint best|latest|EPOCH]]`."""

from __future__ import annotations

import argparse
from pathlib import Path

from boxstep_brax.paths import check_output_file


def add_arguments(p: argparse.ArgumentParser) -> None:
  p.add_argument("--mode", choices=["guided", "unguided"], help="loss preset and target (default: config's)")
  p.add_argument("--plan", required=True, help="plan file (.npz) from `boxstep plan`")
  p.add_argument("--out", required=True, help="run directory to create (or continue with --resume)")
  p.add_argument("--config", help="YAML/JSON file of config values")
  p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                 help="override one config value (repeatable), e.g. --set batch_size=128")
  p.add_argument("--resume", action="store_true", help="continue the run in --out from its latest checkpoint")
  p.add_argument("--init-from", metavar="RUN",
                 help="start a new run from the policy parameters of RUN's checkpoint (a fresh optimizer; "
                      "the settings, plan and epochs are this run's own)")
  p.add_argument("--init-checkpoint", default="best", metavar="WHICH",
                 help="with --init-from: best (default), latest, start (an imitation start) or an epoch number")
  p.add_argument("--task", metavar="JSON",
                 help="the task spec the plan was made for, as a JSON file (`boxstep plan --task`; default: the "
                      "built-in task); a plan for another task is refused")
  p.add_argument("--no-progress", action="store_true", help="no progress bar (one line every 10 epochs)")


def run(args) -> int:
  from boxstep_brax.errors import BoxstepError
  from boxstep_brax.plan import PASS_TASK_HINT, check_plan_task, load_plan
  from boxstep_brax.task import load_task_file
  from train.config import TrainConfig

  if args.init_from and args.resume:
    raise BoxstepError("--init-from starts a new run and --resume continues one: pass one of them")
  if args.init_checkpoint != "best" and not args.init_from:
    raise BoxstepError("--init-checkpoint needs --init-from")
  from train.checkpoints import check_checkpoint_name
  check_checkpoint_name(args.init_checkpoint, "--init-checkpoint")
  fields = {"mode": args.mode} if args.mode else {}
  config = TrainConfig.create(args.config, args.set, **fields)
  if args.init_from:
    from train.checkpoints import quiet_orbax
    from train.trainer import read_init_source
    quiet_orbax()
    # A bad source, or one whose policy this config cannot take: one line before anything is printed (train()
    # reads it again, ms, as every warm start does).
    read_init_source(config, args.init_from, args.init_checkpoint)
  task = load_task_file(args.task)
  plan = load_plan(args.plan)
  check_plan_task(plan, task, where=args.plan,
                  hint="" if args.task else PASS_TASK_HINT)
  out = Path(args.out)
  # What RunDirectory would refuse (an existing run without --resume, --resume of no run or of another
  # config), and a new run's writability, before the banner.
  from train.checkpoints import check_run_target
  check_run_target(out, config, plan, args.resume)
  if not args.resume:
    check_output_file(out / "config.json", "--out")

  import jax
  from tqdm import tqdm

  from train.trainer import train

  print(f"training {config.mode} APG on {jax.devices()[0].platform.upper()} ({jax.device_count()} device(s)), "
        f"|B|={config.batch_size}, N={config.horizon}, {config.epochs} epochs -> {out}", flush=True)
  if args.resume:
    from boxstep_brax.provenance import physics_changes
    from train.checkpoints import versions_at
    last = versions_at(out)
    changes = physics_changes(last) if last else []
    if changes:
      print(f"resuming on other versions than the run's last epochs trained with ({', '.join(changes)}): "
            f"{out / 'versions.json'} records from which epoch", flush=True)
  if args.init_from:
    print(f"starting from the parameters of {args.init_from} (checkpoint {args.init_checkpoint}), "
          "with a fresh optimizer", flush=True)
  bar = tqdm(total=config.epochs, disable=args.no_progress, unit="epoch", dynamic_ncols=True)

  def progress(epoch, row):
    if bar.n == 0:
      bar.n = epoch  # resumed runs start part-way
    bar.update(1)
    shown = {"loss": f"{row['loss']:.3g}", "|g|": f"{row['grad_norm']:.2g}"}
    if "validation_loss" in row:
      progress.last_val = row["validation_loss"], row.get("validation_final_error")
    if progress.last_val is not None:
      shown["val"] = f"{progress.last_val[0]:.3g}"
      if progress.last_val[1] is not None:
        shown["final err"] = f"{progress.last_val[1]:.3g} m"
    bar.set_postfix(shown)
    if args.no_progress and (epoch % 10 == 0 or epoch == config.epochs - 1):
      print(f"epoch {epoch}: " + ", ".join(f"{k} {v}" for k, v in shown.items()), flush=True)
  progress.last_val = None

  from train.imitation import reaches_stop

  def imitation(row):
    bar.write(f"imitation {row['iteration'] + 1}/{config.imitation_iterations}: fit loss {row['fit_loss']:.3g}, "
              f"validation final error {row['validation_final_error']:.3g} m "
              f"({row['validation_success']:.0%} under the goal threshold), {row['seconds']:.0f} s")
    if reaches_stop(config, row["validation_final_error"]):
      bar.write(f"imitation stops: validation final error at or under imitation_stop_error "
                f"({config.imitation_stop_error:g} m)")

  if config.imitation_iterations and not args.resume:
    until = ("" if config.imitation_stop_error is None else
             f", fewer if one validates at or under {config.imitation_stop_error:g} m (imitation_stop_error)")
    print(f"starting from {config.imitation_iterations} DAgger iterations of imitating the plan-tracking PD "
          f"controller (imitation_iterations; train/imitation.py){until}", flush=True)
  try:
    _, _, metrics = train(plan=plan, config=config, progress_fn=progress, checkpoint_dir=out,
                          resume=args.resume, init_from=args.init_from, init_checkpoint=args.init_checkpoint,
                          imitation_fn=imitation)
  finally:
    bar.close()
  if metrics["stopped_by"] == "time_budget":
    print(f"stopped at epoch {metrics['last_epoch']} of {config.epochs}: time_budget_s={config.time_budget_s:g} "
          "spent (continue with --resume)")
  if metrics["best_epoch"] is not None:  # the run's best checkpoint, earlier calls of a resumed run included
    best, at = metrics["best"], metrics["best_epoch"]
    what = (f"validation final error {best:.4g} m after {config.validation_rollout_steps} steps"
            if config.validation_rollout_steps else f"validation loss {best:.4g}")
    print(f"best {what} at epoch {at} (of the run's epochs 0-{metrics['last_epoch']})")
  elif config.imitation_iterations and metrics["best"] < float("inf"):
    what = "validation final error" if config.validation_rollout_steps else "validation loss"
    print(f"no epoch beat the imitation start ({what} {metrics['best']:.4g}): the run's best checkpoint is its "
          "start (`boxstep eval --checkpoint start`)")
  print(f"checkpoints: {out / 'checkpoints'} (latest/ and best/); metrics: {out / 'metrics.jsonl'}")
  return 0
