"""Probe: at the states where a guided policy stops, which way does the training loss push its actions?

  python bench/probes/stuck_action_gradient.py RUN CHECKPOINT EVAL_JSON [HORIZON] [EPISODES]

Takes the final states of `boxstep eval --json EVAL_JSON` (box and finger poses, velocities zeroed), rolls
the run's policy out from them for HORIZON control steps in the run's own training env (its reward wrapper
and targets), and prints the policy's action and the descent direction −∂loss/∂action, per axis (x force,
z force, torque) averaged over the first 16 steps. The action perturbation δ is added to the policy's output
(δ = 0: the rollout the trainer differentiates), so this is the signal the closed-loop gradient hands the
policy at those states.
"""
import json
import sys

import jax
import jax.numpy as jp
import numpy as np

jax.config.update("jax_enable_x64", True)
from train import networks  # noqa: E402
from train.checkpoints import load_policy  # noqa: E402
from train.trainer import make_env  # noqa: E402

run, checkpoint, eval_json = sys.argv[1:4]
horizon = int(sys.argv[4]) if len(sys.argv) > 4 else 64
episodes = int(sys.argv[5]) if len(sys.argv) > 5 else 8
params, normalizer, config, plan, epoch = load_policy(run, checkpoint)
env = make_env(plan, config)
policy = networks.make_policy(params, normalizer)
report = json.load(open(eval_json))
x0 = np.zeros((episodes, 12))
x0[:, 0:3] = np.asarray(report["final_box_pose"][:episodes])
x0[:, 3:6] = np.asarray(report["final_finger_pose"][:episodes])


def loss(delta, x):
  def body(state, d):
    action = jp.clip(policy(state.obs) + d, -1.0, 1.0)
    state = env.step(state, action)
    return state, (action, state.reward)
  start = env.reset_to(x)
  _, (actions, rewards) = jax.lax.scan(body, start, delta)
  return -jp.mean(rewards), (actions, start.info["plan_index"])


(values, (actions, index)), grads = jax.jit(jax.vmap(jax.value_and_grad(loss, has_aux=True), in_axes=(None, 0)))(
    jp.zeros((horizon, 3)), jp.asarray(x0))
np.set_printoptions(precision=4, suppress=True)
print(f"{run} checkpoint {checkpoint} (epoch {epoch}), N = {horizon}, transit speed "
      f"{config.relocation_transit_speed}, episode transits {config.episode_transits}")
print("episode | box (x, z, θ) | finger (x, z) | first target index | loss | action (x, z, τ) at t=0 | "
      "−∂loss/∂action, mean of t < 16, ×1e3")
for i in range(episodes):
  print(f"{i} | {x0[i, 0:3]} | {x0[i, 3:5]} | {int(index[i])} | {float(values[i]):.4f} | "
        f"{np.asarray(actions[i, 0])} | {-np.asarray(grads[i, :16]).mean(0) * 1e3}")
g = -np.asarray(grads[:, :16]).mean(1)
print(f"|−∂loss/∂a| over episodes, x force {np.abs(g[:, 0]).mean():.3g}, z force {np.abs(g[:, 1]).mean():.3g}, "
      f"torque {np.abs(g[:, 2]).mean():.3g}")
