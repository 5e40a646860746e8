"""Crash safety: a training run killed with SIGKILL at a random moment resumes to the uninterrupted result; an
interrupted run (SIGINT) saves its last epoch; a training worker process whose main process is killed saves its run
and exits. (An interrupted reproduce with worker processes: tests/test_reproduce.py.)"""

import json
import os
import random
import signal
import subprocess
import sys
import time

import jax
import numpy as np
import pytest

from boxstep_brax import save_plan
from train import checkpoints
from train.config import TrainConfig
from train.trainer import train

from plans import step_plan
from processes import ROOT, set_args, wait_for_a_checkpoint

# Many epochs with a checkpoint after each: after the compile, the run is mostly Orbax saves, so a kill at a
# random moment of it lands in or between saves.
SETTINGS = dict(batch_size=4, horizon=4, epochs=40, validation_every=5, validation_size=4, checkpoint_every=1,
                learning_rate=1e-2, solver_iterations=2)  # 2, not 6: a faster compile (tests/test_train.py's TINY)


def _cli(plan_file, out, *extra):
  return [sys.executable, "-m", "boxstep.cli", "train", "--mode", "guided", "--plan", str(plan_file), "--out",
          str(out), "--no-progress", *set_args(SETTINGS), *extra]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
  """The uninterrupted run's parameters (in this process; its compile also fills the shared cache)."""
  plan = step_plan()
  plan_file = save_plan(plan, tmp_path_factory.mktemp("plan") / "plan.npz")
  _, params, _ = train(plan=plan, config=TrainConfig(**SETTINGS))
  return plan, plan_file, params


def test_sigkill_at_a_random_moment_then_resume(reference, tmp_path, private_cache_env):
  # (`reference`, module-scoped, is set up first: the private cache copy holds its compiles.) One kill a run, at
  # a moment drawn anew each run (printed on failure): a process costs ~70 s of CI, and two kills at fixed
  # moments cover no more moments over many runs than one drawn each time.
  plan, plan_file, params = reference
  out = tmp_path / "killed"
  delay = random.uniform(0.0, 1.5)
  proc = subprocess.Popen(_cli(plan_file, out), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                          env=private_cache_env)
  try:
    wait_for_a_checkpoint(proc, out)
    time.sleep(delay)
  finally:
    proc.send_signal(signal.SIGKILL)
    proc.wait()
  saved = checkpoints.checkpoint_steps(out)["latest"]
  print(f"killed {delay:.3f} s after the first checkpoint; checkpoints left: {saved}")
  assert proc.returncode == -signal.SIGKILL and saved[-1] < SETTINGS["epochs"] - 1, "the run ended before the kill"
  # Every checkpoint left behind is complete and readable (Orbax renames a finished save into place).
  for step in saved:
    checkpoints.load_policy(out, step)
  _, resumed, _ = train(plan=plan, config=TrainConfig(**SETTINGS), checkpoint_dir=out, resume=True)
  for a, b in zip(jax.tree_util.tree_leaves(resumed["policy"]), jax.tree_util.tree_leaves(params["policy"])):
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-9)
  epochs = [json.loads(line)["epoch"] for line in (out / "metrics.jsonl").read_text().splitlines()]
  assert epochs == list(range(SETTINGS["epochs"]))


def test_sigint_saves_a_checkpoint_and_exits_cleanly(reference, tmp_path, private_cache_env):
  _, plan_file, _ = reference
  out = tmp_path / "interrupted"
  proc = subprocess.Popen(_cli(plan_file, out, "--set", "epochs=100000"), cwd=ROOT, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, env=private_cache_env)
  try:
    wait_for_a_checkpoint(proc, out)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
  finally:
    proc.kill()
  assert proc.returncode == 130
  assert "checkpoint saved" in err and "--resume" in err
  assert checkpoints.checkpoint_steps(out)["latest"]



# A main process of eval/train_runs.py: one worker trains the run, another takes the empty group and idles.
_TRAIN_RUNS = """
import sys
from pathlib import Path
from boxstep_brax.plan import load_plan
from eval.train_runs import train_runs
from train.config import TrainConfig
config = TrainConfig(**{**%r, "epochs": 100000})
train_runs(load_plan(sys.argv[1]), [[("guided", config, Path(sys.argv[2]))], []], jobs=2, no_progress=True)
"""


def _children(pid: int) -> set[int]:
  return {int(c) for c in open(f"/proc/{pid}/task/{pid}/children").read().split()}


def _running(pid: int) -> bool:
  try:
    return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
  except FileNotFoundError:
    return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the workers' death signal is Linux's prctl")
def test_a_worker_whose_main_process_is_killed_saves_its_run_and_exits(reference, tmp_path, private_cache_env):
  _, plan_file, _ = reference
  out = tmp_path / "run"
  proc = subprocess.Popen([sys.executable, "-c", _TRAIN_RUNS % SETTINGS, str(plan_file), str(out)], cwd=ROOT,
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=private_cache_env)
  try:
    wait_for_a_checkpoint(proc, out)
    children = _children(proc.pid)
  finally:
    proc.send_signal(signal.SIGKILL)
    proc.wait()
  assert len(children) >= 2  # the two workers (and the resource tracker)
  deadline = time.time() + 120
  while any(_running(c) for c in children) and time.time() < deadline:
    time.sleep(0.2)
  left = [c for c in children if _running(c)]
  for c in left:
    os.kill(c, signal.SIGKILL)
  assert not left, "a worker lived on after its main process was killed"
  epochs = [json.loads(line)["epoch"] for line in (out / "metrics.jsonl").read_text().splitlines()]
  assert checkpoints.checkpoint_steps(out)["latest"][-1] == epochs[-1]  # its last logged epoch, saved
