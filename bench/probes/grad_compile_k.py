"""What the solver's unrolled Newton iterations K cost a gradient's compile, and what fewer of them do to it.

The program is tests/test_env.py's gradient test: value_and_grad of the mean goal error over a T-step push
(action [0.4, 0, 0]) from the task's start, one jit, at XLA's CPU optimisation level 0 as the tests compile.
Prints the seconds to trace and lower, then to compile as well, and the gradient's push component summed over
the steps (negative: pushing harder brings the box nearer the goal, as it must).

  python bench/probes/grad_compile_k.py K {32|64} T [XLA_FLAGS...]

Measured (2026-12-20, 2 AMD EPYC cores alone, float64, T = 32): K = 6 (the default) 87.9 s in all (about 30 s
of it tracing and lowering), K = 2 72.8 s with the gradient's sign flipped (+1.01 against −1.35), in session 38 by a
draft of this file (the same program); in session 39 by this file, K = 6 84.5 s (29.1 s tracing and lowering),
K = 2 60.6 s, the same gradients to the digits printed. Fewer iterations do not make the suite's gradient tests
much cheaper, and they get the physics wrong (README, "Physics that is right and differentiable").
`--xla_llvm_disable_expensive_passes=true` saved no compile time either (session 38).
"""

import os
import sys
import time

if len(sys.argv) > 4:
  os.environ["XLA_FLAGS"] = " ".join(sys.argv[4:])
os.environ.setdefault("XLA_FLAGS", "--xla_backend_optimization_level=0")
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

import jax  # noqa: E402
import jax.numpy as jp  # noqa: E402
import numpy as np  # noqa: E402

from boxstep_brax import BoxStepEnv  # noqa: E402


def main(k: int, float64: bool, steps: int) -> None:
  with jax.enable_x64(float64):
    env = BoxStepEnv(float64=float64, solver_iterations=k)
    start = env.start_state()

    def loss(actions):
      def body(state, a):
        state = env.step(state, a)
        return state, state.metrics["goal_error"]
      return jp.mean(jax.lax.scan(body, env.reset_to(start), actions)[1])

    actions = jp.tile(jp.array([0.4, 0.0, 0.0]), (steps, 1))
    t0 = time.perf_counter()
    lowered = jax.jit(jax.value_and_grad(loss)).lower(actions)
    t_lower = time.perf_counter() - t0
    compiled = lowered.compile()
    t_all = time.perf_counter() - t0
    value, grad = compiled(actions)
    grad = np.asarray(grad)
  print(f"K={k} float{'64' if float64 else '32'} T={steps}: trace+lower {t_lower:.1f} s, with compile {t_all:.1f} s; "
        f"loss {float(value):.6f}, d/d(push) summed {grad[:, 0].sum():.4g}, |grad| max {np.abs(grad).max():.3g}, "
        f"finite {bool(np.isfinite(grad).all())}", flush=True)


if __name__ == "__main__":
  main(int(sys.argv[1]), sys.argv[2] == "64", int(sys.argv[3]))
