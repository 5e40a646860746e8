"""Probe: do the gradients of Algorithm 2's batch kinds agree at a policy, and which way do they point?

  python bench/probes/batch_gradients.py RUN_A CKPT_A [RUN_B CKPT_B] [BATCH]

Algorithm 2 draws one kind of batch an epoch: a DAgger batch of the current policy (probability ε), else G1 or
G2 samples (Algorithm 1). At A's parameters this probe takes each kind's batch-mean gradient of A's loss as the
trainer does (one gradient per episode, the non-finite ones left out; no clipping), from BATCH (default 256)
states of each kind, and prints each gradient's norm, the cosine between each pair of kinds, and, with a policy
B (of the same network, from any run on the same plan), the cosine between each kind's descent direction −g
and θ_B − θ_A: positive where a small step of that kind leads toward B's parameters.
"""
import sys

import jax
import jax.numpy as jp
import numpy as np
from jax.flatten_util import ravel_pytree

jax.config.update("jax_enable_x64", True)
from boxstep_brax.sampler import sample_states  # noqa: E402
from train.checkpoints import load_policy  # noqa: E402
from train.reset import dagger_batch  # noqa: E402
from train.trainer import Trainer, mean_of_finite_episodes, plan_fingerprint  # noqa: E402

args = sys.argv[1:]
batch = int(args.pop()) if len(args) in (3, 5) else 256  # BATCH is the odd argument out
run_a, ck_a, run_b, ck_b = (args + [None, None])[:4]
pa, _, cfg, plan, ep_a = load_policy(run_a, ck_a)
trainer = Trainer(plan, cfg)
pb = None
if run_b is not None:
  pb, _, _, plan_b, ep_b = load_policy(run_b, ck_b)
  if plan_fingerprint(plan_b) != plan_fingerprint(plan):
    sys.exit("the two runs have different plans")


def flat(tree):
  return ravel_pytree(tree)[0]


@jax.jit
def batch_gradient(params, states):
  """(loss, flat gradient, episodes left out) of the batch, as `Trainer._update` takes them (no clipping)."""
  (losses, terms), grads = jax.vmap(jax.value_and_grad(trainer._episode_loss, has_aux=True),
                                    in_axes=(None, None, 0))(params, None, states)
  loss, _, grad, nonfinite = mean_of_finite_episodes(losses, terms, grads)
  return loss, flat(grad), nonfinite


@jax.jit
def dagger_states(params, key):
  policy = trainer.policy_fn(params, None)
  g = jp.asarray(trainer.regions.interval("G"))
  return dagger_batch(key, trainer.env.unwrapped, policy, g, cfg.batch_size, trainer.task, cfg.dagger_stride,
                      cfg.dagger_rollouts, trainer.sampler)


key = jax.random.PRNGKey(2024)
k1, k2, k3 = jax.random.split(key, 3)
kinds = {"G1 samples": sample_states(k1, trainer.regions, trainer.task, "G1", batch),
         "G2 samples": sample_states(k2, trainer.regions, trainer.task, "G2", batch)}
states, kept = dagger_states(pa, k3)
kinds[f"DAgger of A ({int(kept)} of {cfg.batch_size} from the rollout; {batch} used)"] = states[:batch]

print(f"A = {run_a} {ck_a} (epoch {ep_a})" + (f"; B = {run_b} {ck_b} (epoch {ep_b})" if pb is not None else "")
      + f"; N = {cfg.horizon}, {batch} states a kind")
grads = {}
for name, s in kinds.items():
  loss, g, nonfinite = batch_gradient(pa, s)
  grads[name] = np.asarray(g)
  print(f"{name}: loss {float(loss):.4f}, gradient norm {np.linalg.norm(grads[name]):.4g}, "
        f"{int(nonfinite)} episodes left out")
cos = lambda u, v: float(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)))  # noqa: E731
names = list(grads)
for i, a in enumerate(names):
  for b in names[i + 1:]:
    print(f"cosine({a.split(' (')[0]}, {b.split(' (')[0]}) = {cos(grads[a], grads[b]):+.3f}")
if pb is not None:
  toward = np.asarray(flat(pb) - flat(pa))
  print(f"|θ_B − θ_A| = {np.linalg.norm(toward):.4g}, |θ_A| = {np.linalg.norm(np.asarray(flat(pa))):.4g}")
  for name, g in grads.items():
    print(f"cosine(−g of {name.split(' (')[0]}, θ_B − θ_A) = {cos(-g, toward):+.3f}")
