"""The presets of `boxstep reproduce --scale`: data, printed and saved with the results.

Each scale holds TrainConfig overrides (applied to both modes; `mode` and `seed` are set per run) and the
evaluation settings. Seeds default to `seeds`; `--seeds K` replaces it.

- test:  a smoke test of the whole pipeline for CI.
         One Newton iteration per simulator step instead of 6: it compiles faster, and the physics of sliding
         contact is off at K = 1 (see README, "Physics that is right and differentiable") — its numbers say
         nothing about the method. Its tracking baselines end ~20 m from the goal (20.48 m in the table3.md of a
         `boxstep reproduce --scale test`, 2026-12-18): tracked at K = 1 (float64, 10 settle steps,
         plans/box_step.npz), the box is thrown backwards 145 control steps in, as it meets the
         riser (up to 11.7 m/s; it ends at x = −18.0 m), where at K = 6 it never passes 0.93 m/s and ends 0.035 m
         from the goal (2026-12-18, `run_baselines(plan, solver_iterations=K, settle_steps=10)`).
         Its guided column has the imitation column's transits, so that the two share one compiled trainer (the
         imitation settings and the validation rollout's length are not compiled into an epoch); the unguided
         column ignores them. 6.2 min on 2 idle cores (2026-12-17, `time boxstep reproduce
         --scale test`; 7.6 min with a third trainer for the imitation column); its two trainers log their first
         epoch 95 and 112 s into their runs (metrics.jsonl wall_time), most of it the epoch compile.
- quick: CPU-sized: small batches, 150 epochs; a first look at the gap, not a trained policy. Measured on 2
         idle cores (2026-12-15, with dagger_stride = 8 and the validation rollouts): 10.0 min in all, 9.0 of
         them training; 12.6 min on 2026-12-16 with remat_steps on, on a slower day (13.1 min without); 20.7 min
         on 2026-12-17 with the fifth column below, 16.9 min with its smaller quick version; on 2026-12-19's
         AMD EPYC, about 2× slower per core, 24.5 and 26.6 min in two processes, 15.6 min in three;
         12.3 and 13.4 min on 2026-12-20 with the evaluations during the training, 13.2 min without (bench/RESULTS.md).
         dagger_stride = 8: a DAgger batch of 32 states spans 256 control steps (5 s), so that DAgger reaches
         the states past the riser (train/reset.py).
- cpu:   the same batches, 3000 epochs. Measured (2026-12-15, 2 cores): guided 76 min of training on cores
         shared with a second run, unguided ~0.85 s an epoch alone (~43 min for 3000). Guided training needed
         ~1500 epochs before its policy pivoted the box onto the step; see results/cpu-2026-12-15.
- quick, cpu and paper choose the best checkpoint (the one `reproduce` evaluates) by the final error of a
         750-step validation rollout, the evaluation's own measure and horizon (TrainConfig
         .validation_rollout_steps): timed alone on 2 CPU cores, an 18.6 s compile, then 1.2-1.4 s a
         validation of 16 states.
- paper: GPU-sized: the batch and epochs of a real run, three seeds (Table 3's mean ± std over seeds).

Each scale's `imitation` holds the overrides, on top of its `train`, of Table 3's fifth column: guided training
from the imitation start (train/imitation.py; a deviation from the paper, whose guided column starts from random
weights). Measured at the quick batch (2026-12-16, 2 CPU cores, results/cpu-2026-12-16-imitation-start): 24
iterations take ~7 min; guided APG from the start at a learning rate of 1e-4 (the quick scale's is 1e-3) lost the
task within 30 epochs (while eq. (1) fell), at 1e-5 it kept every validation box at the goal over 100 epochs, its
final error drifting up from a few mm to ~1 cm. So the column trains 100 epochs at 1e-5, and its best checkpoint
(by the 15-s validation, the start included) is the start or an early epoch. The quick scale's column is
smaller, to fit its time (issue 8: 15 min): 16 iterations of 32 episodes (in those runs the best iteration
was the 7th to the 21st) and 25 epochs.
No scale sets `imitation_stop_error` (issue 8's time to solve does; results/cpu-2026-12-18-imitation-stop): on
seeds 0-2 its start validated within 1 mm of the best of all 16 iterations (0.0069, 0.0152, 0.0049 m against
0.0065, 0.0142, 0.0049 m on 64 states) and came ~25-115 s sooner (the iterations it skips), but the quick job
fits issue 8's 15 min on most machines measured (not on 2026-12-20's slowest: 17 min 13 s, the imitation run the
last of the three to end, 975 s after it began; results/cpu-quick-2026-12-20-zen3), so Table 3's column keeps the best-validated start of all iterations (that
evaluation did not measure a gain either way: seed 0's two starts evaluated at 0.0059 m with the stop, 0.0072 m
without, 16 of 16 at the goal). The whole quick job (seed 0) with and without the stop, back to back on 2026-12-21's
machine (bench/RESULTS.md): 19 min 36 s against 20 min 52 s, the same first four columns to the last digit, and
the fifth 0.0059 (as on 2026-12-18) against 0.0040 m (16 of 16 at the goal either way): the 25 epochs of APG after the stopped start
(9 iterations) validated worse than it (0.011-0.032 m against its 0.0069) and the start stayed the best checkpoint,
where after all 16 iterations they validated better (0.0034-0.0062 m; epoch 20 the best). 76 s is not worth a
start that training cannot improve on.

The quick scale's imitation column validates on 64 states (its other columns on 16): the start and the
best checkpoint are chosen by the validation's mean final error, and a policy that leaves one box in 16 off
the goal leaves none of 16 validation states off in 36 % of draws (15/16 to the 16th), of 64 in 2 %.
Measured (2026-12-18, 2 CPU cores, the quick scale's column, seeds 0-2, the best checkpoints on 64 G1 episodes
each; results/cpu-2026-12-18-imitation-validation): with 16 validation states 9 of 192 boxes off the goal, mean
0.139 m over seeds; with 64, 1 of 192, 0.0205 m. The cost on 2 CPU cores (runs a day apart, not side by side):
6.1 s more an iteration alone (the time to the start checkpoint 158.6 → 266.7 s), 30 s over the main job's 16
iterations, which took 13.4 min in all (bench/RESULTS.md).

The paper scale's imitation column rolls out 512 episodes an iteration and validates on 512 states, the cpu
scale's 128 and 256, the quick scale's 32 and 64. Measured at 512 and 512 with the paper scale's training
settings on one H100 (2026-12-21, 3 seeds, each start on the same 1024 G1 episodes;
results/gpu-h100-2026-12-21-time-to-solve): 2 of 3072 boxes off the goal, 0.0128 ± 0.0032 m over seeds, each
start checkpoint 147-185 s after `boxstep train` began, ~5 s an iteration; 128 and 256 (the paper scale's
before) were not run on a GPU.
On CPU (2026-12-20, 2 cores, the quick scale's column with one epoch, seeds 0-2, each start on the same 256 G1
episodes; results/cpu-2026-12-20-imitation-episodes): with 32 and 64, 15 of 768
boxes off the goal, 0.0411 ± 0.0032 m over seeds; with 128 and 256, 3 of 768, 0.0145 ± 0.0076 m, every seed under
the paper's 0.0305. On another machine (session 36, the same folder), whose runs differ: 9 of 768 against 27,
0.0324 ± 0.0095 against 0.0619 ± 0.0331 m, and of the two settings the episodes did more (128 episodes with 64
states: 17 of 768; 32 with 256: 26). The cost on 2 cores: the start checkpoint 2.2-3.2× later (528-927 s against
233-286 s), too much for the quick scale's 15 minutes; on a GPU the wider batches run side by side.
"""

