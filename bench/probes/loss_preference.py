"""Probe: does the guided training loss prefer the policy that relocates, or the one that stays on top?

  [A_OVERRIDES="key=value ..."] python bench/probes/loss_preference.py RUN_A CKPT_A RUN_B CKPT_B [BATCH] [DAGGER_BATCHES]

Both runs must share the plan. Both policies are scored by A's training settings (env, targets and loss),
whatever B was trained with; A_OVERRIDES changes those settings first (e.g. `target_catch_up=true`: would that
loss prefer B?), and the printout says so. The training loss of an epoch is the mean N-step loss over a batch drawn by
Algorithm 2 from the current policy: with probability ε a DAgger batch of that policy's states, else G1 or G2
samples. So this probe draws, with A as the current policy, BATCH G1 samples, BATCH G2 samples and
DAGGER_BATCHES DAgger batches of A (and of B), and prints the mean loss (and each eq. (1) term) of A and of B on
each set. Where B's loss is lower on A's own training distribution, the objective, not the optimizer, prefers
B (B need not be within a descent step of A: a lower loss says where descent could lead, not that it does).
Episodes with a non-finite loss are left out of both means (as the trainer does), and counted.
"""
import os
import sys

import jax
import jax.numpy as jp
import numpy as np

jax.config.update("jax_enable_x64", True)
from boxstep_brax.sampler import sample_states  # noqa: E402
from train.checkpoints import load_policy  # noqa: E402
from train.config import TrainConfig  # noqa: E402
from train.reset import dagger_batch  # noqa: E402
from train.trainer import Trainer, plan_fingerprint  # noqa: E402

run_a, ck_a, run_b, ck_b = sys.argv[1:5]
batch = int(sys.argv[5]) if len(sys.argv) > 5 else 128
dagger_batches = int(sys.argv[6]) if len(sys.argv) > 6 else 8
pa, na, cfg_a, plan_a, ep_a = load_policy(run_a, ck_a)
overrides = os.environ.get("A_OVERRIDES", "").split()
if overrides:
  cfg_a = TrainConfig.create(overrides=overrides, **cfg_a.model_dump())
  print(f"A's settings with {' '.join(overrides)}: both policies are scored by that loss, not the one A trained with")
pb, nb, cfg_b, plan_b, ep_b = load_policy(run_b, ck_b)
if plan_fingerprint(plan_a) != plan_fingerprint(plan_b):
  sys.exit("the two runs have different plans: A's loss has other targets than the one B was trained for")
# Both policies are scored by A's trainer (A's loss, targets and batches), so B may come from a run with other
# settings: e.g. the imitation start, trained with relocation transits, asked whether A's own objective prefers it.
other_settings = cfg_a.epoch_settings() != cfg_b.epoch_settings()
trainer = Trainer(plan_a, cfg_a)
task, cfg = trainer.task, cfg_a


@jax.jit
def episode_losses(params, states):
  losses, terms = jax.vmap(trainer._episode_loss, in_axes=(None, None, 0))(params, None, states)
  return losses, terms


@jax.jit
def dagger_states(params, key):
  policy = trainer.policy_fn(params, None)
  g = jp.asarray(trainer.regions.interval("G"))
  return dagger_batch(key, trainer.env.unwrapped, policy, g, cfg.batch_size, task, cfg.dagger_stride,
                      cfg.dagger_rollouts, trainer.sampler)


def phase(states):
  """Where each state is: box on the floor, tilted (pivoting), or flat on the step; finger above the box's
  top face or not (the box is square: its top face is at z_o + half for a resting box of either orientation)."""
  x = np.asarray(states)
  tilted = np.abs(np.sin(2 * x[:, 2])) > 0.2  # away from both resting orientations (0 and 90 degrees)
  on_step = x[:, 1] > task.step_height + task.box_half - 0.02
  box = np.where(tilted, "tilted", np.where(on_step, "on step", "on floor"))
  above = x[:, 4] > x[:, 1] + task.box_half
  return np.char.add(box, np.where(above, ", finger above", ", finger beside"))


def summary(states):
  out = {}
  la, ta = episode_losses(pa, states)
  lb, tb = episode_losses(pb, states)
  ok = np.isfinite(np.asarray(la)) & np.isfinite(np.asarray(lb))
  diff = np.where(ok, np.asarray(la) - np.asarray(lb), 0.0)
  groups = phase(states)
  out["by_phase"] = {g: (int(np.sum(groups == g)), float(diff[groups == g].sum() / max(ok.sum(), 1)))
                     for g in sorted(set(groups))}
  for name, losses, terms in (("A", la, ta), ("B", lb, tb)):
    out[name] = {"loss": float(np.asarray(losses)[ok].mean()),
                 **{k.removeprefix("loss/"): float(np.asarray(v)[ok].mean()) for k, v in terms.items()}}
  out["nonfinite"] = int((~ok).sum())
  out["B_lower"] = float(np.mean(np.asarray(lb)[ok] < np.asarray(la)[ok]))
  return out


key = jax.random.PRNGKey(12345)
sets = {}
for region in ("G1", "G2"):
  key, k = jax.random.split(key)
  sets[f"{region} samples"] = sample_states(k, trainer.regions, task, region, batch)
for name, params in (("A", pa), ("B", pb)):
  rows, kept = [], 0
  for i in range(dagger_batches):
    key, k = jax.random.split(key)
    s, n = dagger_states(params, k)
    rows.append(np.asarray(s))
    kept += int(n)
  sets[f"DAgger of {name} ({kept} of {dagger_batches * cfg.batch_size} rolled out)"] = jp.asarray(np.concatenate(rows))

print(f"A = {run_a} {ck_a} (epoch {ep_a}); B = {run_b} {ck_b} (epoch {ep_b}); N = {cfg.horizon}, "
      f"|B| = {cfg.batch_size}")
if other_settings:
  print("B was trained with other settings than A: both are scored by A's loss, targets and batches")
terms = None
for name, states in sets.items():
  s = summary(states)
  terms = terms or [k for k in s["A"] if k not in ("loss", "total")]
  print(f"\n{name}: {len(states)} states, {s['nonfinite']} non-finite; B's loss lower in {100 * s['B_lower']:.0f} %")
  print("  policy | loss | " + " | ".join(terms))
  for p in ("A", "B"):
    print(f"  {p} | {s[p]['loss']:.4f} | " + " | ".join(f"{s[p][t]:.4f}" for t in terms))
  print("  share of the mean loss difference A − B by where the state is (states, contribution):")
  for g, (n, d) in s["by_phase"].items():
    print(f"    {g}: {n}, {d:+.4f}")
