"""Training a reproduce's runs, several at once: each group of runs in a worker process, while this process
evaluates the groups that have trained (reproduce's `on_trained`).

Runs are grouped by what their trainer compiles (`train.trainer.get_trainer`'s key): a group trains one run after
another on one compiled trainer, in one process. Different groups share nothing compiled, so on a CPU they gain
from running side by side: a trainer's compile (most of a quick-scale run's first two minutes) keeps one core busy
and leaves the others idle, and a reproduce alone on 2 cores used 1.26 of them on average (2026-12-17, quick
scale, one group at a time); so on a CPU there may be one process more than the cores (`default_jobs`). On a GPU two
jobs: with the epoch's batch drawn on the host's CPU (the default there), one process's draw overlaps the other's
update on the card, and the paper scale's guided and unguided columns at once had 1.26× one process's epochs an
hour (an H100, 2026-12-22; bench/RESULTS.md). Beyond that processes take turns on the card: with the draw on it, four
paper-scale training processes had 1.02× one's throughput, each epoch 3.9× as long (an H200, 2026-12-21,
bench/concurrent_runs.py). What does gain there is a wider batch in one program (9 × 1024 states: 6.2×), so a
group's runs that differ only in their seed can train as one program (`seed_batches`, `train_several`).

This process trains nothing itself when there are workers: a group's runs are evaluated here as soon as it has
trained, and the tracking baselines with the first, while the others train on. In the quick job the imitation
run trains 121-146 s longer than the other two, and the baselines and evaluations (67-69 s, mostly compiles) fit
in that time, on the cores the finished workers left: on 2 cores the job ended 54 s sooner than with them after
the training, whose end did not move (2026-12-20; bench/RESULTS.md).

Ctrl-C reaches every process of the terminal's group: each run saves its last epoch (train.trainer), and this
process, which passes a SIGTERM on to the workers in case the signal was for it alone (`boxstep` makes a SIGTERM
a Ctrl-C, boxstep/cli.py), waits for them to do so
before it reports the interruption, so `--resume` loses nothing. A worker whose main process dies is sent a
SIGTERM (Linux), saves likewise and exits.

A `deadline` (reproduce's `--stop-after`) bounds the training of one invocation: a batch of runs starts only with
more than MIN_START_S of it left (and, where it begins with an imitation start, as long again as one of its group
took), and its epochs stop at the deadline (train.trainer: as a spent time budget stops them, the run's own
`time_budget_s` untouched). So the runs train in order, each
until it finishes or the time is up, and the next `--resume` goes on where this one stopped; a few long calls
each spend one start (a restore and a compile) instead of one per group, which is what a call of the device tool
gets on a GPU host. With a deadline, `on_trained` comes for every group after all the training, and only if every
run has finished: an invocation that leaves a run unfinished evaluates nothing, and the one that finishes the last
run evaluates them all (a column that finished in an early call would otherwise be evaluated again in each call
after it). The deadline bounds the epochs, not an imitation start (train/imitation.py), which runs to its end once
begun (the first of a group, with nothing to tell how long it takes, begins with MIN_START_S left), nor the
evaluations after it.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from boxstep_brax.errors import BoxstepError


def training_groups(configs: dict) -> list[list]:
  """The keys of `configs` (a dict of TrainConfig) grouped by their compiled epoch settings, in first-seen order."""
  from train.trainer import compiled_settings
  groups: dict[str, list] = {}
  for key, config in configs.items():
    groups.setdefault(compiled_settings(config), []).append(key)
  return list(groups.values())


# Peak resident memory of one quick-scale training process, rounded up: 9.5 GB summed over 3 (2026-12-17,
# `ps` every 2 s), 4.0 GB the largest of 3 (2026-12-19, /usr/bin/time); bench/RESULTS.md.
PROCESS_MEMORY_BYTES = 3.5e9
# The main process beside its workers (the baselines and the evaluations): 1.25 GB peak on the quick scale's,
# rounded up (2026-12-20, VmHWM after the baselines and three evaluations as reproduce runs them).
MAIN_PROCESS_BYTES = 1.5e9


# A batch of runs starts before a deadline only with more than this many seconds of it left: fewer would be spent
# mostly restoring and compiling (a paper-scale column's first epoch came 43 s into a call with its program in the
# compilation cache, 71 s into the first, on an H100; 2026-12-22, results/gpu-h100-2026-12-22-paper-partial).
MIN_START_S = 90.0


def default_jobs(n_groups: int, available_memory: float | None) -> int:
  """On a CPU, a process per group up to one more than the cores, as many as `available_memory` (bytes, as
  `available_memory_bytes` reads it; None: unknown, no limit) holds at PROCESS_MEMORY_BYTES each beside the main
  process's MAIN_PROCESS_BYTES (one job: the main process trains, no workers); on an accelerator, 2 (or 1 group).

  One more than the cores: a training process leaves part of its cores idle (a compile runs on one core, a
  quick-scale batch does not fill two), and on 2 cores the quick job's three groups took 15 min 38 s as three
  processes against 24 min 31 s and 26 min 35 s as two (2026-12-19, 177 % of the cores against 128-142 %;
  bench/RESULTS.md)."""
  import jax

  from boxstep_brax.provenance import usable_cores
  if jax.default_backend() != "cpu":
    return min(2, n_groups)
  by_memory = n_groups
  if available_memory:
    by_memory = int((available_memory - MAIN_PROCESS_BYTES) // PROCESS_MEMORY_BYTES)
  return max(1, min(n_groups, usable_cores() + 1, by_memory))


def available_memory_bytes() -> float | None:
  """MemAvailable of /proc/meminfo (what can be allocated without swapping), or None where there is none."""
  try:
    for line in Path("/proc/meminfo").read_text().splitlines():
      if line.startswith("MemAvailable:"):
        return float(line.split()[1]) * 1024
  except (OSError, ValueError, IndexError):
    pass
  return None


def train_runs(plan, runs: list[list[tuple]], jobs: int, no_progress: bool, on_trained=None,
               together: bool = False, deadline: float | None = None) -> list[str]:
  """Trains every run of `runs` (groups of (label, config, run_dir)), `jobs` groups at a time: in this process
  when jobs is 1, else each group in a worker process while this one waits; with `together`, the runs of a group
  that differ only in their seed as one program (`seed_batches`). `on_trained(i)` is called in this
  process as soon as group i has trained: with workers, while the other groups train on (reproduce evaluates a
  group's runs then, off the critical path). A run that fails does not stop the others' training (their
  `on_trained` is skipped from then on); the first failure is raised when all have stopped, a worker process that
  died as a BoxstepError. An error of `on_trained` stops the workers, each run saved, and is raised.
  With a `deadline` (a `time.time()`), the runs it cut short or left unstarted are returned by their directories'
  names ([] when every run has trained), and `on_trained` comes for every group after all the training, if every
  run has trained."""
  trained = on_trained or (lambda position: None)
  # With a deadline, every group's on_trained waits for the end of the training (and for every run to finish).
  now = trained if deadline is None else (lambda position: None)
  if jobs <= 1 or len(runs) <= 1:
    unfinished: list[str] = []
    for position, group in enumerate(runs):
      unfinished += train_group(plan, group, no_progress, position, together, deadline)
      now(position)
  else:
    unfinished = _train_in_workers(plan, runs, jobs, no_progress, now, together, deadline)
  if deadline is not None and not unfinished:
    for position in range(len(runs)):
      trained(position)
  return unfinished


def _train_in_workers(plan, runs, jobs, no_progress, trained, together, deadline) -> list[str]:
  """train_runs with worker processes: each group in one, `trained(i)` here as group i ends."""
  unfinished: list[str] = []
  todo = deque(enumerate(runs))
  failures: list[BaseException] = []
  running: dict = {}  # future -> its group's position
  finished: deque = deque()  # positions trained whose on_trained is still to come
  context = multiprocessing.get_context("spawn")  # JAX's threads do not survive a fork
  workers = min(jobs, len(runs))
  others = set(multiprocessing.active_children())  # child processes of the caller's, not this pool's
  with ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_init) as pool:
    try:
      while todo or running or finished:
        # Groups are handed out one at a time, when a worker is free: a queued group could not be taken back.
        # A free worker gets its next group before the callbacks, which can take a while.
        while todo and len(running) < workers:
          position, group = todo.popleft()
          running[pool.submit(train_group, plan, group, no_progress, position, together, deadline)] = position
        if finished:
          trained(finished.popleft())
          continue
        wait(running, return_when=FIRST_COMPLETED)
        for future in [f for f in running if f.done()]:
          position = running.pop(future)
          if future.exception() is not None:
            failures.append(future.exception())
            finished.clear()
          else:
            unfinished += future.result()
            if not failures:
              finished.append(position)
    except BaseException as e:
      # A Ctrl-C in a terminal reached the workers too; a signal to this process alone, or an error of its own,
      # did not. SIGTERM is a first Ctrl-C to a training worker however often it comes (train.trainer): wait
      # while they save.
      for child in set(multiprocessing.active_children()) - others:
        child.terminate()
      wait(running)
      if isinstance(e, KeyboardInterrupt):
        raise KeyboardInterrupt(str(e) or "interrupted; continue with --resume") from None
      raise _reportable(e)
  interrupted = [f for f in failures if isinstance(f, KeyboardInterrupt)]
  if interrupted:
    raise KeyboardInterrupt(str(interrupted[0]))
  if failures:
    raise _reportable(failures[0])
  return unfinished


def _reportable(e: BaseException) -> BaseException:
  """`e`, or for a worker process that died a BoxstepError (the pool's own text is the same whatever killed it)."""
  if not isinstance(e, BrokenProcessPool):
    return e
  return BoxstepError("a training worker process died (killed, or out of memory? `--jobs 1` trains in one "
                      "process); every run's checkpoints are intact: continue with --resume")


def seed_batches(group: list[tuple]) -> list[list[tuple]]:
  """`group`'s runs in batches to train as one program each (`train.trainer.train_together`), in first-seen
  order: runs of one kind whose configs differ only in their seed, without an imitation start, and all new or
  all at the same latest checkpoint (a resumed reproduce whose runs stopped at different epochs trains them one
  by one); every other run a batch of its own."""
  from train.trainer import settings_but_seed
  batches: dict = {}
  for label, config, run_dir in group:
    begun = _epochs_done(run_dir) if (run_dir / "config.json").is_file() else "new"
    key = (label, settings_but_seed(config), begun)
    if config.imitation_iterations:
      key = (key, run_dir)  # alone
    batches.setdefault(key, []).append((label, config, run_dir))
  return list(batches.values())


def train_group(plan, group: list[tuple], no_progress: bool, position: int = 0, together: bool = False,
                deadline: float | None = None) -> list[str]:
  """Trains `group`'s runs, batch by batch; returns the names of the run directories that `deadline` (a
  `time.time()`, or None) cut short or left unstarted. A batch starts before the deadline only with more than
  MIN_START_S seconds of it left, and more by as long as an imitation start of the group took where the batch
  begins with one (the deadline stops epochs, not a start)."""
  in_worker = multiprocessing.parent_process() is not None
  if in_worker:  # Ctrl-C interrupts a worker's training (train.trainer saves the last epoch), not its idling
    signal.signal(signal.SIGINT, signal.default_int_handler)
  unfinished: list[str] = []
  try:
    for batch in seed_batches(group) if together else [[run] for run in group]:
      if deadline is not None:
        left = deadline - time.time()
        start_s = _imitation_start_seconds(group) if any(_begins_with_imitation(*run[1:]) for run in batch) else 0.0
        if left <= MIN_START_S + start_s:
          waiting = _short_of_epochs(batch)
          if waiting:
            unfinished += [run_dir.name for _, _, run_dir in waiting]
            _say(f"      {', '.join(f'{label} seed {config.seed}' for label, config, _ in waiting)}: left to a "
                 f"--resume, {max(left, 0):.0f} s of the deadline left"
                 + (f" (an imitation start took {start_s:.0f} s)" if start_s else ""))
          continue
      if len(batch) == 1:
        label, config, run_dir = batch[0]
        ends = [train_one(plan, config, run_dir, no_progress, label, position, deadline)]
      else:
        ends = train_several(plan, batch, no_progress, position, deadline)
      # A run stopped by its own time budget has ended, as without a deadline; one stopped by the deadline has not.
      unfinished += [run_dir.name for _, _, run_dir in
                     _short_of_epochs([run for run, end in zip(batch, ends) if end == "deadline"])]
    return unfinished
  except KeyboardInterrupt:
    if in_worker and not multiprocessing.parent_process().is_alive():
      # The main process died (the SIGTERM of _worker_init) and the run is saved. A pool worker would wait for its
      # next group from it for ever.
      os._exit(130)
    raise
  finally:
    if in_worker:
      signal.signal(signal.SIGINT, signal.SIG_IGN)


def _short_of_epochs(batch: list[tuple]) -> list[tuple]:
  """The runs of `batch` whose directories hold fewer epochs than their configs ask for."""
  return [run for run in batch if _epochs_done(run[2]) < run[1].epochs]


def _begins_with_imitation(config, run_dir: Path) -> bool:
  """Whether training `run_dir` on begins with an imitation start: it has one and has saved neither it nor an epoch
  (train.trainer._train)."""
  from train.checkpoints import LATEST, START, checkpoint_steps
  steps = checkpoint_steps(run_dir)
  return bool(config.imitation_iterations) and not steps[START] and not steps[LATEST]


def _imitation_start_seconds(group: list[tuple]) -> float:
  """The longest an imitation start of `group`'s runs took where one is saved (its iterations' seconds in
  imitation.jsonl; its first includes the compiles), 0 where none is."""
  from train.checkpoints import START, checkpoint_steps, read_jsonl
  from train.imitation import IMITATION_LOG
  return max([sum(row["seconds"] for row in read_jsonl(run_dir / IMITATION_LOG))
              for _, _, run_dir in group if checkpoint_steps(run_dir)[START]], default=0.0)


def _worker_init() -> None:
  signal.signal(signal.SIGINT, signal.SIG_IGN)
  if sys.platform.startswith("linux"):
    # A SIGTERM when the main process dies however it dies (SIGKILL too): the worker saves its run's last epoch
    # and exits (train_group), instead of training on for no one; an idle worker just ends.
    import ctypes
    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
  from train.checkpoints import quiet_orbax
  quiet_orbax()


def _progress_bar(label: str, config, no_progress: bool, position: int):
  """A run's tqdm bar and its progress function (a line every 25 epochs instead, with `no_progress`)."""
  from tqdm import tqdm
  bar = tqdm(total=config.epochs, desc=f"      {label}", unit="epoch", disable=no_progress, dynamic_ncols=True,
             file=sys.stderr, position=position)

  def progress(epoch, row):
    bar.update(1)
    bar.set_postfix_str(f"loss {row['loss']:.3g}", refresh=False)
    if no_progress and (epoch % 25 == 0 or epoch == config.epochs - 1):
      val = f", validation {row['validation_loss']:.4g}" if "validation_loss" in row else ""
      if "validation_final_error" in row:
        val += f", final error {row['validation_final_error']:.3g} m"
      _say(f"      {label} epoch {epoch}: loss {row['loss']:.4g}{val}")
  return bar, progress


def _say(line: str) -> None:
  """One line to stdout in one write: print writes the text and its newline apart, and two worker processes
  writing at once interleaved them (a reproduce log of 2026-12-22)."""
  sys.stdout.write(line + "\n")
  sys.stdout.flush()


def _epochs_done(run_dir: Path) -> int:
  from train.checkpoints import checkpoint_steps
  return max(checkpoint_steps(run_dir)["latest"], default=-1) + 1


def train_several(plan, batch: list[tuple], no_progress: bool, position: int = 0,
                  deadline: float | None = None) -> list[str]:
  """Runs that differ only in their seed (a `seed_batches` batch), trained as one program
  (`train.trainer.train_together`), continued if their directories hold them; what stopped each (metrics'
  stopped_by)."""
  from train.trainer import train_together

  resume = (batch[0][2] / "config.json").is_file()
  bars = [_progress_bar(f"{kind} seed {config.seed}", config, no_progress, position + i)
          for i, (kind, config, _) in enumerate(batch)]
  if resume:
    for (bar, _), (_, _, run_dir) in zip(bars, batch):
      bar.update(_epochs_done(run_dir))
  if no_progress:
    _say(f"      {batch[0][0]} seeds {', '.join(str(c.seed) for _, c, _ in batch)}: trained together, as one program")
  try:
    results = train_together(plan, [c for _, c, _ in batch], [d for _, _, d in batch], [fn for _, fn in bars],
                             resume=resume, deadline=deadline)
  finally:
    for bar, _ in bars:
      bar.close()
  return [metrics["stopped_by"] for _, _, metrics in results]


def train_one(plan, config, run_dir: Path, no_progress: bool, kind: str, position: int = 0,
              deadline: float | None = None) -> str:
  """One run, as `boxstep train --out run_dir` would train it (continued if run_dir holds one); what stopped it
  (metrics' stopped_by)."""
  from train.trainer import train

  label = f"{kind} seed {config.seed}"
  bar, progress = _progress_bar(label, config, no_progress, position)

  def imitation(row):
    if no_progress or row["iteration"] + 1 == config.imitation_iterations:
      # Under the bars, tqdm's own write; without them, one write a line like the epochs' (tqdm writes the
      # newline apart).
      (_say if no_progress else bar.write)(
          f"      {label} imitation {row['iteration'] + 1}/{config.imitation_iterations}: validation final "
          f"error {row['validation_final_error']:.3g} m")

  resume = (run_dir / "config.json").is_file()
  if resume:
    bar.update(_epochs_done(run_dir))
  try:
    _, _, metrics = train(plan=plan, config=config, progress_fn=progress, checkpoint_dir=run_dir, resume=resume,
                          imitation_fn=imitation, deadline=deadline)
  finally:
    bar.close()
  return metrics["stopped_by"]
