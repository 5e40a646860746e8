"""Probe: after N steps from G1 samples, how far is each policy's box ahead of its clock-indexed target?

  python bench/probes/clock_lead.py RUN_A CKPT_A RUN_B CKPT_B [SAMPLES]

Eq. (1)'s plan target starts at the plan state nearest the initial state and moves on one plan state a control
step, whatever the box does. A policy that pushes the box faster than the plan pays the box-to-plan term for
being ahead. Both policies are rolled out in A's env (A's plan, targets and physics) from the same SAMPLES
(default 512) G1 states for A's horizon N; prints the box's x minus its target's x at the end, and how far each
travelled. The target is the row of A's target table at the episode's plan index: exact for a run without
`episode_transits` or `past_goal_hold` (the paper's guided column), whose own per-episode targets it ignores.
"""
import sys

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)
from boxstep_brax.sampler import sample_states  # noqa: E402
from train.checkpoints import load_policy  # noqa: E402
from train.trainer import Trainer  # noqa: E402

run_a, ck_a, run_b, ck_b = sys.argv[1:5]
samples = int(sys.argv[5]) if len(sys.argv) > 5 else 512
pa, _, cfg, plan, ep_a = load_policy(run_a, ck_a)
pb, _, _, _, ep_b = load_policy(run_b, ck_b)
trainer = Trainer(plan, cfg)
env = trainer.env
reward = env
while not hasattr(reward, "target"):  # the plan-conditioned reward wrapper, under any outer wrappers
  reward = reward.env


@jax.jit
def ends(params, x0s):
  """(box pose, target box pose) after N steps from each initial state."""
  policy = trainer.policy_fn(params, None)

  def one(x0):
    def body(s, _):
      return env.step(s, policy(s.obs)), None

    s, _ = jax.lax.scan(body, env.reset_to(x0, forward=False), None, length=cfg.horizon)
    return s.obs[:3], reward.target(s.info["plan_index"])[:3]

  return jax.vmap(one)(x0s)


x0 = sample_states(jax.random.PRNGKey(12345), trainer.regions, trainer.task, "G1", samples)
start_x = np.asarray(x0)[:, 0]
print(f"A = {run_a} {ck_a} (epoch {ep_a}); B = {run_b} {ck_b} (epoch {ep_b}); {samples} G1 samples, "
      f"N = {cfg.horizon} steps")
for name, params in (("A", pa), ("B", pb)):
  box, target = map(np.asarray, ends(params, x0))
  lead = box[:, 0] - target[:, 0]
  print(f"{name}: box x − target x: mean {lead.mean():+.3f} m, median {np.median(lead):+.3f}; ahead by > 5 cm "
        f"{np.mean(lead > 0.05):.0%}, behind by > 5 cm {np.mean(lead < -0.05):.0%}; the box travelled "
        f"{np.mean(box[:, 0] - start_x):+.3f} m, its target {np.mean(target[:, 0] - start_x):+.3f} m (means)")