from __future__ import annotations

import copy

from boxstep_brax.errors import BoxstepError

SCALES: dict[str, dict] = {
    "test": {
        "train": {"batch_size": 4, "horizon": 4, "epochs": 4, "validation_size": 4, "validation_every": 2,
                  "checkpoint_every": 2, "solver_iterations": 1, "relocation_transit_speed": 0.5,
                  "episode_transits": True},
        "imitation": {"imitation_iterations": 1, "imitation_episodes": 2, "imitation_steps": 10,
                      "imitation_fit_steps": 5, "validation_rollout_steps": 20},
        "seeds": 1,
        "eval": {"episodes": 2, "horizon": 20, "seed": 0},
        "baseline": {"settle_steps": 10},
        "plan_seed": 0,
        "plan_tries": 4,
        "video": {"every": 2, "width": 320, "height": 180, "fps": 25},
    },
    "quick": {
        "train": {"batch_size": 32, "horizon": 32, "epochs": 150, "validation_size": 16, "validation_every": 10,
                  "checkpoint_every": 25, "dagger_stride": 8, "validation_rollout_steps": 750},
        "imitation": {"imitation_iterations": 16, "imitation_episodes": 32, "relocation_transit_speed": 0.5,
                      "episode_transits": True, "learning_rate": 1e-5, "epochs": 25, "validation_size": 64},
        "seeds": 1,
        "eval": {"episodes": 16, "horizon": 750, "seed": 0},
        "baseline": {"settle_steps": 150},
        "plan_seed": 0,
        "plan_tries": 4,
        "video": {"every": 5, "width": 480, "height": 270, "fps": 10},
    },
    "paper": {
        "train": {"batch_size": 1024, "horizon": 64, "epochs": 1500, "validation_size": 128,
                  "validation_every": 10, "checkpoint_every": 100, "validation_rollout_steps": 750},
        "imitation": {"imitation_iterations": 24, "imitation_episodes": 512, "validation_size": 512,
                      "relocation_transit_speed": 0.5, "episode_transits": True, "learning_rate": 1e-5,
                      "epochs": 100},
        "seeds": 3,
        "eval": {"episodes": 128, "horizon": 750, "seed": 0},
        "baseline": {"settle_steps": 150},
        "plan_seed": 0,
        "plan_tries": 4,
        "video": {"every": 2, "width": 640, "height": 360, "fps": 25},
    },
}

# The quick scale run longer, with the paper scale's imitation column at the episodes and validation states
# that 2 CPU cores can afford (24 iterations of 128 episodes, validated on 256 states:
# results/cpu-2026-12-20-imitation-episodes).
SCALES["cpu"] = dict(copy.deepcopy(SCALES["quick"]),
                     train=dict(SCALES["quick"]["train"], epochs=3000, checkpoint_every=100),
                     imitation=dict(SCALES["paper"]["imitation"], imitation_episodes=128, validation_size=256))


def get_scale(name: str, seeds: int | None = None) -> dict:
  """A deep copy of the preset, with `seeds` replaced when given."""
  if name not in SCALES:
    raise BoxstepError(f"--scale {name!r}: expected one of {', '.join(SCALES)}")
  scale = copy.deepcopy(SCALES[name])
  if seeds is not None:
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
      raise BoxstepError(f"--seeds must be an integer >= 1, got {seeds!r}")
    scale["seeds"] = seeds
  scale["name"] = name
  return scale
