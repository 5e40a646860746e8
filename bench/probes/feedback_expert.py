"""Probe: does a PD controller that tracks the guidance targets, with the finger moved round the box at the
relocation instead of teleported, bring the box to the goal from G1 states?

  python bench/probes/feedback_expert.py PLAN [TASK_JSON|-] [EPISODES] [LOOKAHEAD ...] [--taper T]

Why: every guided policy so far stops short of the plan's relocation or loses it (docs/experiments.md). If a
plain feedback controller on the same targets gets the finger round the box and the box to the goal, the
targets are right and the gap is in learning them; if it does not, they are not.

The controller is `train.imitation.tracking_expert`: the tracking baseline's PD law (`eval.baselines`, its gains,
the finger target pressed into the box along the contact normal) on the guided targets with a 0.5 m/s transit
round the box at the relocation (episode transits on), its target either
  LOOKAHEAD 0: the episode's own x_d (nearest target at the start, then one a control step: the guided loss's);
  LOOKAHEAD L: L targets past the plan state nearest to the state at every step (a state feedback),
with the press faded out over the plan's last T targets (--taper; 0: pressed to the end). Episodes from
`boxstep eval`'s G1 states (seed 0), float64, K = 6 solver iterations, 900 control steps (18 s). Defaults:
16 episodes, lookaheads 0 and 8, taper 150.
"""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from boxstep_brax.errors import BoxstepError  # noqa: E402
from boxstep_brax.plan import check_plan_task, load_plan  # noqa: E402
from boxstep_brax.task import load_task_file  # noqa: E402
from eval.evaluate import validation_states  # noqa: E402
from eval.rollout import final_metrics, settling_metrics  # noqa: E402
from train.config import TrainConfig  # noqa: E402
from train.imitation import expert_rollout, tracking_expert  # noqa: E402
from train.trainer import make_env  # noqa: E402

HORIZON = 900
USAGE = __doc__.splitlines()[3].strip()


def main(argv):
  taper = 150
  if "--taper" in argv:
    i = argv.index("--taper")
    try:
      taper = int(argv[i + 1])
    except (IndexError, ValueError):
      raise SystemExit(f"feedback_expert: --taper needs an integer; usage: {USAGE}") from None
    argv = argv[:i] + argv[i + 2:]
  if not argv:
    raise SystemExit(f"usage: {USAGE}")
  try:
    plan = load_plan(argv[0])
    task = load_task_file(argv[1] if len(argv) > 1 and argv[1] != "-" else None)
    check_plan_task(plan, task, where=argv[0])
    episodes = int(argv[2]) if len(argv) > 2 else 16
    lookaheads = [int(v) for v in argv[3:]] or [0, 8]
  except (BoxstepError, ValueError) as e:
    raise SystemExit(f"feedback_expert: {e}") from None
  if episodes < 1 or taper < 0 or any(v < 0 for v in lookaheads):
    raise SystemExit("feedback_expert: EPISODES must be >= 1, LOOKAHEAD and --taper >= 0")
  config = TrainConfig(mode="guided", relocation_transit_speed=0.5, episode_transits=True)
  with jax.enable_x64(True):
    env = make_env(plan, config)
    x0 = validation_states(plan, episodes, 0)
    for lookahead in lookaheads:
      expert = tracking_expert(env, lookahead, taper)
      traj = np.asarray(jax.jit(lambda s: expert_rollout(env, expert, s, HORIZON))(x0))  # noqa: B023
      m = final_metrics(traj[:, -1], task)
      m.update(settling_metrics(np.concatenate([np.asarray(x0)[:, None], traj], 1), task))
      print(f"lookahead {lookahead} taper {taper}: error {m['position_error_mean']:.3f} "
            f"± {m['position_error_std']:.3f} m, median {m['position_error_median']:.3f}, "
            f"success {m['success_rate']:.2f} (at rest {m['success_at_rest_rate']:.2f}), "
            f"boxes {m['end_place_counts']}, fingers {m['finger_place_counts']}", flush=True)


if __name__ == "__main__":
  main(sys.argv[1:])
