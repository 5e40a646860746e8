"""The differentiable physics step: K Newton iterations unrolled through the warm start.

Reverse-mode gradients through MJX need `opt.iterations = 1` (the solver is a while_loop otherwise), and a
single Newton iteration is wrong physics for sliding contact here: an 8 N push moves the box a few mm
instead of ~0.28 m. Chaining K single-iteration solves, each warm-started from the last acceleration,
converges to the right contact forces while staying a straight-line (differentiable) program.

K is chosen by measurement (CPU, 2026-12-14, against MJX at 100 iterations): a push that slides the box
with the finger dragging along its face is off the converged trajectory by ~1e-2 m/rad after 1 s at K=4 and by <1e-4 at
K=6, where K=8 adds nothing; so K=6.
"""

from __future__ import annotations

import functools

import jax
from mujoco import mjx

DEFAULT_SOLVER_ITERATIONS = 6

# Jitted, so that JAX traces a solver iteration once and reuses its jaxpr (and its jvp, batching and transpose)
# for the other K - 2, and the whole step once for every rollout of a program (an epoch rolls out the batch's
# episodes and, for DAgger, the policy's trajectories). Inside an outer jit these are nested calls: the quick
# scale's guided epoch (2 CPU cores, 2026-12-21) traced in ~25 s instead of ~40, XLA compiled it in the same time
# within noise, and its parameters after 8 epochs were the same to the bit (bench/probes/nested_jit_step.py).
_solve = jax.jit(mjx.solve)


@functools.partial(jax.jit, static_argnums=2)
def unrolled_step(sys: mjx.Model, data: mjx.Data, solver_iterations: int = DEFAULT_SOLVER_ITERATIONS):
  """One simulator step of `data` (ctrl already set) with `solver_iterations` Newton iterations.

  `sys` must have been built with `opt.iterations = 1`; `mjx.forward` runs the first iteration.
  """
  if solver_iterations < 1:
    raise ValueError(f"solver_iterations must be >= 1, got {solver_iterations}")
  data = mjx.forward(sys, data)
  # A Python loop, not a lax.scan: the scan compiles in half the time with the same forward numbers, but
  # its float32 gradient through a push on the box comes out NaN (tests/test_env.py), the loop's does not.
  for _ in range(solver_iterations - 1):
    data = _solve(sys, data.replace(qacc_warmstart=data.qacc))
  return mjx.euler(sys, data)
