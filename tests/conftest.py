"""Shared fixtures. MJX jit compiles take tens of seconds on 2 cores: compile once per session."""

import os
import sys

os.environ.setdefault("MPLBACKEND", "Agg")
# No persistent compilation cache: on CPU, jax 0.10.2 aborted the whole test process (a C++ abort in
# compilation_cache.put_executable_and_time) once subprocesses sharing the cache had been SIGKILLed by
# tests/test_crash.py. Compiled functions are shared in-process through session fixtures instead.
sys.path.insert(0, os.path.dirname(__file__))  # tests/plans.py, the synthetic plans

import jax
import pytest

from boxstep_brax import BoxStepEnv, DEFAULT_TASK


@pytest.fixture(scope="session")
def task():
  return DEFAULT_TASK


@pytest.fixture(scope="session")
def env32():
  return BoxStepEnv(DEFAULT_TASK)


@pytest.fixture(scope="session")
def jit_reset_to(env32):
  return jax.jit(env32.reset_to)


@pytest.fixture(scope="session")
def jit_step(env32):
  return jax.jit(env32.step)
