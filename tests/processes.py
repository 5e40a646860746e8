"""Helpers for tests that start a training process and interrupt it."""

from __future__ import annotations

import time

from train import checkpoints


def wait_for_a_checkpoint(proc, run, timeout: float = 600) -> None:
  """Returns once the run directory `run` holds a checkpoint; fails if `proc` ends first or time runs out."""
  deadline = time.time() + timeout
  while not checkpoints.checkpoint_steps(run)["latest"]:
    assert proc.poll() is None, f"the process ended before {run.name}'s first checkpoint"
    assert time.time() < deadline, f"no checkpoint of {run.name} within {timeout} s"
    time.sleep(0.05)
