"""jaxlib 0.10's batched LAPACK solves on CPU, run side by side, hung the process at 0 % CPU (boxstep_brax/__init__.py
says why and what avoids it). Four independent batched Cholesky solves of 4096 6×6 systems, the size of MJX's Newton
step at a large batch, in a fresh process that imports boxstep_brax first, as every entry point does. Without the
flag, scripts of this kind hung on this project's 2-core machine in every try (2026-12-18: 5 of 5 with no XLA flag,
two solves twice and four solves three times, this test with boxstep_brax's flag removed among them; 2 more with
--xla_cpu_use_thunk_runtime=false or --xla_cpu_multi_thread_eigen=false), and so did a |B| = 1024 training run in
its first epoch, three times of three (once with --xla_cpu_multi_thread_eigen=false); compiled at XLA's optimisation
level 0 the same script did not hang."""

import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import boxstep_brax  # noqa: F401  (sets XLA_FLAGS before JAX's CPU backend starts)
    import jax
    import jax.numpy as jp
    jax.config.update("jax_enable_x64", True)
    keys = jax.random.split(jax.random.key(0), 8)
    def spd(key):
      a = jax.random.normal(key, (4096, 6, 6))
      return a @ jp.swapaxes(a, -1, -2) + 6 * jp.eye(6)
    mats = [spd(k) for k in keys[:4]]
    rhs = [jax.random.normal(k, (4096, 6)) for k in keys[4:]]
    solve = jax.vmap(lambda m, b: jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(m), b))
    f = jax.jit(lambda ms, bs: [solve(m, b) for m, b in zip(ms, bs)])
    for i in range(20):
      shifted = [b + i for b in rhs]
      out = jax.block_until_ready(f(mats, shifted))
    residual = max(float(jp.abs(m @ x[..., None] - b[..., None]).max()) for m, x, b in zip(mats, out, shifted))
    print("solved", residual)
""")


def test_side_by_side_batched_solves_do_not_hang():
  # No XLA_FLAGS from the suite: boxstep_brax's import must set the flag itself, and the suite's
  # --xla_backend_optimization_level=0 (tests/conftest.py) compiles this script to one that never hung.
  env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
  try:
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=90, env=env)
  except subprocess.TimeoutExpired:
    raise AssertionError("four batched Cholesky solves side by side hung (XLA CPU intra-op pool deadlock)") from None
  assert done.returncode == 0, done.stderr[-2000:]
  assert float(done.stdout.split()[-1]) < 1e-8
