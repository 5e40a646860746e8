"""Where a result came from, recorded beside it: the versions of the stack, and the CPU.

`pip install` takes the newest releases (mujoco-mjx 4.1.0 on 2026-12-18, 4.2.0 on -19), and the 2-core machines
this project is measured on are not always the same kind of CPU. On 2026-12-19 the main job gave the same numbers
with mujoco-mjx 4.1.0 and 4.2.0 on one AMD EPYC, but other ones than on 2026-12-18's machine with 4.1.0 and the
same code (bench/RESULTS.md; our reading, not traced: XLA compiles for the host's instruction set, and training
amplifies the rounding differences). So runs, evaluations, reproductions and benchmarks write both down, and an
evaluation says when its checkpoint was trained on another simulator or autodiff stack.
"""

from __future__ import annotations

import os
import platform
from importlib import metadata
from pathlib import Path

# What shapes a trained policy's numbers: the simulator, the autodiff stack, the trainer's libraries.
PACKAGES = ("mujoco", "mujoco-core", "mujoco-mjx", "jax", "jaxlib", "brax", "flax", "optax", "orbax-checkpoint",
            "numpy", "scipy")
# Of those, the ones whose change alters rollouts themselves (physics and its floating point): a checkpoint
# trained on other versions of these may evaluate differently.
PHYSICS_PACKAGES = ("mujoco", "mujoco-core", "mujoco-mjx", "jax", "jaxlib")


def stack_versions() -> dict[str, str]:
  """{package: version} of `PACKAGES` in this interpreter (None for one not installed), and Python's."""
  out = {"python": platform.python_version()}
  for name in PACKAGES:
    try:
      out[name] = metadata.version(name)
    except metadata.PackageNotFoundError:
      out[name] = None
  return out


def physics_changes(recorded: dict, now: dict | None = None) -> list[str]:
  """'name A -> B' for each of `PHYSICS_PACKAGES` whose version in `recorded` differs from `now` (default:
  this interpreter's); a package `recorded` does not name is not compared."""
  now = stack_versions() if now is None else now
  return [f"{name} {recorded[name]} -> {now.get(name)}" for name in PHYSICS_PACKAGES
          if name in recorded and recorded[name] != now.get(name)]


def cpu_model() -> str:
  """The CPU's model name from /proc/cpuinfo (e.g. 'AMD EPYC'), else what `platform` knows: the same job took
  13 min 24 s on 2026-12-18's 2 cores and 24 min 0 s on 2026-12-19's (an AMD EPYC), so a CPU time needs it."""
  try:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
      if line.startswith("model name"):
        return line.split(":", 1)[1].strip()
  except OSError:
    pass
  return platform.processor() or platform.machine()


def usable_cores() -> int:
  """The cores this process may run on (a container or `taskset` may allow fewer than the machine has)."""
  try:
    return len(os.sched_getaffinity(0))
  except AttributeError:  # not on Linux
    return os.cpu_count() or 1


def cpu_description() -> str:
  """e.g. '2 CPU cores, AMD EPYC': how every result file and benchmark row names the CPU it ran on."""
  return f"{usable_cores()} CPU cores, {cpu_model()}"
