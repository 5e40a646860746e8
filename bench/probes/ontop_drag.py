"""Probe: can the finger drag the box along the step from where guided policies stop, on the box's top face?

  python bench/probes/ontop_drag.py [STEPS] [TORQUE_LIMIT] [HOLD_GAIN]

Coulomb's law says yes if the finger presses hard enough: finger-box friction is 1.0 and box-step friction
0.5 (boxstep_brax/task.py), so a downward press F_z and a forward push F_x move the box without the finger
slipping when 0.5 (m g + F_z) < F_x < 1.0 F_z, i.e. for F_z > m g = 9.81 N, below the 25 N force limit.
The policies press 10-14 N there (bench/probes/stuck_action_gradient.py). Pushing high on the box may tip
it instead. This rolls the MJX env (K = 6, float64) out from a box resting on the step just past the edge
with the finger on its top face, under constant forces over a grid of (F_x, F_z) and three finger positions
along the top face, the finger's torque holding it from rolling (−HOLD_GAIN · ω, default 0.05 N m s, clipped at
TORQUE_LIMIT, default the task's), and prints how far the box went, how much it turned, and whether the finger stayed on
the top face with the box. Forward only, no policy: it says what the physics allows a state-feedback policy
to do there without the plan's relocation. The finger is a sphere on a hinge: friction on it turns it, and
only the hinge torque keeps it from rolling, so the task's torque limit bounds what friction can carry
(0.02 N m / 0.05 m = 0.4 N at rest).
"""
import argparse
import dataclasses

import jax
import jax.numpy as jp
import numpy as np

jax.config.update("jax_enable_x64", True)
from boxstep_brax.env import BoxStepEnv, run_policy  # noqa: E402
from boxstep_brax.task import DEFAULT_TASK  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("steps", nargs="?", type=int, default=50, help="control steps of constant force")
parser.add_argument("torque_limit", nargs="?", type=float, default=DEFAULT_TASK.torque_limit, help="N m")
parser.add_argument("hold_gain", nargs="?", type=float, default=0.05, help="N m per rad/s")
args = parser.parse_args()
STEPS, HOLD = args.steps, args.hold_gain
task = dataclasses.replace(DEFAULT_TASK, torque_limit=args.torque_limit)
env = BoxStepEnv(task, solver_iterations=6, float64=True)
box = np.array([task.step_x + task.box_half + 0.04, task.step_height + task.box_half, 0.0])
offsets = [-0.2, 0.0, 0.2]                       # finger x on the top face, from the box centre
pushes = [5.0, 10.0, 15.0, 20.0]                 # F_x (N)
presses = [10.0, 15.0, 20.0, 25.0]               # downward F_z (N)
grid = [(u, fx, fz) for u in offsets for fx in pushes for fz in presses]
x0 = np.zeros((len(grid), 12))
x0[:, 0:3] = box
x0[:, 3] = box[0] + np.array([u for u, _, _ in grid])
x0[:, 4] = box[1] + task.box_half + task.finger_radius
forces = np.array([[fx / task.force_limit, -fz / task.force_limit] for _, fx, fz in grid])


def holding(force):
  return lambda obs: jp.concatenate([force, jp.clip(-HOLD * obs[11:12] / task.torque_limit, -1.0, 1.0)])


@jax.jit
def final(x0, forces):
  return jax.vmap(lambda x, f: run_policy(env, holding(f), env.reset_to(x), STEPS).obs)(x0, forces)


out = np.asarray(final(jp.asarray(x0), jp.asarray(forces)))
seconds = STEPS * task.control_dt
print(f"box from x = {box[0]:.3f} on the step, {seconds:.2f} s of constant force, torque limit "
      f"{task.torque_limit} N m, hold gain {HOLD} N m s (MJX, K = 6, float64)")
print("finger u (m) | F_x (N) | F_z down (N) | box Δx (m) | box Δθ (rad) | finger on top, with the box")
for (u, fx, fz), x in zip(grid, out):
  top = x[1] + task.box_half + task.finger_radius
  relative = (x[3] - x[0]) - u
  on_top = abs(x[4] - top) < 0.02 and abs(x[2]) < 0.1 and abs(x[3] - x[0]) < task.box_half
  print(f"{u:+.1f} | {fx:4.0f} | {fz:4.0f} | {x[0] - box[0]:+.3f} | {x[2]:+.3f} | "
        f"{'yes' if on_top else 'no'} (slid {relative:+.3f} m on the face)")
