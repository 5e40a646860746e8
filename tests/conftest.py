"""Shared fixtures. MJX jit compiles take tens of seconds on 2 cores: compile once per session."""

import os
import sys
import tempfile

os.environ.setdefault("MPLBACKEND", "Agg")
# XLA's CPU backend at optimisation level 0 (LLVM's codegen), in this process and in every process a test starts
# (they inherit os.environ; set before JAX starts its backend). Compiling is most of the suite's time and the tests'
# programs run for seconds: a compile takes 14-22 % less, the compiled epoch runs 3.5x slower (bench/RESULTS.md,
# "The test suite at XLA's CPU optimisation level 0"). Results move in the last bits, so a test that compares two
# processes runs both with the flag. The project's own commands compile at XLA's default level.
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
  os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=0").strip()
sys.path.insert(0, os.path.dirname(__file__))  # tests/plans.py, the synthetic plans

import jax
import pytest

# One persistent compilation cache per test run, shared by the xdist workers and the subprocesses the tests
# start (CLI runs, notebook kernels): an epoch function compiles in ~100 s on a CPU core and loads from the
# cache in ~8 s. JAX writes an entry in place, so (1) a size limit is set, which makes JAX take a file lock
# around every read and write (no worker reads an entry another is still writing), and (2) a process that a
# test kills gets a private copy of the cache (`private_cache_env`): an entry it leaves half-written must
# not reach anyone else. (jax 0.10.2 aborts the process that loads a truncated entry.)
COMPILATION_CACHE = os.path.join(tempfile.gettempdir(),
                                 "boxstep-test-jax-cache-" + os.environ.get("PYTEST_XDIST_TESTRUNUID", str(os.getpid())))
os.environ["JAX_COMPILATION_CACHE_DIR"] = COMPILATION_CACHE
os.environ["JAX_COMPILATION_CACHE_MAX_SIZE"] = str(8 << 30)
# By default JAX also hands XLA a folder under the cache's path, which puts the path into every cache key:
# then a private copy of the cache would never hit.
os.environ["JAX_PERSISTENT_CACHE_ENABLE_XLA_CACHES"] = "none"
jax.config.update("jax_compilation_cache_dir", COMPILATION_CACHE)
jax.config.update("jax_compilation_cache_max_size", 8 << 30)
jax.config.update("jax_persistent_cache_enable_xla_caches", "none")


@pytest.fixture
def private_cache_env(tmp_path):
  """os.environ with JAX_COMPILATION_CACHE_DIR at this test's own copy of the shared cache (copied under its
  lock), for a process the test kills."""
  import shutil

  import filelock
  into = tmp_path / "jax-cache"
  os.makedirs(COMPILATION_CACHE, exist_ok=True)
  with filelock.FileLock(os.path.join(COMPILATION_CACHE, ".lockfile")):
    shutil.copytree(COMPILATION_CACHE, into, ignore=shutil.ignore_patterns(".lockfile"))
  return dict(os.environ, JAX_COMPILATION_CACHE_DIR=str(into))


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


# The files that take longest first (the --durations of .ci/run at f55adbd, 2026-12-17: test_train.py's tests
# ~20 min of one worker, test_reproduce.py's ~11): pytest-xdist's loadfile hands files to its workers in collection order, and a
# long file started last keeps one worker busy after the other has run out of work.
SLOW_FILES_FIRST = ("test_train.py", "test_reproduce.py", "test_env.py", "test_notebooks.py", "test_crash.py")


def pytest_collection_modifyitems(items):
  def rank(item):
    name = item.path.name
    return SLOW_FILES_FIRST.index(name) if name in SLOW_FILES_FIRST else len(SLOW_FILES_FIRST)
  items.sort(key=rank)  # stable: within a file, and among the rest, the order stays as collected
