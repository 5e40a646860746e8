"""The trainer's typed configuration: the paper's defaults, validated on construction.

A config comes from defaults, then an optional YAML/JSON file, then `--set key=value` overrides; every
value is checked (types, ranges, unknown keys) and a problem raises `BoxstepError` naming the key.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

import pydantic
import yaml

from boxstep_brax.errors import BoxstepError


# Settings that change how long a run goes and what it saves, not what an epoch computes: trainers that differ
# only in these share compiled functions, and `--resume` may change them (a run stopped by its time budget
# continues with a new one).
RUN_ONLY_FIELDS = frozenset({"epochs", "checkpoint_every", "keep_checkpoints", "validation_every",
                             "max_nonfinite_in_a_row", "time_budget_s"})


# Settings only the guided loss reads: unguided, the trainer leaves them at the env's defaults (`make_env`) and
# trainers that differ only in them share compiled functions (`epoch_settings`).
GUIDED_ONLY_FIELDS = frozenset({"guided_w_og", "guided_w_ov", "relocation_transit_speed", "episode_transits",
                                "relocation_gate", "transit_finger_weight", "past_goal_hold", "target_catch_up"})


# Settings of the imitation start (train/imitation.py): they decide the parameters epoch 0 starts from, not what
# an epoch computes, so trainers that differ only in them share compiled functions; `--resume` refuses a change.
IMITATION_FIELDS = frozenset({"imitation_iterations", "imitation_episodes", "imitation_steps",
                              "imitation_lookahead", "imitation_press_taper", "imitation_fit_steps",
                              "imitation_stop_error"})


# Settings added after runs had been saved, and what those runs did (they tracked the plan's relocations as
# instant jumps): a default that changes later must not change what an old run reads as.
SAVED_BEFORE_ADDED: dict[str, Any] = {"relocation_transit_speed": 0.0, "episode_transits": False,
                                      "validation_rollout_steps": 0, "relocation_gate": 0.0,
                                      "lr_warmup_epochs": 0, "hidden_sizes": (32, 16, 8),
                                      "episode_grad_clip": 0.0, "remat_steps": False,
                                      "transit_finger_weight": 1.0, "g2_overhang": False,
                                      "goal_band": 0.0, "g_past_goal": 0.0,
                                      "past_goal_hold": False, "target_catch_up": False, "guided_w_ov": 0.125,
                                      "imitation_iterations": 0,
                                      "imitation_stop_error": None, "batch_draw_device": "training"}


class TrainConfig(pydantic.BaseModel):
  model_config = pydantic.ConfigDict(extra="forbid", frozen=True, strict=False)

  mode: Literal["guided", "unguided"] = "guided"
  # Algorithm 2: |B| initial states per epoch, each simulated for N control steps.
  batch_size: int = pydantic.Field(64, ge=1)
  horizon: int = pydantic.Field(32, ge=1)
  epochs: int = pydantic.Field(300, ge=1)
  # ε: the probability of a DAgger epoch (paper: 62.5 %).
  dagger_prob: float = pydantic.Field(0.625, ge=0.0, le=1.0)
  # A DAgger batch: `dagger_rollouts` rollouts of |B|/rollouts·stride steps, every `dagger_stride`-th state
  # kept (both 1 in the paper; see train/reset.py for when to change them). On a GPU the paper's one rollout is
  # most of an epoch (an H100 at |B| = 1024, N = 32: 2.9 s against 0.6 s with 32 rollouts; bench/RESULTS.md).
  dagger_stride: int = pydantic.Field(1, ge=1)
  dagger_rollouts: int = pydantic.Field(1, ge=1)
  # Algorithm 1 on the step: the finger above the top face with this probability, else behind the rear face
  # (paper 5.1 allows both; 0.5 weighs them alike). A top-face sample's nearest plan state is on the push
  # along the step, whose finger target is behind the box: boxstep_brax/guidance.py says why that hurts.
  top_contact_prob: float = pydantic.Field(0.5, ge=0.0, le=1.0)
  # Algorithm 1's G2 from the riser (step_x ≤ x_o) instead of from the first box position wholly on the step
  # (step_x + a): the boxes whose rear still overhangs the floor, where the plan's roll leaves the box and its
  # finger relocates (boxstep_brax/sampler.py). Off by default, the reading of every run before it; the paper
  # "partitions" G into G1 and G2 without saying where. Tried once (CPU, warm start, 3649 epochs): no
  # relocation and ~10³× larger gradient norms (results/cpu-2026-12-16-finger-friction).
  g2_overhang: bool = False
  # > 0: half of the G2 batches draw the box from the last `goal_band` metres of G2 only (the plan's goal end),
  # the other half from all of G2. 0 (the paper's G2, the default): all of G2. Why: the relocating policies push
  # the box along the step and never stop it (results/cpu-2026-12-16-goal-band: from G2 states all 64 boxes end
  # past the goal, at 15 s); a uniform G2 puts few states where the target comes to rest within a horizon.
  # Tried once (CPU, a continuation, 0.3 m): no measurable effect, the boxes from G2 ended as far past.
  goal_band: float = pydantic.Field(0.0, ge=0.0, allow_inf_nan=False)
  # > 0: G and G2 reach this many metres past the plan's last box position (the goal), as far as the step
  # goes; the DAgger trimming (Algorithm 3) then cuts a rollout only beyond it. 0 (the paper's G, the convex
  # hull of the plan's boxes; the default): no state past the goal is ever trained on, so a policy that
  # pushes a box through the goal has never been told to stop there (results/cpu-2026-12-16-goal-band).
  # Validation and evaluation keep the paper's G1. Tried on CPU (continuations of one policy): from G2, 0.5 (two
  # seeds) and 1.0 brought the boxes to 0.21-0.24 and 0.25 m from the goal against 0.83 m without, still
  # creeping past it; the past-goal states' loss cannot be removed (a finger cannot pull the box back), and from
  # G1 no run kept the start's progress. Off by default.
  g_past_goal: float = pydantic.Field(0.0, ge=0.0, allow_inf_nan=False)
  # Guided: an episode whose box starts past the goal (only `g_past_goal` > 0 makes such training states)
  # targets the plan's states moved along x to where its box starts, holding the box there, instead of the goal
  # (reward.PlanRewardWrapper). Why: with the goal as their target those states carry a loss no action removes
  # (a finger cannot pull the box back) and share the clipped gradient with the rest. Off by default: tried on CPU
  # (continuations, g_past_goal 0.5 and 1.0, one seed each) it stopped the boxes from G2 worse, 0.30 and 0.34 m
  # from the goal against 0.21 and 0.25 m with the goal as target; that loss's gradient (push less) was doing the
  # stopping (results/cpu-2026-12-16-past-goal-hold).
  past_goal_hold: bool = False
  # Guided: the plan index moves on to where the box is along the plan when the box runs ahead of the clock
  # (reward.PlanRewardWrapper, `target_catch_up`); off (the paper's reading), the target advances one plan state a
  # control step and a box ahead of it is charged for the lead. Why: on the floor batches the guided loss scores
  # the imitation start, which solves the task, 6-10x worse than the guided column's best checkpoints, almost all
  # of it for running ahead of the plan (results/gpu-h100-2026-12-22-paper-partial). Off by default: with it the
  # loss prefers the imitation start, but from random weights (CPU, quick settings, 2 seeds) every box still ended
  # at the riser, and from the imitation start at lr 1e-4 the boxes still left the goal, the box-velocity term
  # now preferring a slower box (results/cpu-2026-12-22-target-catch-up).
  target_catch_up: bool = False
  learning_rate: float = pydantic.Field(1e-3, gt=0.0)
  lr_schedule: Literal["constant", "cosine"] = "constant"
  # > 0: the learning rate ramps linearly from 0 over this many epochs first (then the schedule above,
  # from its start). For warm starts (`--init-from`), whose fresh Adam would otherwise jolt the policy:
  # measured from a relocating checkpoint, 200 epochs of warmup kept it near its start for ~50 epochs, against
  # under 10 without (results/cpu-2026-12-15, "Why the relocation is unlearnt").
  lr_warmup_epochs: int = pydantic.Field(0, ge=0)
  grad_clip: float = pydantic.Field(1.0, gt=0.0)
  # > 0: each episode's gradient is clipped to this global norm before the batch mean (grad_clip then clips
  # the mean). 0 (the paper's): the plain mean of Algorithm 2. Why: on a relocating policy's own DAgger
  # batches, the few episodes with the box tilted on the step edge carry most of the loss and set the
  # gradient (results/cpu-2026-12-15, "Why the relocation is unlearnt"); clipped, each episode counts
  # at most this much.
  episode_grad_clip: float = pydantic.Field(0.0, ge=0.0, allow_inf_nan=False)
  # Table 2's MLP: random weights and biases, then multiplied by this (paper 5.1).
  init_scale: float = pydantic.Field(1.0, gt=0.0)
  # The MLP's hidden layer widths: Table 2's (32, 16, 8) by default. Others are a deviation from the paper,
  # there to test whether 1107 parameters are what keeps a policy from holding the pivot and the relocation
  # at once (results/cpu-2026-12-15, "Why the relocation is unlearnt").
  hidden_sizes: tuple[pydantic.PositiveInt, ...] = pydantic.Field((32, 16, 8), min_length=1, max_length=8)
  normalize_observations: bool = False
  # Eq. (1): the guided preset's goal weight (the paper lists none: 0; see loss.GUIDED_W_OG).
  guided_w_og: float = pydantic.Field(0.0, ge=0.0)
  # Eq. (1): the guided preset's box-velocity weight (the paper's 1/8; the test holds it to loss.GUIDED). With
  # target_catch_up, 0 kept the imitation start's boxes at the goal where 1/8 walked them off; from random weights
  # it did not solve the task (results/cpu-2026-12-25-box-velocity-weight).
  guided_w_ov: float = pydantic.Field(0.125, ge=0.0, allow_inf_nan=False)
  # Guided targets: > 0, the finger target travels round the box at this speed (m/s) at each plan relocation
  # while the box target holds (boxstep_brax/guidance.py); 0 (the paper's reading) tracks the plan's instant
  # jump as it stands (0.5 m/s takes the 0.8 m round the box's top in 1.6 s). Off by default: in the runs that tried 0.5 (results/cpu-2026-12-15, "A plan with one
  # relocation") the policy still did not get round the box.
  relocation_transit_speed: float = pydantic.Field(0.0, ge=0.0, allow_inf_nan=False)
  # With a transit speed: an episode whose finger would pass through the box to reach its first target (a
  # top-face sample on the step, whose nearest plan state has the finger behind the box) starts with a
  # transit of its own round the box (guidance.episode_transit). Off by default: in the one run that tried it
  # (warm-started, CPU; results/cpu-2026-12-15, last section) 7 of 16 episodes got the finger behind the box
  # at one checkpoint and none 1430 epochs later; none reached the goal.
  episode_transits: bool = False
  # > 0: the guided target waits at the last plan state before each relocation until the box is within this
  # distance of the plan's box there (reward.PlanRewardWrapper.next_info); 0 (the paper's reading): the target
  # advances one plan state a control step regardless. Why: a probe of the loss at a relocating policy's own
  # DAgger states (bench/probes/loss_preference.py) found its loss above a non-relocating policy's on the
  # tilted (pivoting) states alone, where a pivot behind the plan's pace meets a finger target that has left.
  # Off by default: warm-started from that policy, 1842 epochs with a gate of 0.05 ended no better than
  # without (1.433 against 1.424 m; results/cpu-2026-12-15, "Why the relocation is unlearnt").
  relocation_gate: float = pydantic.Field(0.0, ge=0.0, allow_inf_nan=False)
  # With a transit speed: w_mm is multiplied by this at the targets of a transit (the plan's relocations, an
  # episode's own), 1 (the paper's weights) elsewhere and by default. Why: on a transit the box target holds
  # still and the finger term alone says where to go, and at w_oo = 25 against w_mm = 2 a finger pressing the
  # box still on the step costs less than one that leaves it (reward.PlanRewardWrapper.weighted_loss).
  # Off by default: on an H100 at |B| = 1024, warm-started from the pivoting policy, 3 and 10 gave no relocation
  # on the step in ~240 epochs and less stable runs than 1 (results/gpu-h100-2026-12-16-transit-weight).
  transit_finger_weight: float = pydantic.Field(1.0, ge=1.0, allow_inf_nan=False)
  # > 0: before epoch 0, the policy is fitted by that many DAgger iterations to a PD controller that tracks the
  # guided targets (train/imitation.py), instead of starting from scaled random weights (the paper's start,
  # 0). A deviation from the paper, for guided mode with transits (relocation_transit_speed > 0): a PD law on
  # these targets gets every G1 box to the goal (bench/probes/feedback_expert.py) where guided APG from random
  # weights never learnt the relocation. Each iteration rolls out `imitation_episodes` Algorithm 1 states (half
  # G1, half G2) for `imitation_steps` control steps; the expert aims `imitation_lookahead` targets past the
  # plan state nearest to the state (a state feedback, as the policy is) and fades its press out over the
  # plan's last `imitation_press_taper` targets (so that it stops the box at the goal); `imitation_fit_steps`
  # Adam steps an iteration fit the policy to all the labelled states so far. Measured (CPU, 3 seeds, 24
  # iterations, 64 G1 episodes each; results/cpu-2026-12-16-imitation-start): 0.0253 ± 0.0139 m, 98.4 % at the
  # goal and at rest. 128 episodes an iteration with 256 validation states (changed together) lost fewer boxes
  # than 32 with 64 (CPU, the quick scale's column, 3 seeds, each start on 256 G1 episodes;
  # results/cpu-2026-12-20-imitation-episodes): 3 of 768 off the goal (0.0145 ± 0.0076 m) against 15 (0.0411 ±
  # 0.0032 m), and 9 against 27 on another machine, where 128 episodes with 64 states lost 17 and 32 with 256
  # lost 26; the start 2.2-3.2× later on 2 cores. The start is saved as the run's `start` checkpoint and is
  # its best until an epoch beats it.
  # The start is chosen by the validation rollouts' final error, so this needs validation_rollout_steps > 0.
  imitation_iterations: int = pydantic.Field(0, ge=0)
  imitation_episodes: int = pydantic.Field(64, ge=2)
  imitation_steps: int = pydantic.Field(900, ge=1)
  imitation_lookahead: int = pydantic.Field(8, ge=0)
  imitation_press_taper: int = pydantic.Field(150, ge=0)
  imitation_fit_steps: int = pydantic.Field(2000, ge=1)
  # A validation final error (m) at or under which the imitation stops: the first iteration that reaches it is the
  # start, and the iterations left are not run. None: all `imitation_iterations` run and the best-validated one is
  # the start. Why: the start is what a run waits for before its first epoch (time-to-solve, issue 8), and
  # iterations after one that already brings the validation boxes to the goal cost time for a start that is at
  # best a few millimetres better. Measured (CPU, the quick scale's fifth column, seed 0, back to back;
  # results/cpu-2026-12-18-imitation-stop): at 0.0305, 9 of 16 iterations ran and the start checkpoint came after
  # 193.8 s against 299.3 s, evaluating at 0.0059 m against 0.0072 m.
  imitation_stop_error: float | None = pydantic.Field(None, gt=0.0, allow_inf_nan=False)
  # Physics. float64 by default: in float32, MJX's gradients through a box landing on the floor with a
  # sideways velocity (as Algorithm 1's lifted samples do) come out NaN; in float64 they are finite.
  solver_iterations: int = pydantic.Field(6, ge=1)
  float64: bool = True
  # True (the default): `jax.checkpoint` on each control step of a training rollout, so the backward pass
  # recomputes the step's solver iterations from its start state instead of keeping them: the same gradient
  # (tests/test_remat.py) for less memory and twice the forward pass, which costs less than storing the
  # intermediates. Measured with it against without (bench/RESULTS.md): on 2 CPU cores a 1.16x faster epoch at
  # |B| = 64 with 23x less memory, a compile as long (112-139 s with it, 130-135 s without, two runs each of
  # bench/compile_bench.py on one core) and the main job 2 % faster; on an H100 at |B| = 8192, N = 32, 2 %
  # faster with 24x less memory; on an H200 |B| = 16384 runs with it (4.8 GB) and not without (107 GiB).
  # False: the stored forward pass (the default until session 12; a run saved before the setting existed
  # reads as False). A `--resume` may change it.
  remat_steps: bool = True
  # Where each epoch's batch of initial states is drawn (Algorithm 2's DAgger rollout or Algorithm 1's samples).
  # "training": on the training devices, as one program with the gradient step. "cpu": on the host's CPU, its
  # states then copied to the training devices. "auto" (the default): "cpu" when training on an accelerator,
  # else "training". Why: the paper's DAgger trajectory is one environment stepped |B| times, at batch one a
  # chain of small kernels that a GPU launches one by one: on an H200 (2026-12-21) a DAgger epoch at |B| = 1024
  # took 3.3 s against 1.05 s for a sampled one, while 2 CPU cores here step the same 1024-step rollout in
  # 0.30-0.64 s (bench/probes/dagger_rollout_flags.py; not yet timed on a GPU host: bench/gpu_draw_device.sh).
  # The draw is the same function on either device; only float rounding differs. A `--resume` may change it.
  batch_draw_device: Literal["auto", "training", "cpu"] = "auto"
  # Validation on fixed G1 states every `validation_every` epochs.
  validation_every: int = pydantic.Field(10, ge=1)
  validation_size: int = pydantic.Field(32, ge=1)
  # > 0: each validation also rolls the validation states out for this many control steps (forward only)
  # and logs the mean final distance of the box to the goal (`validation_final_error`) and the share under the
  # goal threshold (`validation_success`); the best checkpoint is then the one with the least final error.
  # 0: the best is the least validation loss. Why: the loss over N steps sees an episode's first N·dt
  # seconds only; in the episode-transit run (results/cpu-2026-12-15) the best-by-loss checkpoint relocated
  # the finger in none of 16 episodes, an earlier one in 7. Resume refuses a change (the best would mean
  # something else).
  validation_rollout_steps: int = pydantic.Field(0, ge=0)
  # Checkpoints every `checkpoint_every` epochs and at the end; the last `keep_checkpoints` are kept, and
  # the best (`best_metric`).
  checkpoint_every: int = pydantic.Field(25, ge=1)
  keep_checkpoints: int = pydantic.Field(3, ge=1)
  # A non-finite loss or gradient skips the update; this many in a row stop the run.
  max_nonfinite_in_a_row: int = pydantic.Field(20, ge=1)
  # Wall-clock budget for the epochs (compilation included): the run stops after the epoch that crosses it,
  # validated and checkpointed as a finished run is. None: no budget, `epochs` decides.
  time_budget_s: float | None = pydantic.Field(None, gt=0.0)
  seed: int = 0

  @classmethod
  def create(cls, file: str | Path | None = None, overrides: list[str] | None = None,
             **fields: Any) -> "TrainConfig":
    """Defaults < file < fields < `key=value` overrides."""
    values: dict[str, Any] = {}
    if file is not None:
      values.update(_read_file(Path(file)))
    values.update(fields)
    for item in overrides or []:
      key, sep, raw = item.partition("=")
      if not sep or not key:
        raise BoxstepError(f"--set {item!r}: expected key=value")
      if key not in cls.model_fields:
        raise BoxstepError(f"--set {key!r}: unknown config key (known: {', '.join(cls.model_fields)})")
      try:
        values[key] = yaml.safe_load(raw) if raw else raw
      except yaml.YAMLError as e:
        raise BoxstepError(f"--set {key!r}: value {raw!r} is not valid YAML ({type(e).__name__})") from None
    return cls.validated(values)

  @classmethod
  def validated(cls, values: dict[str, Any]) -> "TrainConfig":
    try:
      return cls(**values)
    except pydantic.ValidationError as e:
      first = e.errors()[0]
      where = ".".join(str(p) for p in first["loc"]) or "config"
      got = first.get("input")
      if first["type"] == "extra_forbidden":
        raise BoxstepError(f"config: unknown key {where!r}") from None
      if not first["loc"]:  # a check across fields: its message names them
        raise BoxstepError(f"config: {first['msg'].removeprefix('Value error, ')}") from None
      raise BoxstepError(f"config: {where}={got!r}: {first['msg']}") from None

  @pydantic.model_validator(mode="after")
  def _rollouts_divide_the_batch(self):
    if self.batch_size % self.dagger_rollouts:
      raise ValueError(f"dagger_rollouts={self.dagger_rollouts} must divide batch_size={self.batch_size}")
    return self

  @pydantic.model_validator(mode="after")
  def _episode_transits_need_a_speed(self):
    if self.episode_transits and self.relocation_transit_speed <= 0:
      raise ValueError("episode_transits needs relocation_transit_speed > 0 (the speed the finger target "
                       "travels at)")
    return self

  @pydantic.model_validator(mode="after")
  def _transit_weight_needs_a_transit(self):
    if self.transit_finger_weight != 1 and self.relocation_transit_speed <= 0:
      raise ValueError("transit_finger_weight needs relocation_transit_speed > 0 (without transits there is "
                       "no transit to weight)")
    return self

  @pydantic.model_validator(mode="after")
  def _imitation_needs_guided_transits(self):
    if self.imitation_iterations:
      if self.mode != "guided":
        raise ValueError("imitation_iterations needs mode guided (its expert tracks the plan's targets)")
      if self.relocation_transit_speed <= 0:
        raise ValueError("imitation_iterations needs relocation_transit_speed > 0 (its expert moves the finger "
                         "round the box at a relocation)")
      if self.normalize_observations:
        raise ValueError("imitation_iterations needs normalize_observations false (the imitation fits a policy "
                         "on the raw state)")
      if self.imitation_episodes % 2:
        raise ValueError(f"imitation_episodes={self.imitation_episodes} must be even (half G1, half G2)")
      if not self.validation_rollout_steps:
        raise ValueError("imitation_iterations needs validation_rollout_steps > 0 (the start is the iteration "
                         "whose validation rollouts end nearest the goal; 750 is the evaluation's 15 s)")
    elif self.imitation_stop_error is not None:
      raise ValueError("imitation_stop_error needs imitation_iterations > 0 (it stops the imitation start's "
                       "iterations); with imitation_iterations=0, set imitation_stop_error=null too")
    return self

  @classmethod
  def saved(cls, values: dict[str, Any]) -> "TrainConfig":
    """A run directory's config.json: a key it lacks takes the value that setting had before it existed
    (SAVED_BEFORE_ADDED), not today's default, so an older run resumes and reads as it was trained."""
    return cls.validated({**SAVED_BEFORE_ADDED, **values})

  @property
  def best_metric(self) -> str:
    """The validation figure the best checkpoint minimises (a metrics.jsonl key)."""
    return "validation_final_error" if self.validation_rollout_steps else "validation_loss"

  def resume_settings(self) -> dict[str, Any]:
    """What `--resume` refuses to change: the epoch settings and what the best checkpoint is chosen by, less
    how the gradient is computed (remat_steps) and where the batch is drawn (batch_draw_device), which do not
    change their values."""
    settings = {**self.epoch_settings(), "validation_rollout_steps": self.validation_rollout_steps,
                **{k: getattr(self, k) for k in sorted(IMITATION_FIELDS)}}
    del settings["remat_steps"], settings["batch_draw_device"]
    return settings

  def epoch_settings(self) -> dict[str, Any]:
    """The settings an epoch computes from: trainers that agree on these share compiled functions. Left
    out: RUN_ONLY_FIELDS (but a cosine schedule decays over `epochs`, so it stays), the validation rollout's
    length (its own compiled function), IMITATION_FIELDS (the start, not the epoch) and, in unguided mode,
    GUIDED_ONLY_FIELDS."""
    skip = set(RUN_ONLY_FIELDS) | {"validation_rollout_steps"} | IMITATION_FIELDS
    if self.lr_schedule == "cosine":
      skip.discard("epochs")
    if self.mode == "unguided":
      skip.update(GUIDED_ONLY_FIELDS)
    return {k: v for k, v in self.model_dump().items() if k not in skip}

  def to_json(self) -> str:
    return json.dumps(self.model_dump(), indent=2, sort_keys=True)


def _read_file(path: Path) -> dict[str, Any]:
  if not path.is_file():
    raise BoxstepError(f"{path}: no such config file")
  try:
    data = yaml.safe_load(path.read_text())  # YAML is a superset of JSON
  except (yaml.YAMLError, UnicodeDecodeError) as e:
    raise BoxstepError(f"{path}: not valid YAML/JSON ({str(e).splitlines()[0]})") from None
  if data is None:
    return {}
  if not isinstance(data, dict):
    raise BoxstepError(f"{path}: a config file must hold a mapping of keys to values")
  return data
