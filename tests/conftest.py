"""Shared fixtures. MJX jit compiles take tens of seconds on 2 cores: compile once per session."""

import os
import sys
import tempfile

os.environ.setdefault("MPLBACKEND", "Agg")
# One persistent compilation cache for the session and the subprocesses it starts (CLI and multi-device
# tests): the same MJX programs are then compiled once.
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(tempfile.gettempdir(), "boxstep-jax-cache"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")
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
