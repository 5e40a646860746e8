"""`boxstep reproduce [--scale quick|cpu|paper|test] [--seeds K] --out results/DIR`: Table 3 and Figures 2-4.

Stages: plan (CMGMP) → train guided, unguided and guided from the imitation start (per seed), and within the
training, as soon as the first group of runs has trained, the two tracking baselines, and as each group has
trained, the evaluation of its runs from the same G1 validation states → table3.md / table3.json, fig2-4 PNGs, a
video, reproduce.json (whose stage_wall_s counts the baselines' and evaluations' seconds in train's as well).

Table 3 gets a fifth column the paper does not have: guided training from the imitation start
(train/imitation.py, the scale's `imitation` overrides), beside the paper's guided column, which starts from
random weights as the paper does.

  DIR/plan.npz, plan.png          the plan every run trains against
  DIR/runs/{guided,unguided,guided_imitation}_s{K}/  run directories (boxstep eval --run works on them)
  DIR/eval/*.json                 each run's evaluation (as `boxstep eval --json` writes it)
  DIR/baselines.json              the tracking baselines
  DIR/table3.md, table3.json      Table 3 beside the paper's numbers
  DIR/fig2_final_positions.png, fig3_losses.png, fig4_timelapse.png, guided_rollout.{mp4|gif}
  DIR/reproduce.json              the command, the scale preset, hardware, wall time per stage

The runs train side by side on a CPU (`--jobs`, eval/train_runs.py): each group of runs that share a compiled
trainer in a worker process of its own, while this process tracks and evaluates. On an accelerator two processes
(one's batch draw on the host overlaps the other's update; more take turns on the card), and each column's seeds
train as one program (`--seeds-together`, train.trainer.train_together): a wider batch is nearly free there.

`--resume` continues in an existing DIR: the plan is read from DIR/plan.npz, each run in DIR/runs/ continues
from its latest checkpoint (`boxstep train --resume`; a finished run trains no more), a missing run is
trained, and the later stages are redone. An interrupted reproduce loses only the epochs after each run's last
checkpoint. Runs trained with `boxstep train` fit in too, under the names above, if their settings are the
scale's (each run's resume refuses a different config or plan).

`--stop-after SECONDS` bounds this invocation's training (eval/train_runs.py): the runs train in order, each
until it finishes or the time is up; the runs it leaves unfinished are named, the reproduce.json says so
(`finished` false, `unfinished`), and the evaluations, the table and the figures wait for the `--resume` in
which the last run finishes (it evaluates every run). That is how the paper scale trains over calls of ten minutes
on a GPU host (bench/gpu_reproduce.sh): each call spends one start (a restore and a compile) rather than one per
column, and none evaluates a column again that an earlier one finished.

`--dry-run` prints the effective scale (after `--set`) and each run's training config, keyed as the run
directories are named, and writes nothing: `boxstep train --config` takes any one of those configs.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from boxstep_brax.errors import BoxstepError
from boxstep_brax.paths import write_atomic, write_json_atomic
from eval.scales import SCALES, get_scale

# Table 3 of the paper: final position error (m).
PAPER = {"cmgmp_relocation": 0.0707, "cmgmp_no_relocation": 0.8945, "unguided": 2.5306, "guided": 0.0305}
COLUMNS = (("cmgmp_relocation", "CMGMP, EE relocation"), ("cmgmp_no_relocation", "CMGMP, no relocation"),
           ("unguided", "Unguided"), ("guided", "Guided"), ("guided_imitation", "Guided, imitation start"))
# The trained kinds of run: (kind, mode); guided_imitation adds the scale's `imitation` overrides.
KINDS = (("guided", "guided"), ("unguided", "unguided"), ("guided_imitation", "guided"))


def add_arguments(p: argparse.ArgumentParser) -> None:
  p.add_argument("--scale", default="quick", choices=list(SCALES),
                 help="preset: test (CI smoke test, 6-8 min on 2 cores), quick (CPU, 11-17 min on 2 cores), cpu (CPU, "
                      "hours; not timed end to end), paper (GPU); default quick")
  p.add_argument("--seeds", type=int, help="training seeds per mode (default: the scale's)")
  p.add_argument("--task", metavar="JSON", help="task spec as a JSON file, planned for, trained and evaluated on "
                 "(default: the built-in task; `boxstep info --json` prints it)")
  p.add_argument("--out", help="results directory to create (must not exist or be empty); required unless "
                 "--dry-run")
  p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                 help="override a training config key of the scale for every run, the imitation column's own "
                      "settings included (repeatable), e.g. --set time_budget_s=300")
  p.add_argument("--no-progress", action="store_true", help="no progress bars (a line every 25 epochs)")
  p.add_argument("--jobs", type=_positive_int, metavar="J",
                 help="training runs at once, each group of runs that share a compiled trainer in its own process "
                      "(default: on a CPU one per group, up to one more than the cores and as many as the available "
                      "memory holds at 3.5 GB each beside 1.5 GB for this process; on a GPU 2: one's host-side "
                      "batch draw overlaps the other's update on the card, eval/train_runs.py; unless J is 1 none "
                      "preallocates the card's memory)")
  p.add_argument("--seeds-together", action=argparse.BooleanOptionalAction, default=None,
                 help="train each column's seeds as one program (train.trainer.train_together: the same runs "
                      "but for float rounding, one vmapped epoch for all seeds); default on an accelerator, where "
                      "processes take turns on "
                      "the card and a wider batch is nearly free, and off on a CPU")
  p.add_argument("--resume", action="store_true",
                 help="continue in an existing --out: resume its runs from their checkpoints, redo the rest")
  p.add_argument("--stop-after", type=float, metavar="SECONDS",
                 help="train for at most this many seconds in this invocation, the runs in order, and leave the "
                      "rest to a --resume (the table and figures come when every run has finished)")
  p.add_argument("--dry-run", action="store_true",
                 help="print the effective scale and every run's training config as JSON (what `boxstep train "
                      "--config` takes), and write nothing: no plan, no training")


def _positive_int(text: str) -> int:
  try:
    value = int(text)
  except ValueError:
    value = 0
  if value < 1:
    raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
  return value


def check_out(out: Path, resume: bool = False) -> None:
  if resume:
    if not (out / "plan.npz").is_file():
      raise BoxstepError(f"--out {out}: nothing to resume (no plan.npz there from an earlier reproduce)")
    return
  if out.exists() and not out.is_dir():
    raise BoxstepError(f"--out {out}: is a file; --out names a results directory to create")
  if out.exists() and any(out.iterdir()):
    raise BoxstepError(f"--out {out}: already exists and is not empty; choose another directory "
                       "(or --resume to continue it)")
  try:
    out.mkdir(parents=True, exist_ok=True)
    probe = out / ".probe"
    probe.write_text("")
    probe.unlink()
  except OSError as e:
    raise BoxstepError(f"--out {out}: cannot write there ({e.strerror})") from None


class Stages:
  """Prints each stage as it starts and records its wall time."""

  def __init__(self, total: int):
    self.total, self.n, self.seconds, self._t0, self._name = total, 0, {}, None, None

  def start(self, name: str, what: str) -> None:
    self.finish()
    self.n += 1
    self._name, self._t0 = name, time.perf_counter()
    print(f"[{self.n}/{self.total}] {what}", flush=True)

  def finish(self) -> None:
    if self._name is not None:
      self.seconds[self._name] = round(time.perf_counter() - self._t0, 2)
      print(f"      {self._name} done in {self.seconds[self._name]:.1f} s", flush=True)
      self._name = None

  @contextlib.contextmanager
  def inside(self, name: str, what: str):
    """A stage run within the current one, perhaps in several parts (the baselines and the evaluations, while
    runs train on): numbered when its first part starts, its seconds summed over its parts (and counted in the
    current stage's too)."""
    if name not in self.seconds:
      self.n += 1
      self.seconds[name] = 0.0
      print(f"[{self.n}/{self.total}] {what}", flush=True)
    t0 = time.perf_counter()
    try:
      yield
    finally:
      self.seconds[name] = round(self.seconds[name] + time.perf_counter() - t0, 2)


def mean_std(values) -> dict:
  """Mean and population std (ddof 0: defined for one seed) over seeds, with the per-seed values."""
  v = np.asarray(values, dtype=float)
  return {"mean": float(np.mean(v)), "std": float(np.std(v)), "n": int(len(v)), "per_seed": v.tolist()}


def table3(results: dict) -> dict:
  """The columns of `results` (COLUMNS' keys; a results dict without the imitation-start column, as a notebook
  builds, gives the paper's four): each the mean ± std over seeds of that seed's mean final error, and success
  rate."""
  from eval.rollout import END_PLACES
  table = {}
  for key in (k for k, _ in COLUMNS if k in results):
    rows = results[key]
    table[key] = {"position_error": mean_std([r["position_error_mean"] for r in rows]),
                  "success_rate": mean_std([r["success_rate"] for r in rows]),
                  "success_at_rest_rate": mean_std([r["success_at_rest_rate"] for r in rows]),
                  "episodes_per_seed": rows[0]["episodes"], "paper_position_error": PAPER.get(key),
                  "end_place_counts": {p: sum(r["end_place_counts"][p] for r in rows) for p in END_PLACES}}
  return table


def table3_markdown(table: dict, scale: dict, hardware: str) -> str:
  from eval.rollout import END_PLACES
  columns = [(k, label) for k, label in COLUMNS if k in table]
  head = "| | " + " | ".join(label for _, label in columns) + " |"
  rule = "|---|" + "---|" * len(columns)

  def row(name, fmt):
    return f"| {name} | " + " | ".join(fmt(table[k]) for k, _ in columns) + " |"

  lines = [
      f"# Table 3: final box position error to the goal (m), scale `{scale['name']}`", "",
      head, rule,
      row("this reproduction, mean ± std over seeds",
          lambda c: f"{c['position_error']['mean']:.4f} ± {c['position_error']['std']:.4f}"),
      row("paper", lambda c: "—" if c["paper_position_error"] is None else f"{c['paper_position_error']:.4f}"),
      row(f"success rate (error < {scale['success_threshold']:g} m), mean ± std",
          lambda c: f"{100 * c['success_rate']['mean']:.1f} ± {100 * c['success_rate']['std']:.1f} %"),
      row("of them at rest (the box moved < 1 cm in the last second), mean ± std",
          lambda c: f"{100 * c['success_at_rest_rate']['mean']:.1f} ± {100 * c['success_at_rest_rate']['std']:.1f} %"),
      row("seeds × episodes", lambda c: f"{c['position_error']['n']} × {c['episodes_per_seed']}"),
      row("boxes ended on the floor / on the step short of the goal / at the goal / past it, all seeds",
          lambda c: " / ".join(str(c["end_place_counts"][p]) for p in END_PLACES)),
      "",
      f"Policies: {scale['eval']['episodes']} episodes per seed from G1 validation states (seed "
      f"{scale['eval']['seed']}), {scale['eval']['horizon']} control steps each; a seed's number is its mean "
      "over episodes. Baselines: the plan tracked once from its first state by PD position control of the "
      "finger (deterministic, so their std over seeds is 0). std is the population std (ddof 0)."
      + (" \"Guided, imitation start\" is not in the paper: guided training whose policy starts from DAgger "
         "imitation of a PD controller tracking the plan's targets (train/imitation.py), not from random weights."
         if "guided_imitation" in table else ""),
      f"Hardware: {hardware}.",
  ]
  if scale["name"] == "test":
    lines.append("Scale `test` is a smoke test of the pipeline (4 epochs, 1 Newton iteration): its numbers "
                 "say nothing about the method. One Newton iteration is not enough for this contact: the tracked "
                 "box is thrown when it meets the riser, metres from the goal (eval/scales.py).")
  return "\n".join(lines) + "\n"


def apply_sets(scale: dict, sets: list[str]) -> dict:
  """The scale with `--set key=value` overrides applied to every run, the imitation column's included.

  An explicit --set wins over the imitation column's own preset (a user's `--set epochs=10` shortens every run),
  so each set key leaves `imitation` and its value lands in `train`. Raises BoxstepError on a bad key or value,
  or on mode or seed, which reproduce sets itself.
  """
  from train.config import TrainConfig
  set_keys = {item.partition("=")[0] for item in sets}
  if set_keys & {"mode", "seed"}:
    raise BoxstepError(f"--set {', '.join(sorted(set_keys & {'mode', 'seed'}))}: reproduce trains both modes over "
                       "--seeds; mode and seed are not settable")
  train = TrainConfig.create(overrides=sets, **scale["train"]).model_dump(include=set(scale["train"]) | set_keys)
  imitation = {k: v for k, v in scale["imitation"].items() if k not in set_keys}
  TrainConfig.create(**{**train, **imitation}, mode="guided")  # the imitation column's settings must hold too
  return {**scale, "train": train, "imitation": imitation}


def run_configs(scale: dict) -> dict:
  """{(kind, seed): TrainConfig} of a scale's runs (the imitation column: its `imitation` overrides on top)."""
  from train.config import TrainConfig
  return {(kind, seed): TrainConfig.create(**{**scale["train"], **(scale["imitation"] if kind == "guided_imitation"
                                                                   else {})}, mode=mode, seed=seed)
          for seed in range(scale["seeds"]) for kind, mode in KINDS}


def _command(args) -> str:
  parts = ["boxstep", "reproduce", "--scale", args.scale]
  if args.seeds is not None:
    parts += ["--seeds", str(args.seeds)]
  if args.task is not None:
    parts += ["--task", str(args.task)]
  parts += ["--out", str(args.out)]
  for item in args.set:
    parts += ["--set", item]
  if args.no_progress:
    parts.append("--no-progress")
  if args.jobs is not None:
    parts += ["--jobs", str(args.jobs)]
  if args.seeds_together is not None:
    parts.append("--seeds-together" if args.seeds_together else "--no-seeds-together")
  if args.stop_after is not None:
    parts += ["--stop-after", f"{args.stop_after:g}"]
  if args.resume:
    parts.append("--resume")
  return shlex.join(parts)


def run(args) -> int:
  if args.jobs != 1:
    # Worker processes sharing one accelerator (the default there is two): JAX would take 75 % of a GPU's memory
    # for the first process that starts (this one), and each worker would ask for as much. Set before any JAX
    # backend starts (so before the default is known); a user's setting wins. A CPU backend preallocates nothing.
    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
  if args.stop_after is not None and not (math.isfinite(args.stop_after) and args.stop_after > 0):
    raise BoxstepError(f"--stop-after must be a number of seconds > 0, got {args.stop_after!r}")
  scale = get_scale(args.scale, args.seeds)
  # Validated before anything is written; the effective settings replace the preset's in the record.
  scale = apply_sets(scale, args.set)
  from boxstep_brax.task import load_task_file
  from planners.rrt import check_task_plannable
  task = load_task_file(args.task)
  check_task_plannable(task)
  if args.dry_run:
    # The configs as the runs would be created with them, so a script or a user can train one run alone
    # (`boxstep train --config`) or check a scale's settings before spending a GPU on it.
    runs = {f"{kind}_s{seed}": config.model_dump(mode="json") for (kind, seed), config in run_configs(scale).items()}
    print(json.dumps({"scale": scale, "runs": runs}, indent=2, sort_keys=True))
    return 0
  if args.out is None:
    raise BoxstepError("--out is required (a results directory to create), unless --dry-run")
  out = Path(args.out)
  check_out(out, args.resume)
  earlier = _read_record(out / "reproduce.json") if args.resume else None
  from boxstep_brax.plan import PASS_TASK_HINT, check_plan_task, load_plan, save_plan
  resumed_plan = load_plan(out / "plan.npz") if args.resume else None
  if resumed_plan is not None:
    check_plan_task(resumed_plan, task, where=f"--resume: {out / 'plan.npz'}",
                    hint="" if args.task else PASS_TASK_HINT)
  if earlier is not None and (earlier.get("scale", {}).get("name"), earlier.get("scale", {}).get("seeds")) != (
      scale["name"], scale["seeds"]):
    raise BoxstepError(f"--resume: {out} holds a reproduce at scale {earlier['scale'].get('name')!r} with "
                       f"{earlier['scale'].get('seeds')} seed(s), not {scale['name']!r} with {scale['seeds']}")
  t_all = time.perf_counter()
  deadline = None if args.stop_after is None else time.time() + args.stop_after
  stages = Stages(total=6)
  from train.checkpoints import quiet_orbax
  quiet_orbax()

  import jax

  from eval.evaluate import hardware

  configs = run_configs(scale)
  hw = hardware()
  from eval.train_runs import available_memory_bytes, default_jobs, train_runs, training_groups
  memory = available_memory_bytes()
  jobs = args.jobs or default_jobs(len(training_groups(configs)), memory)
  together = jax.default_backend() != "cpu" if args.seeds_together is None else args.seeds_together
  print(f"boxstep reproduce, scale {scale['name']} on {hw}:")
  print(json.dumps({k: v for k, v in scale.items() if k != "name"}, sort_keys=True))
  from boxstep_brax.provenance import stack_versions
  record = {"command": _command(args), "argv": sys.argv, "cwd": os.getcwd(), "scale": scale, "hardware": hw,
            "versions": stack_versions(), "jobs": jobs, "seeds_together": together,
            "available_memory_bytes": memory,
            "devices": [str(d) for d in jax.devices()], "stage_wall_s": stages.seconds,
            "stages_inside_train": ["baselines", "evaluate"], "finished": False}
  if earlier is not None:
    # What the earlier invocations were, so the record says how the results came about.
    keys = ("command", "hardware", "versions", "stage_wall_s", "finished", "unfinished", "total_wall_s")
    record["earlier"] = earlier.get("earlier", []) + [{k: earlier[k] for k in keys if k in earlier}]
  _write_json(out / "reproduce.json", record)

  # 1. The plan.
  from planners.draw import draw_plan
  if resumed_plan is not None:
    stages.start("plan", f"reading the plan of {out}")
    plan = resumed_plan
  else:
    seeds = list(range(scale["plan_seed"], scale["plan_seed"] + scale["plan_tries"]))
    stages.start("plan", f"planning with CMGMP (seeds {seeds[0]}-{seeds[-1]}, the fewest relocations kept)")
    from planners.cmgmp import plan_fewest_relocations
    outcome, _ = plan_fewest_relocations(task, seeds=seeds)
    if not outcome.found:
      raise BoxstepError(f"CMGMP found no plan with seeds {seeds[0]}-{seeds[-1]} (best of seed {seeds[0]}: "
                         f"{outcome.best_distance():.3f} m from the goal)")
    plan = outcome.plan
    save_plan(plan, out / "plan.npz")
    draw_plan(plan, out / "plan.png")
  print(f"      seed {plan.seed}: {len(plan)} states over {plan.t[-1]:.2f} s, "
        f"{int(plan.relocation.sum())} relocations -> "
        f"{out / 'plan.npz'}")

  # 2. Training, and within it 3. the baselines and 4. the evaluations.
  stages.start("train", f"training {len(configs)} runs ({scale['seeds']} seed(s) × guided, unguided, guided "
               f"from the imitation start), "
               f"|B|={scale['train']['batch_size']}, N={scale['train']['horizon']}, "
               f"{scale['train']['epochs']} epochs each (from the imitation start: "
               f"{configs['guided_imitation', 0].epochs})")
  run_dirs = {key: out / "runs" / f"{key[0]}_s{key[1]}" for key in configs}
  group_keys = training_groups(configs)
  groups = [[(key[0], configs[key], run_dirs[key]) for key in group] for group in group_keys]
  print(f"      {len(groups)} compiled trainer(s), {min(jobs, len(groups))} process(es) at once"
        + (", each column's seeds as one program" if together and scale["seeds"] > 1 else ""), flush=True)
  from eval.baselines import PDGains, baseline_metrics, run_baselines
  from eval.evaluate import evaluate_policy, run_report
  from train.checkpoints import load_policy
  physics = {"solver_iterations": configs["guided", 0].solver_iterations, "float64": configs["guided", 0].float64}
  gains = PDGains()
  tracks, baselines, evaluated, trajectories = {}, {}, {}, {}
  (out / "eval").mkdir(exist_ok=True)

  def track_the_plan():
    tracks.update(run_baselines(plan, **physics, settle_steps=scale["baseline"]["settle_steps"], gains=gains))
    for name, key in (("relocation", "cmgmp_relocation"), ("no_relocation", "cmgmp_no_relocation")):
      baselines[key] = baseline_metrics(tracks[name], plan.task)
      print(f"      {name}: final box position error {baselines[key]['position_error_mean']:.4f} m", flush=True)
    _write_json(out / "baselines.json", {"gains": gains.__dict__, **physics, **scale["baseline"], **baselines})

  def evaluate_run(kind, seed):
    run_dir = run_dirs[kind, seed]
    params, normalizer, config, _, epoch = load_policy(run_dir, "best")
    metrics, x0, traj = evaluate_policy(params, normalizer, config, plan, **scale["eval"])
    metrics = run_report(run_dir, "best", epoch, config, metrics, x0)
    _write_json(out / "eval" / f"{kind}_s{seed}.json", metrics)
    evaluated[kind, seed], trajectories[kind, seed] = metrics, traj
    at = "the imitation start" if epoch < 0 else f"epoch {epoch}"
    print(f"      {kind} seed {seed} ({at}): error {metrics['position_error_mean']:.4f} ± "
          f"{metrics['position_error_std']:.4f} m over episodes, success {100 * metrics['success_rate']:.0f} %",
          flush=True)

  def on_trained(position):
    if not baselines:
      with stages.inside("baselines", "tracking the plan with PD position control, with and without relocation"):
        track_the_plan()
    with stages.inside("evaluate", f"evaluating each run's best checkpoint, as its training ends, on "
                                   f"{scale['eval']['episodes']} G1 episodes of {scale['eval']['horizon']} "
                                   f"control steps"):
      for key in group_keys[position]:
        evaluate_run(*key)

  unfinished = train_runs(plan, groups, jobs, args.no_progress, on_trained, together, deadline)
  if unfinished:
    stages.finish()
    record.update(unfinished=sorted(unfinished), total_wall_s=round(time.perf_counter() - t_all, 2))
    _write_json(out / "reproduce.json", record)
    print(f"stopped: --stop-after {args.stop_after:g} s is spent, {len(unfinished)} of {len(configs)} runs have "
          f"not finished ({', '.join(sorted(unfinished))}); continue with --resume")
    return 0
  from train.checkpoints import read_metrics
  # Each run's whole log, the epochs of earlier invocations included.
  histories = {kind: [read_metrics(run_dirs[kind, seed]) for seed in range(scale["seeds"])] for kind, _ in KINDS}
  evals = {kind: [evaluated[kind, seed] for seed in range(scale["seeds"])] for kind, _ in KINDS}

  # 5. Table 3.
  stages.start("table", "Table 3")
  results = {"cmgmp_relocation": [baselines["cmgmp_relocation"]],
             "cmgmp_no_relocation": [baselines["cmgmp_no_relocation"]], **evals}
  table = table3(results)
  scale_info = dict(scale, success_threshold=plan.task.goal_threshold)
  markdown = table3_markdown(table, scale_info, hw)
  write_atomic(out / "table3.md", markdown)
  _write_json(out / "table3.json", {"unit": "m", "metric": "final box position error to the goal",
                                    "columns": table, "paper": PAPER, "scale": scale["name"], "hardware": hw})
  print(markdown)

  # 6. Figures and video.
  stages.start("figures", "Figures 2-4 and the video")
  from eval import figures
  final = {m: np.concatenate([trajectories[m, s][:, -1, :3] for s in range(scale["seeds"])]) for m in evals}
  files = [figures.figure2(out / "fig2_final_positions.png", plan.task, final["guided"], final["unguided"],
                           tracks["relocation"][-1, :3], tracks["no_relocation"][-1, :3],
                           imitation=final["guided_imitation"]),
           figures.figure3(out / "fig3_losses.png", histories)]
  # Fig. 4 and the video show the episode (seed 0) that ended nearest the goal, of whichever guided kind has the
  # lower mean error (the paper's Fig. 4 shows its guided policy doing the task).
  shown = min(("guided", "guided_imitation"), key=lambda k: np.nan_to_num(evals[k][0]["position_error_mean"],
                                                                          nan=np.inf))
  errors = np.asarray(evals[shown][0]["position_error"])
  best = int(np.nanargmin(errors)) if np.isfinite(errors).any() else 0
  traj = np.concatenate([np.asarray(evals[shown][0]["initial_states"])[best][None], trajectories[shown, 0][best]])
  files.append(figures.figure4(out / "fig4_timelapse.png", plan.task, traj, policy=shown.replace("_", ", ")))
  v = scale["video"]
  frames, renderer = figures.video_frames(plan.task, traj[::v["every"]], v["width"], v["height"])
  files.append(figures.write_video(out / "guided_rollout", frames, fps=v["fps"]))
  stages.finish()

  record.update(finished=True, total_wall_s=round(time.perf_counter() - t_all, 2), video_renderer=renderer,
                video_episode={"kind": shown, "seed": 0, "episode": best, "position_error": float(errors[best])},
                files=sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file() and "runs" not in p.parts))
  _write_json(out / "reproduce.json", record)
  print("outputs:")
  for f in ["table3.md", "table3.json", *[p.name for p in files], "reproduce.json"]:
    print(f"  {out / f}")
  return 0


def _read_record(path: Path) -> dict | None:
  if not path.is_file():
    return None
  try:
    record = json.loads(path.read_text())
  except json.JSONDecodeError:
    raise BoxstepError(f"{path}: not valid JSON; cannot resume from it") from None
  if not isinstance(record, dict) or not isinstance(record.get("scale", {}), dict):
    raise BoxstepError(f"{path}: not a reproduce record (a JSON object with its scale); cannot resume from it")
  return record


def _write_json(path: Path, data) -> None:
  write_json_atomic(path, data, default=_jsonable)


def _jsonable(o):
  if isinstance(o, (np.floating, np.integer)):
    return o.item()
  if isinstance(o, np.ndarray):
    return o.tolist()
  return str(o)
