"""Open-loop probe: from where guided policies stop (box on the step, finger on its top face), can gradient
descent on the guided loss through MJX move the finger round the box to the plan's next contact?

  python bench/probes/openloop_relocation.py [HORIZON] [ITERATIONS] [PLAN] [LEARNING_RATE]

Optimises HORIZON open-loop actions with Adam on the guided loss from that state, side by side for the
plan's relocation as a jump and as a transit round the box (boxstep_brax/guidance.py, 0.5 m/s), and prints
the loss, the gradient norm and where the finger ends. If the finger gets round with the transit, the
gradient through contact carries the relocation and a policy that stays on top fails for other reasons.
"""
import sys
import time

import jax
import jax.numpy as jp
import numpy as np
import optax

jax.config.update("jax_enable_x64", True)
from boxstep_brax.env import BoxStepEnv  # noqa: E402
from boxstep_brax.guidance import guidance_targets  # noqa: E402
from boxstep_brax.loss import GUIDED, loss_terms, nearest_plan_index, weighted_sum  # noqa: E402
from boxstep_brax.plan import load_plan  # noqa: E402
from planners.cmgmp import default_plan  # noqa: E402

N = int(sys.argv[1]) if len(sys.argv) > 1 else 64
ITERS = int(sys.argv[2]) if len(sys.argv) > 2 else 60
plan = load_plan(sys.argv[3]) if len(sys.argv) > 3 and sys.argv[3] != "-" else default_plan().plan
LR = float(sys.argv[4]) if len(sys.argv) > 4 else 0.05
task = plan.task
env = BoxStepEnv(task, solver_iterations=6, float64=True)
goal = jp.asarray(task.goal_pose)
k = int(np.flatnonzero(plan.relocation)[0])
box = plan.box[k - 1]
# Where the guided policies stop: the finger resting on the top face, above the box's centre + 5 cm.
x0 = jp.array([*box, box[0] + 0.05, box[1] + task.box_half + task.finger_radius, 0.0] + [0.0] * 6)
print(f"relocation at plan state {k}: finger {plan.finger[k - 1, :2]} -> {plan.finger[k, :2]}; start {x0[:5]}")


def make_loss(targets):
  targets = jp.asarray(targets)
  i0 = nearest_plan_index(x0, targets, GUIDED)

  def loss(u):
    def body(s, a):
      s = env.step(s, a)
      return s, s.obs
    _, xs = jax.lax.scan(body, env.reset_to(x0), u)
    idx = jp.minimum(i0 + 1 + jp.arange(N), targets.shape[0] - 1)
    terms = jax.vmap(lambda x, i: loss_terms(x, targets[i], goal, GUIDED, task))(xs, idx)
    return jp.mean(weighted_sum(terms, GUIDED)), xs
  return loss, int(i0)


opt = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(LR))
for name, speed in (("jump", 0.0), ("transit 0.5 m/s", 0.5)):
  targets, _ = guidance_targets(plan, speed)
  loss, i0 = make_loss(targets)

  @jax.jit
  def step(u, o, loss=loss):
    (value, xs), g = jax.value_and_grad(loss, has_aux=True)(u)
    updates, o = opt.update(g, o, u)
    return optax.apply_updates(u, updates), o, value, xs, optax.global_norm(g)

  u = jp.zeros((N, 3))
  o = opt.init(u)
  t0 = time.time()
  print(f"{name}: first target index {i0}, target finger at the horizon {targets[min(i0 + N, len(targets) - 1), 3:5]}")
  for it in range(ITERS):
    u, o, value, xs, gn = step(u, o)
    if it % 10 == 0 or it == ITERS - 1:
      xs = np.asarray(xs)
      print(f"  it {it:3d} {time.time() - t0:6.1f}s L {float(value):7.4f} |g| {float(gn):8.2g} finger end "
            f"({xs[-1, 3]:.2f}, {xs[-1, 4]:.2f}), min x {xs[:, 3].min():.2f}, min z {xs[:, 4].min():.2f}; "
            f"box end ({xs[-1, 0]:.2f}, {xs[-1, 1]:.2f})", flush=True)
