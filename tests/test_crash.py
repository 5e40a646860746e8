"""Crash safety: a training run killed with SIGKILL at random moments resumes to the uninterrupted result."""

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

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SETTINGS = dict(batch_size=4, horizon=4, epochs=8, validation_every=2, validation_size=4, checkpoint_every=1,
                learning_rate=1e-2)


def _cli(plan_file, out, *extra):
  sets = [a for k, v in SETTINGS.items() for a in ("--set", f"{k}={v}")]
  return [sys.executable, "-m", "boxstep.cli", "train", "--mode", "guided", "--plan", str(plan_file), "--out",
          str(out), "--no-progress", *sets, *extra]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
  plan = step_plan()
  plan_file = save_plan(plan, tmp_path_factory.mktemp("plan") / "plan.npz")
  _, params, _ = train(plan=plan, config=TrainConfig(**SETTINGS))
  # One uninterrupted subprocess run, to learn how long a run takes (compile included).
  out = tmp_path_factory.mktemp("warm") / "run"
  t0 = time.perf_counter()
  subprocess.run(_cli(plan_file, out), check=True, capture_output=True, cwd=ROOT, timeout=900)
  return plan, plan_file, params, time.perf_counter() - t0


def test_sigkill_at_random_moments_then_resume(reference, tmp_path):
  plan, plan_file, params, duration = reference
  rng = random.Random(0)
  for trial in range(3):
    out = tmp_path / f"killed{trial}"
    proc = subprocess.Popen(_cli(plan_file, out), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(rng.uniform(0.3, 1.0) * duration)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    if not (out / "config.json").is_file():
      continue  # killed before it wrote anything: nothing to resume, nothing lost
    saved = checkpoints.checkpoint_steps(out)["latest"]
    # Every checkpoint left behind is complete and readable (Orbax renames a finished save into place).
    for step in saved:
      checkpoints.load_policy(out, step)
    _, resumed, _ = train(plan=plan, config=TrainConfig(**SETTINGS), checkpoint_dir=out, resume=True)
    for a, b in zip(jax.tree_util.tree_leaves(resumed["policy"]), jax.tree_util.tree_leaves(params["policy"])):
      np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-9)
    epochs = [json.loads(line)["epoch"] for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert epochs == list(range(SETTINGS["epochs"]))


def test_sigint_saves_a_checkpoint_and_exits_cleanly(reference, tmp_path):
  plan, plan_file, _, duration = reference
  out = tmp_path / "interrupted"
  proc = subprocess.Popen(_cli(plan_file, out, "--set", "epochs=100000"), cwd=ROOT, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True)
  deadline = time.time() + 600
  while not checkpoints.checkpoint_steps(out)["latest"] and time.time() < deadline:
    time.sleep(0.2)
  proc.send_signal(signal.SIGINT)
  _, err = proc.communicate(timeout=120)
  assert proc.returncode == 130
  assert "checkpoint saved" in err and "--resume" in err
  assert checkpoints.checkpoint_steps(out)["latest"]
