"""Open-loop probe: can gradient descent on the guided loss, through MJX, find a pivot from a stuck riser state?

  python bench/probes/openloop_pivot.py [HORIZON] [ITERATIONS] [PLAN]

From the box at rest against the riser (finger low on its back face), optimises HORIZON open-loop actions
with Adam on the guided loss (target: the plan from the nearest plan state on), for four weight variants
side by side (w_og, w_oo, w_mm, w_ov), and prints the loss, the gradient norm and where the box ends.
If the box tilts, the gradient through contact carries the pivot, and a policy that fails to pivot fails
for other reasons (its training states, its training time). Run 2026-12-15 (CPU, HORIZON 32): every
variant tilted the box 0.24-0.98 rad within 20 iterations.
"""
import sys, time, numpy as np, jax, jax.numpy as jp, optax
jax.config.update("jax_enable_x64", True)
from boxstep_brax.env import BoxStepEnv
from boxstep_brax.plan import load_plan
from planners.cmgmp import plan_motion
from boxstep_brax.loss import GUIDED, loss_terms, nearest_plan_index
N = int(sys.argv[1]) if len(sys.argv) > 1 else 32
iters = int(sys.argv[2]) if len(sys.argv) > 2 else 60
plan = load_plan(sys.argv[3]) if len(sys.argv) > 3 else plan_motion(seed=0).plan
task = plan.task
env = BoxStepEnv(task, solver_iterations=6, float64=True)
configs = jp.concatenate([jp.asarray(plan.box), jp.asarray(plan.finger)], 1)
goal = jp.asarray(task.goal_pose)
# The box at rest against the riser, the finger touching its back face 5 cm above its centre.
a = task.box_half
x0 = jp.array([task.step_x - a, a, 0.0, task.step_x - 2 * a - task.finger_radius, a + 0.05, 0.0] + [0.0] * 6)
i0 = nearest_plan_index(x0, configs, GUIDED)
print("start index", int(i0), configs[i0])
# variants: (w_og, w_oo, w_mm, w_ov)
W = jp.array([[1, 25, 2, 0.125], [0, 25, 2, 0.125], [0, 25, 20, 0.125], [0, 25, 100, 0.125]], float)
def traj_loss(u, w):
  def body(s, a):
    s = env.step(s, a)
    return s, s.obs
  _, xs = jax.lax.scan(body, env.reset_to(x0), u)
  idx = jp.minimum(i0 + 1 + jp.arange(N), configs.shape[0] - 1)
  t = jax.vmap(lambda x, k: loss_terms(x, configs[k], goal, GUIDED, task))(xs, idx)
  L = w[0]*t.og + w[1]*t.oo + w[2]*t.mm + w[3]*t.ov
  return jp.mean(L), xs
opt = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(0.05))
@jax.jit
def step(u, o, w):
  (l, xs), g = jax.value_and_grad(traj_loss, has_aux=True)(u, w)
  upd, o = opt.update(g, o, u)
  return optax.apply_updates(u, upd), o, l, xs, optax.global_norm(g)
vstep = jax.jit(jax.vmap(step))
u = jp.tile(jp.array([0.3, 0.0, 0.0]), (len(W), N, 1))
o = jax.vmap(opt.init)(u)
t0 = time.time()
for it in range(iters):
  u, o, l, xs, gn = vstep(u, o, W)
  if it % 10 == 0 or it == iters - 1:
    xs = np.asarray(xs)
    print(f"it {it:3d} {time.time()-t0:6.1f}s", " | ".join(
      f"L {float(l[v]):6.3f} |g| {float(gn[v]):8.2g} box_end ({xs[v,-1,0]:.2f},{xs[v,-1,1]:.2f},{xs[v,-1,2]:+.2f}) fz {xs[v,-1,4]:.2f}" for v in range(len(W))), flush=True)
print("target end", configs[min(int(i0)+N, configs.shape[0]-1)])
