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
