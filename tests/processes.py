"""Helpers for tests that start a training process (and interrupt it)."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from train import checkpoints

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def set_args(settings: dict) -> list[str]:
  """A TrainConfig override dict as `boxstep` command-line arguments: --set KEY=VALUE for each."""
  return [a for key, value in settings.items() for a in ("--set", f"{key}={value}")]


def boxstep_in_a_new_process(*args: str, timeout: float = 1200) -> subprocess.CompletedProcess:
  """`boxstep ARGS` in a process of its own; fails the test unless it exits 0.

  For a run that should share a compile with other tests' runs: the persistent compilation cache's key is the
  lowered program, and JAX lowers an epoch differently after other traces in the same process, so its key
  differs and the cache misses. Measured 2026-12-17 on the test scale's trainers by diffing
  `epoch_fn.lower(...).as_text(debug_info=False)` across processes: the guided epoch lowered after the
  unguided one holds a second copy of jax.random's `_uniform`; the unguided epoch lowered after the guided
  trainer's validation functions (a script in notebook 02's order), extra copies of jnp's `_where` and
  `remainder`; each lowered first in its process, or after `jax.clear_caches()` (as the notebooks do before
  each mode), the text is the same. In CI the cache entries agree: a CLI
  run and `boxstep reproduce`'s pool workers (and its main process, when it trained a group before 2026-12-20)
  write and find the same keys.
  """
  proc = subprocess.run([sys.executable, "-m", "boxstep.cli", *args], cwd=ROOT, capture_output=True, text=True,
                        timeout=timeout)
  assert proc.returncode == 0, f"boxstep {' '.join(args)}: exit {proc.returncode}\n{proc.stderr[-4000:]}"
  return proc


def wait_for_a_checkpoint(proc, run, timeout: float = 600) -> None:
  """Returns once the run directory `run` holds a checkpoint; fails if `proc` ends first or time runs out."""
  deadline = time.time() + timeout
  while not checkpoints.checkpoint_steps(run)["latest"]:
    assert proc.poll() is None, f"the process ended before {run.name}'s first checkpoint"
    assert time.time() < deadline, f"no checkpoint of {run.name} within {timeout} s"
    time.sleep(0.05)
