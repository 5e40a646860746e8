"""boxstep_brax: the box-over-a-step task on MuJoCo MJX + Brax (task spec, model, env, plans)."""

import contextlib as _contextlib
import io as _io
import os as _os

# Headless machines (CI, servers) render through EGL; MuJoCo reads this when it is first imported. Where
# there is no libEGL, MUJOCO_GL=egl makes `import mujoco` itself fail (seen on a GPU host), so GL is turned
# off there and the pictures and videos fall back to matplotlib (`render.py`).
if "MUJOCO_GL" not in _os.environ:
  import ctypes.util as _ctypes_util
  _os.environ["MUJOCO_GL"] = "egl" if _ctypes_util.find_library("EGL") else "disable"

# jaxlib 0.10's CPU LAPACK kernels split a large batched triangular solve over XLA's intra-op thread pool and
# wait for the parts from inside a pool thread; when as many such solves run at once as the pool has threads
# (two on a 2-core machine: MJX's Newton solver does a batched Cholesky solve per env step), every thread
# waits and the process hangs at 0 % CPU. Seen at |B| = 1024 (a training run hung in its first epoch, 2026-12-18);
# tests/test_xla_cpu_deadlock.py holds a four-solve reproducer. With XLA's concurrency-optimised scheduler off,
# the reproducer and that run never hung on 2 cores (bench/RESULTS.md); that the scheduler is what puts the solves
# side by side is our reading, not traced. It must be set before JAX's CPU backend starts, so it goes here, where
# every entry point imports first; a user's own setting of the flag wins.
_DEADLOCK_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler"
if _DEADLOCK_FLAG.lstrip("-") not in _os.environ.get("XLA_FLAGS", ""):
  _os.environ["XLA_FLAGS"] = (_os.environ.get("XLA_FLAGS", "") + f" {_DEADLOCK_FLAG}=false").strip()

# mujoco.mjx prints "Failed to import warp" on stdout when the optional Warp backend is absent; that
# would pollute machine-readable output (`boxstep info --json`), so its import is kept quiet.
with _contextlib.redirect_stdout(_io.StringIO()):
  from mujoco import mjx as _mjx  # noqa: F401

from brax import envs as _envs

from boxstep_brax.env import ACTION_SIZE, STATE_SIZE, BoxStepEnv
from boxstep_brax.errors import BoxstepError, PlanFileError, TaskSpecError
from boxstep_brax.loss import GUIDED, UNGUIDED, LossWeights
from boxstep_brax.plan import Plan, load_plan, save_plan
from boxstep_brax.reward import PlanRewardWrapper
from boxstep_brax.sampler import SamplerConfig, sample_states, sampling_regions
from boxstep_brax.task import DEFAULT_TASK, TaskSpec

ENV_NAME = "box_step"
_envs.register_environment(ENV_NAME, BoxStepEnv)

__all__ = ["ACTION_SIZE", "STATE_SIZE", "BoxStepEnv", "BoxstepError", "PlanFileError", "TaskSpecError",
           "GUIDED", "UNGUIDED", "LossWeights", "Plan", "load_plan", "save_plan", "PlanRewardWrapper",
           "SamplerConfig", "sample_states", "sampling_regions", "DEFAULT_TASK", "TaskSpec", "ENV_NAME"]
