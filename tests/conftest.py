"""Shared fixtures. MJX jit compiles take tens of seconds on 2 cores: compile once per session."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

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
