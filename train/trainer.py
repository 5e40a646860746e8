"""Guided APG: Algorithm 2 epochs with the DAgger-with-trimming reset distribution, on MJX through Brax.

Modelled on `brax.training.agents.apg.train` — same shape of arguments and return value
`(make_policy, params, metrics)` — but written for JAX ≥ 0.10 (Brax 0.14.2's APG calls the removed
`jax.device_put_replicated`) and for the paper's epoch: each epoch draws a fresh batch of initial states
(Algorithm 1 samples from G1 or G2, or a trimmed DAgger rollout of the current policy), simulates each for
N control steps, and takes one optimizer step on −mean reward of the plan-conditioned wrapper (eq. 1),
the mean over the episodes whose loss and gradient are finite.

Brax's AutoResetWrapper would restart every episode from its first cached state, so it is not used: each
epoch builds its env states with `reset_to` from the states it drew.

Data parallel: the batch is sharded over all local devices along one mesh axis ('batch'), parameters are
replicated; XLA partitions the vmapped rollout. One device is the common case.

Determinism: epoch e draws its randomness from fold_in(key, e) of a key fixed by the seed, so a run resumed from a
checkpoint continues the same random stream as an uninterrupted one.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import json
import signal
import threading
import time
from pathlib import Path
from typing import Any, Callable

import flax.struct
import jax
import jax.numpy as jp
import numpy as np
import optax
from brax.training.acme import running_statistics, specs
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from boxstep_brax.env import STATE_SIZE, BoxStepEnv
from boxstep_brax.errors import BoxstepError
from boxstep_brax.loss import GUIDED, UNGUIDED
from boxstep_brax.plan import Plan
from boxstep_brax.reward import PlanRewardWrapper
from boxstep_brax.sampler import SamplerConfig, sample_states, sampling_regions
from train import checkpoints, networks
from train.config import TrainConfig
from train.reset import dagger_batch, region_batch

VALIDATION_SEED_OFFSET = 1_000_003  # validation states come from their own fixed stream


@flax.struct.dataclass
class TrainState:
  params: Any
  opt_state: Any
  normalizer: running_statistics.RunningStatisticsState
  nonfinite_in_a_row: jax.Array


def loss_weights(config: TrainConfig):
  if config.mode == "guided":
    return dataclasses.replace(GUIDED, w_og=config.guided_w_og, w_ov=config.guided_w_ov)
  return UNGUIDED


def make_env(plan: Plan, config: TrainConfig) -> PlanRewardWrapper:
  env = BoxStepEnv(plan.task, solver_iterations=config.solver_iterations, float64=config.float64)
  guided = config.mode == "guided"
  # The guided-only settings (config.GUIDED_ONLY_FIELDS; guided_w_og and guided_w_ov go in through loss_weights):
  # unguided, the wrapper's defaults, which are the paper's.
  guided_only = dict(transit_speed=config.relocation_transit_speed, episode_transits=config.episode_transits,
                     relocation_gate=config.relocation_gate, transit_finger_weight=config.transit_finger_weight,
                     past_goal_hold=config.past_goal_hold, target_catch_up=config.target_catch_up) if guided else {}
  return PlanRewardWrapper(env, plan, loss_weights(config), guided=guided, **guided_only)


def make_optimizer(config: TrainConfig) -> optax.GradientTransformation:
  if config.lr_schedule == "cosine":
    lr = optax.cosine_decay_schedule(config.learning_rate, config.epochs)
  else:
    lr = optax.constant_schedule(config.learning_rate)
  if config.lr_warmup_epochs:
    # Adam's first steps move every parameter by about the learning rate whatever the gradient's size (its
    # moment estimates are one sample old); a linear ramp keeps a warm-started policy where it was meanwhile.
    lr = optax.join_schedules([optax.linear_schedule(0.0, config.learning_rate, config.lr_warmup_epochs), lr],
                              [config.lr_warmup_epochs])
  return optax.chain(optax.clip_by_global_norm(config.grad_clip), optax.adam(lr))


class Trainer:
  """The compiled pieces of a training run: the epoch step and the validation loss."""

  def __init__(self, plan: Plan, config: TrainConfig, devices=None):
    self.plan, self.config = plan, config
    self.task = plan.task
    self.env = make_env(plan, config)
    self.regions = sampling_regions(plan, self.task, g2_overhang=config.g2_overhang, past_goal=config.g_past_goal)
    self.sampler = SamplerConfig(top_contact_prob=config.top_contact_prob)
    self.optimizer = make_optimizer(config)
    devices = jax.local_devices() if devices is None else devices
    if config.batch_size % len(devices):
      raise BoxstepError(f"config: batch_size={config.batch_size} must be a multiple of the number of "
                         f"devices ({len(devices)})")
    self.mesh = Mesh(np.array(devices), ("batch",))
    self.batch_sharding = NamedSharding(self.mesh, PartitionSpec("batch"))
    self.replicated = NamedSharding(self.mesh, PartitionSpec())
    self.plan_fingerprint = plan_fingerprint(plan)
    self.compiled_key = trainer_key(self.plan_fingerprint, config, devices)
    # Compiled functions of other modules built on this trainer (train/imitation.py): one dict, shared by every
    # seed's copy (`for_seed` copies shallowly), so that they too compile once for all seeds.
    self.compiled_extras: dict[tuple, Any] = {}
    self._seed(config)
    # The seed's keys and validation states are arguments of the compiled functions, not constants in them:
    # trainers of other seeds share them (`for_seed`; a reproduce over 3 seeds compiled 9 trainers before).
    self.epoch_fn = jax.jit(self._epoch_step)
    # The rollout's length is static (one compile per length) and not part of the trainer's cache key:
    # runs that differ in it share the compiled epoch.
    self.validation_fn = jax.jit(self._validation, static_argnums=2)
    self._seeds_validation_fns: dict[int, Callable] = {}  # by rollout length, shared by every seed's copy
    # Several seeds' epochs as one program (`train_together`): their states and epoch keys stacked on a leading
    # axis. Each seed keeps its own draw of DAgger or sampled batch, so under vmap the lax.cond between them
    # computes both every epoch.
    self.seeds_epoch_fn = jax.jit(jax.vmap(self._epoch_step, in_axes=(0, 0, None)))
    # The epoch in two programs, its batch drawn on the host's CPU (config.batch_draw_device): None when it is
    # drawn on the training devices, as one program.
    self.draw_device = draw_device(config, devices)
    self.draw_fn = jax.jit(self._draw)
    self.update_fn = jax.jit(self._update)
    self.seeds_draw_fn = jax.jit(jax.vmap(self._draw, in_axes=(0, 0, 0, None)))
    self.seeds_update_fn = jax.jit(jax.vmap(self._update))

  def _seed(self, config: TrainConfig) -> None:
    self.init_key, self.epoch_key = jax.random.split(jax.random.PRNGKey(config.seed))
    states = sample_states(jax.random.PRNGKey(config.seed + VALIDATION_SEED_OFFSET), self.regions, self.task,
                           "G1", config.validation_size)
    self.validation_states = jax.device_put(
        states, self.batch_sharding if config.validation_size % self.mesh.size == 0 else self.replicated)

  def for_seed(self, config: TrainConfig) -> "Trainer":
    """This trainer's compiled functions with `config`'s seed: its parameter start, epoch keys and validation
    states. `config` must compile as this trainer's does (`trainer_key`)."""
    if trainer_key(self.plan_fingerprint, config, self.mesh.devices.flat) != self.compiled_key:
      raise ValueError("for_seed: that config compiles another trainer")
    other = copy.copy(self)
    other.config = config
    other._seed(config)
    return other

  # -- the seed's view of the compiled functions ------------------------------------------------------

  def epoch_step(self, state: TrainState, epoch):
    """(state after one Algorithm 2 epoch, the epoch's metrics)."""
    return self._run_epoch(self.epoch_fn, self.draw_fn, self.update_fn, state, self.epoch_key, epoch)

  def seeds_epoch_step(self, stacked: TrainState, epoch_keys, epoch):
    """`epoch_step` of several seeds at once, their states and epoch keys stacked on a leading axis."""
    return self._run_epoch(self.seeds_epoch_fn, self.seeds_draw_fn, self.seeds_update_fn, stacked, epoch_keys,
                           epoch)

  def _run_epoch(self, epoch_fn, draw_fn, update_fn, state, epoch_key, epoch):
    if self.draw_device is None:
      return epoch_fn(state, epoch_key, epoch)
    # The draw reads the parameters that the last update wrote, so this waits for it: the two halves take
    # turns, the device idle while the host draws (what the draw saves is far more; see batch_draw_device).
    params, normalizer, epoch_key = jax.device_put((state.params, state.normalizer, epoch_key), self.draw_device)
    batch = jax.device_put(draw_fn(params, normalizer, epoch_key, epoch), self.replicated)
    return update_fn(state, *batch)

  def validation(self, state: TrainState, steps: int):
    """(validation loss, final error, success) of the validation states, the last two after `steps` control
    steps (NaN for steps = 0); see `_validation`."""
    return self.validation_fn(state, self.validation_states, steps)

  def seeds_validation(self, stacked: TrainState, stacked_validation_states, steps: int):
    """`validation` of several seeds at once (`train_together`), their states and validation states stacked on a
    leading axis: one rollout program for all of them, as their epochs are."""
    if steps not in self._seeds_validation_fns:
      self._seeds_validation_fns[steps] = jax.jit(jax.vmap(functools.partial(self._validation, steps=steps)))
    return self._seeds_validation_fns[steps](stacked, stacked_validation_states)

  def validation_loss(self, state: TrainState):
    """−mean reward of N steps from each validation state (eq. (1) over the horizon), from the program that
    the run's own validation compiled (the config's validation rollout)."""
    return self.validation(state, self.config.validation_rollout_steps)[0]

  def validation_final_error(self, state: TrainState, steps: int):
    return self.validation(state, steps)[1:]

  # -- state ----------------------------------------------------------------------------------------

  def init_state(self) -> TrainState:
    params = networks.init_policy_params(self.init_key, self.config.init_scale, self.config.hidden_sizes)
    normalizer = running_statistics.init_state(specs.Array((STATE_SIZE,), jp.dtype(float)))
    state = TrainState(params=params, opt_state=self.optimizer.init(params), normalizer=normalizer,
                       nonfinite_in_a_row=jp.zeros((), jp.int32))
    # No weak types (Brax's normalizer has one): a state restored from a checkpoint has none, and the epoch
    # function would otherwise compile a second time on --resume.
    state = jax.tree_util.tree_map(lambda x: jp.asarray(x, dtype=jp.asarray(x).dtype), state)
    return jax.device_put(state, self.replicated)

  def policy_fn(self, params, normalizer) -> Callable:
    return networks.make_policy(params, normalizer if self.config.normalize_observations else None)

  # -- the epoch ------------------------------------------------------------------------------------

  def _episode_loss(self, params, normalizer, x0):
    """−mean reward of one rollout of N steps from the 12-dim state x0; also the mean of each eq. (1) term."""
    policy = self.policy_fn(params, normalizer)
    env = self.env

    def body(state, _):
      state = env.step(state, policy(state.obs))
      terms = {k: v for k, v in state.metrics.items() if k.startswith("loss/")}
      return state, (state.reward, terms)

    if self.config.remat_steps:
      # Inside a scan, common-subexpression elimination cannot undo the recomputation: prevent_cse=False
      # (as jax.checkpoint's documentation advises for scan bodies).
      body = jax.checkpoint(body, prevent_cse=False)
    _, (rewards, terms) = jax.lax.scan(body, env.reset_to(x0, forward=False), None, length=self.config.horizon)
    return -jp.mean(rewards), jax.tree_util.tree_map(jp.mean, terms)

  def _per_episode(self, fn, params, normalizer, states):
    """fn(params, normalizer, x0) for each of the batch's initial states, the batch split over the devices."""
    states = jax.lax.with_sharding_constraint(states, self.batch_sharding)
    return jax.vmap(fn, in_axes=(None, None, 0))(params, normalizer, states)

  def _batch_loss(self, params, normalizer, states):
    """−mean reward over |B| rollouts of N steps; also the mean of each eq. (1) term."""
    losses, terms = self._per_episode(self._episode_loss, params, normalizer, states)
    return jp.mean(losses), jax.tree_util.tree_map(jp.mean, terms)

  def _validation(self, state: TrainState, validation_states, steps: int):
    """(−mean reward of the first N steps, as the epoch's loss but forward only; mean final box distance to
    the goal after `steps` control steps, Table 3's metric; share of those under the goal threshold) of the
    validation states rolled out by the policy.

    One rollout of max(N, steps) steps of the reward-wrapped env gives all three: the wrapper leaves the physics
    as they are, so the box ends where an unwrapped rollout leaves it. Two programs (an N-step loss and a
    `steps`-long rollout) took 230 of the quick job's 1011 CPU-s of XLA compilation (2026-12-21, session 45's
    fastest main job, results/cpu-quick-2026-12-21-nested-jit/4-nested/compile_log.txt)."""
    env, horizon = self.env, self.config.horizon

    def episode(params, normalizer, x0):
      policy = self.policy_fn(params, normalizer)

      def body(t, carry):
        s, reward_sum, error = carry
        s = env.step(s, policy(s.obs))
        # BoxStepEnv's own goal_error metric: ‖box position − goal‖ after the step.
        return (s, reward_sum + jp.where(t < horizon, s.reward, 0.0),
                jp.where(t == steps - 1, s.metrics["goal_error"], error))

      s0 = env.reset_to(x0, forward=False)
      nan = jp.full((), jp.nan, s0.reward.dtype)
      _, reward_sum, error = jax.lax.fori_loop(0, max(horizon, steps), body, (s0, jp.zeros_like(nan), nan))
      return -reward_sum / horizon, error

    losses, error = self._per_episode(episode, state.params, state.normalizer, validation_states)
    return jp.mean(losses), jp.mean(error), jp.mean(error < self.task.goal_threshold)

  def draw_batch(self, key, params, normalizer):
    """Algorithm 2's batch B for one epoch, and what kind it is."""
    cfg, regions = self.config, self.regions
    k_y, k_region, k_dagger = jax.random.split(key, 3)
    is_dagger = jax.random.uniform(k_y) <= cfg.dagger_prob  # Algorithm 2: y > ε samples, else DAgger
    g, g1, g2 = (jp.asarray(regions.interval(r)) for r in ("G", "G1", "G2"))
    policy = self.policy_fn(jax.lax.stop_gradient(params), normalizer)

    def dagger(_):
      states, kept = dagger_batch(k_dagger, self.env.unwrapped, policy, g, cfg.batch_size, self.task,
                                  cfg.dagger_stride, cfg.dagger_rollouts, self.sampler)
      return states, kept, jp.array(False)

    def sampled(_):
      states, in_g2 = region_batch(k_region, g1, g2, cfg.batch_size, self.task, self.sampler, cfg.goal_band)
      return states, jp.array(0, jp.int32), in_g2

    states, kept, in_g2 = jax.lax.cond(is_dagger, dagger, sampled, None)
    return states, {"dagger": is_dagger, "dagger_kept": kept, "region_g2": in_g2}

  def _epoch_step(self, state: TrainState, epoch_key, epoch):
    return self._update(state, *self._draw(state.params, state.normalizer, epoch_key, epoch))

  def _draw(self, params, normalizer, epoch_key, epoch):
    """The epoch's batch and its kind: the first half of an epoch, which needs no gradient."""
    return self.draw_batch(jax.random.fold_in(epoch_key, epoch), params, normalizer)

  def _update(self, state: TrainState, states, batch_info):
    """The second half of an epoch: the batch's rollouts, their gradient and the optimizer step."""
    normalizer = state.normalizer
    if self.config.normalize_observations:
      normalizer = running_statistics.update(normalizer, states)
    # One gradient per episode, so that an episode whose contact solve blew up (a NaN loss or gradient) is
    # left out of the mean instead of voiding the whole batch's update.
    (losses, terms), grads = self._per_episode(jax.value_and_grad(self._episode_loss, has_aux=True),
                                               state.params, normalizer, states)
    episode_norms = episode_grad_norms(grads)
    if self.config.episode_grad_clip > 0:
      grads = clip_each_episode(grads, self.config.episode_grad_clip)
    loss, terms, grads, nonfinite = mean_of_finite_episodes(losses, terms, grads)
    grad_norm = optax.global_norm(grads)
    finite = (nonfinite < losses.shape[0]) & jp.isfinite(grad_norm)
    updates, opt_state = self.optimizer.update(grads, state.opt_state, state.params)
    params = optax.apply_updates(state.params, updates)
    # A non-finite loss or gradient is never applied: keep the old parameters and optimizer state.
    keep = lambda new, old: jax.tree_util.tree_map(lambda a, b: jp.where(finite, a, b), new, old)  # noqa
    new_state = TrainState(params=keep(params, state.params), opt_state=keep(opt_state, state.opt_state),
                           normalizer=keep(normalizer, state.normalizer),
                           nonfinite_in_a_row=jp.where(finite, 0, state.nonfinite_in_a_row + 1))
    metrics = {"loss": loss, "grad_norm": grad_norm, "episode_grad_norm_median": jp.nanmedian(episode_norms),
               "skipped": ~finite, "nonfinite_episodes": nonfinite, **terms,
               **batch_info}
    return new_state, metrics


def draw_device(config: TrainConfig, devices):
  """The host CPU device that draws the epochs' batches (config.batch_draw_device), or None: the training
  devices draw them, in the epoch's one program."""
  where = config.batch_draw_device
  if where == "auto":
    where = "training" if all(d.platform == "cpu" for d in devices) else "cpu"
  if where == "training":
    return None
  try:
    return jax.devices("cpu")[0]
  except RuntimeError:  # JAX_PLATFORMS leaves the CPU backend out
    if config.batch_draw_device == "auto":
      return None
    raise BoxstepError("batch_draw_device=cpu: JAX has no CPU backend here (JAX_PLATFORMS="
                       f"{jax.config.jax_platforms!r} leaves it out); add cpu to it or set "
                       "batch_draw_device=training") from None


def episode_grad_norms(grads):
  """The global norm of each episode's gradient (leading axis = episodes)."""
  leaves = jax.tree_util.tree_leaves(grads)
  return jp.sqrt(sum(jp.sum(jp.square(g.reshape(g.shape[0], -1)), axis=1) for g in leaves))


def clip_each_episode(grads, max_norm: float):
  """Per-episode gradients (leading axis = episodes), each scaled down to at most `max_norm` in global norm.
  A non-finite gradient stays non-finite, so that mean_of_finite_episodes still leaves it out."""
  norms = episode_grad_norms(grads)
  scale = jp.minimum(1.0, max_norm / jp.where(norms > 0, norms, 1.0))

  def apply(g):
    return g * scale.reshape(scale.shape + (1,) * (g.ndim - 1)).astype(g.dtype)

  return jax.tree_util.tree_map(apply, grads)


def mean_of_finite_episodes(losses, terms, grads):
  """(loss, terms, gradient, count left out): means over the episodes whose loss and every gradient entry
  are finite (leading axis = episodes). With none finite, the means are NaN, and the epoch is skipped."""
  leaves = jax.tree_util.tree_leaves(grads)
  ok = jp.isfinite(losses)
  for g in leaves:
    ok &= jp.all(jp.isfinite(g.reshape(g.shape[0], -1)), axis=1)
  count = jp.sum(ok)
  denominator = jp.where(count > 0, count, jp.nan)

  def mean(v):  # in v's own dtype: float32 parameters must not come back float64 (a recompile, another state)
    mask = ok.reshape(ok.shape + (1,) * (v.ndim - 1))
    return jp.sum(jp.where(mask, v, 0), axis=0) / denominator.astype(v.dtype)

  return (mean(losses), jax.tree_util.tree_map(mean, terms), jax.tree_util.tree_map(mean, grads),
          (losses.shape[0] - count).astype(jp.int32))


class _GracefulInterrupt:
  """Turns a first Ctrl-C into a KeyboardInterrupt between epochs, never inside a checkpoint save; a
  second Ctrl-C interrupts at once. SIGTERM (a `kill`, `timeout`, a scheduler's preemption, or a reproduce
  stopping its worker processes, eval/train_runs.py) is a first Ctrl-C however often it comes. Only the main
  thread can take signals: elsewhere nothing changes."""

  SIGNALS = (signal.SIGINT, signal.SIGTERM)

  def __init__(self):
    self.requested = False
    self._previous = {}
    if threading.current_thread() is threading.main_thread():
      self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}

  def _handle(self, signum, frame):
    if self.requested and signum == signal.SIGINT:
      raise KeyboardInterrupt
    self.requested = True

  def check(self):
    if self.requested:
      raise KeyboardInterrupt

  def restore(self):
    for s, previous in self._previous.items():
      signal.signal(s, previous)
    self._previous = {}


def _host(metrics: dict) -> dict:
  out = {}
  for k, v in jax.device_get(metrics).items():
    v = np.asarray(v)
    out[k] = bool(v) if v.dtype == np.bool_ else (int(v) if np.issubdtype(v.dtype, np.integer) else float(v))
  return out


_TRAINERS: dict[tuple, Trainer] = {}  # by (trainer_key, seed)
_COMPILED: dict[tuple, Trainer] = {}  # by trainer_key: the first one built; other seeds share its compiles


def plan_fingerprint(plan: Plan) -> str:
  import hashlib
  h = hashlib.sha256(json.dumps(plan.header(), sort_keys=True).encode())
  for k in ("t", "box", "finger", "contact_body", "relocation"):
    h.update(np.ascontiguousarray(getattr(plan, k)).tobytes())
  return h.hexdigest()


def compiled_settings(config: TrainConfig) -> str:
  """What of `config` a Trainer compiles, as a key: configs equal in it share one compiled trainer. The seed
  is not in it: the compiled functions take its keys and validation states as arguments."""
  return json.dumps({k: v for k, v in config.epoch_settings().items() if k != "seed"}, sort_keys=True)


def settings_but_seed(config: TrainConfig) -> str:
  """Every setting of `config` but its seed, as a key: runs equal in it can train as one program
  (`train_together`)."""
  return json.dumps(config.model_dump(mode="json", exclude={"seed"}), sort_keys=True)


def trainer_key(fingerprint: str, config: TrainConfig, devices) -> tuple:
  """What a Trainer compiles for: the plan (its `plan_fingerprint`), the config's compiled settings, the
  precision and the devices."""
  return (fingerprint, compiled_settings(config), bool(jax.config.jax_enable_x64), tuple(devices))


def get_trainer(plan: Plan, config: TrainConfig) -> Trainer:
  """A Trainer for (plan, config), its compiled functions reused when only run-length settings or the seed
  differ (saves recompiles)."""
  key = trainer_key(plan_fingerprint(plan), config, jax.local_devices())
  if (key, config.seed) not in _TRAINERS:
    compiled = _COMPILED.get(key)
    _TRAINERS[key, config.seed] = Trainer(plan, config) if compiled is None else compiled.for_seed(config)
    _COMPILED.setdefault(key, _TRAINERS[key, config.seed])
  return _TRAINERS[key, config.seed]


def train(environment=None, plan: Plan | None = None, config: TrainConfig | None = None,
          progress_fn: Callable[[int, dict], None] = lambda *_: None, checkpoint_dir: str | Path | None = None,
          resume: bool = False, stop_after: int | None = None, init_from: str | Path | None = None,
          init_checkpoint: str | int = "best", imitation_fn: Callable[[dict], None] | None = None,
          deadline: float | None = None):
  """Trains the policy (Table 2's MLP unless config.hidden_sizes says otherwise) by guided (or unguided) APG;
  returns (make_policy, params, metrics).

  `environment` is accepted for Brax's signature; the env is built from the plan's task and the config
  (its reward wrapper needs the plan). `checkpoint_dir` receives Orbax checkpoints, `metrics.jsonl`,
  TensorBoard events, `config.json` and the plan. `stop_after` ends the run after that many epochs (as an
  interruption would). `init_from` starts a new run from the policy parameters (and normalizer) of another
  run's checkpoint `init_checkpoint` ('best', 'latest' or an epoch) with a fresh optimizer: a warm start
  under new settings, e.g. a policy that has learnt one phase of the task trained on with new targets.
  With `config.imitation_iterations` > 0 (and no `init_from`), the run starts from the imitation start of
  train/imitation.py; `imitation_fn` receives each of its iterations' rows. `deadline` (a `time.time()`) ends
  the epochs as a spent time budget does, the last one saved (metrics' stopped_by 'deadline'); it is looked at
  after each epoch, so an imitation start runs to its end, and one epoch follows, however late.
  """
  del environment
  if plan is None:
    raise BoxstepError("train: a plan is needed (its task and its sampling regions)")
  config = config or TrainConfig()
  with jax.enable_x64(config.float64):
    return _train(plan, config, progress_fn, checkpoint_dir, resume, stop_after, init_from, init_checkpoint,
                  imitation_fn, deadline)


def train_together(plan: Plan, configs: list[TrainConfig], checkpoint_dirs: list[str | Path],
                   progress_fns: list[Callable[[int, dict], None]] | None = None, resume: bool = False,
                   deadline: float | None = None) -> list:
  """Runs whose configs differ only in their seed, trained as one program: each epoch is one call of the seeds'
  vmapped Algorithm 2 epoch (`Trainer.seeds_epoch_step`), each seed with its own parameters, optimizer state,
  batches and DAgger draws, and each run's directory as `train` writes it. The runs equal those trained alone
  but for float rounding (the float32 policy's matrix products are batched), which contact can amplify: in a
  two-seed `reproduce --scale test` (K = 1) the guided run equalled its run alone to ~1e-9 over epochs 0-2, and its
  epoch-3 DAgger batch came out otherwise (loss 4.04 against 4.39; 2026-12-21). tests/test_train.py holds the
  equality at K = 2. Why: on a GPU, processes side by side take turns on the card,
  while nine runs' worth of states in one program cost 1.45× one run's epoch (bench/RESULTS.md, 2026-12-21).

  Each run's env_steps_per_s is its own |B|·N over the joint epoch's seconds. No imitation start and no warm
  start (train them alone). With `resume`, every run continues from its latest checkpoint, and all must be at the
  same epoch. A Ctrl-C saves every run's last epoch; `deadline` as in `train`. Returns `train`'s
  (make_policy, params, metrics) per run.
  """
  if not configs or len(configs) != len(checkpoint_dirs):
    raise BoxstepError("train_together: one checkpoint directory per config, at least one")
  if len({settings_but_seed(c) for c in configs}) > 1:
    raise BoxstepError("train_together: the runs' configs must be equal but for the seed")
  seeds = [c.seed for c in configs]
  if len(set(seeds)) < len(seeds):
    raise BoxstepError(f"train_together: each run needs a seed of its own, got {seeds}")
  if configs[0].imitation_iterations:
    raise BoxstepError("train_together: runs with an imitation start (imitation_iterations > 0) train alone")
  progress_fns = progress_fns or [lambda *_: None] * len(configs)
  with jax.enable_x64(configs[0].float64):
    return _train_together(plan, configs, [Path(d) for d in checkpoint_dirs], progress_fns, resume, deadline)


def _train_together(plan, configs, checkpoint_dirs, progress_fns, resume, deadline):
  for d, c in zip(checkpoint_dirs, configs):  # every target checked before any is written
    checkpoints.check_run_target(d, c, plan, resume)
  trainers = [get_trainer(plan, c) for c in configs]
  states = [tr.init_state() for tr in trainers]
  runs = [checkpoints.RunDirectory(d, c, plan, resume=resume) for d, c in zip(checkpoint_dirs, configs)]
  try:
    if resume:
      restored = [run.restore_latest(state) for run, state in zip(runs, states)]
      states = [state for state, _ in restored]
      if len({last for _, last in restored}) > 1:
        raise BoxstepError("train_together --resume: the runs' latest checkpoints are at epochs "
                           f"{[last for _, last in restored]}; runs trained together continue from one epoch "
                           "(resume them one by one)")
      start_epoch = restored[0][1] + 1
    else:
      start_epoch = 0
  except BaseException:
    for run in runs:
      run.close()
    raise
  deadline_s = _seconds_to(deadline)
  books = [_RunBook(tr, c, run, fn, start_epoch, deadline_s)
           for tr, c, run, fn in zip(trainers, configs, runs, progress_fns)]
  config = configs[0]
  stacked = jax.tree_util.tree_map(lambda *leaves: jp.stack(leaves), *states)
  keys = jp.stack([tr.epoch_key for tr in trainers])
  validation_states = jp.stack([tr.validation_states for tr in trainers])
  t_start = time.perf_counter()
  stopped_by = "epochs"
  interrupt = _GracefulInterrupt()
  try:
    for epoch in range(start_epoch, config.epochs):
      interrupt.check()
      t0 = time.perf_counter()
      new_stacked, metrics = trainers[0].seeds_epoch_step(stacked, keys, epoch)
      metrics = jax.device_get(metrics)
      rows = [_host({k: v[i] for k, v in metrics.items()}) for i in range(len(configs))]
      new_states = [jax.tree_util.tree_map(lambda x: x[i], new_stacked) for i in range(len(configs))]  # noqa: B023
      stacked, states = new_stacked, new_states
      for book in books:
        book.last_epoch = epoch
      seconds, elapsed = time.perf_counter() - t0, time.perf_counter() - t_start
      validated = [None] * len(books)
      _, _, validate = books[0].due(epoch, elapsed)  # configs equal but for the seed: all validate, or none
      if validate:
        figures = jax.device_get(trainers[0].seeds_validation(stacked, validation_states,
                                                              config.validation_rollout_steps))
        validated = [validation_row([f[i] for f in figures], config) for i in range(len(books))]
      ends = [book.record(epoch, state, row, seconds, elapsed, v)
              for book, state, row, v in zip(books, states, rows, validated)]
      interrupt.check()
      for book, state in zip(books, states):
        book.check_finite(state, epoch)
      if ends[0] is not None:  # configs equal but for the seed: the same budget and deadline
        stopped_by = ends[0]
        break
  except KeyboardInterrupt:
    saved = [book.interrupted(state) for book, state in zip(books, states)]
    raise KeyboardInterrupt(f"{saved[0]} (each of the {len(books)} runs trained together)") from None
  finally:
    interrupt.restore()
    for run in runs:
      run.close()
  return [book.result(state, stopped_by) for book, state in zip(books, states)]


def _check_same_inputs(config: TrainConfig, params, normalizer, source: str) -> None:
  if (widths := networks.hidden_sizes_of(params)) != config.hidden_sizes:
    raise BoxstepError(f"--init-from {source}: that run's policy has hidden layers "
                       f"{list(widths)}, this one has hidden_sizes="
                       f"{list(config.hidden_sizes)}")
  if config.normalize_observations != (normalizer is not None):
    raise BoxstepError(f"--init-from {source}: that run was trained with normalize_observations="
                       f"{normalizer is not None}, this one has {config.normalize_observations}: its parameters "
                       "expect other inputs")


def read_init_source(config: TrainConfig, source: str | Path, which: str | int = "best"):
  """(params, normalizer, record) of `source`'s checkpoint for a warm start under `config`; BoxstepError if
  there is no such checkpoint or its policy does not fit `config`. Every warm start reads its source here."""
  params, normalizer, record = checkpoints.initial_parameters(source, which)
  _check_same_inputs(config, params, normalizer, str(source))
  return params, normalizer, record


def _warm_start(trainer: Trainer, state: TrainState, params, normalizer) -> TrainState:
  """`state` with another run's policy parameters (cast to this run's dtypes, checked by read_init_source)
  and a fresh optimizer."""
  cast = lambda new, old: jp.asarray(new, dtype=old.dtype)  # noqa: E731
  params = jax.tree_util.tree_map(cast, params, state.params)
  if normalizer is not None:
    normalizer = jax.tree_util.tree_map(cast, normalizer, state.normalizer)
  state = state.replace(params=params, opt_state=trainer.optimizer.init(params),
                        normalizer=state.normalizer if normalizer is None else normalizer)
  return jax.device_put(state, trainer.replicated)


def validation(trainer: Trainer, state: TrainState, config: TrainConfig) -> dict:
  """The validation figures of `state` (a metrics.jsonl row's validation keys) under the run's `config` (not
  `trainer.config`: runs that differ in the validation rollout's length share a trainer)."""
  return validation_row(trainer.validation(state, config.validation_rollout_steps), config)


def validation_row(figures, config: TrainConfig) -> dict:
  """The metrics.jsonl row's validation keys from `Trainer.validation`'s (loss, final error, success)."""
  loss, error, success = figures
  row = {"validation_loss": float(loss)}
  if config.validation_rollout_steps:
    row.update(validation_final_error=float(error), validation_success=float(success))
  return row


def _imitation_start(trainer: Trainer, state: TrainState, config: TrainConfig, run, progress) -> TrainState:
  """`state` with the parameters of the imitation start (train/imitation.py) and a fresh optimizer; its
  iterations go to the run's imitation.jsonl, and the start to its `start` checkpoint (`boxstep eval
  --checkpoint start`), with its validation: the run's best checkpoint is the start until an epoch beats it."""
  from train.imitation import IMITATION_LOG, Imitation

  log = None if run is None else run.path / IMITATION_LOG
  if log is not None:
    # Each iteration's row is on disk as soon as it is done (an imitation takes minutes to an hour): a run killed
    # during it keeps the rows so far. A new imitation, also one redone after such a kill, logs from its first.
    log.write_text("")

  def on_row(row):
    if log is not None:
      checkpoints.append_jsonl(log, row)
    if progress is not None:
      progress(row)

  params, error, _ = Imitation(trainer, config).run(state, jax.random.fold_in(trainer.init_key, 1), on_row)
  state = _warm_start(trainer, state, params, None)
  if run is not None:
    # Its metric is the epochs' best_metric (validation_final_error, the config validator sees to it) on the
    # same states: an epoch becomes the best checkpoint only if it beats the start.
    run.save_start(state, error)
  return state


def _train(plan, config, progress_fn, checkpoint_dir, resume, stop_after, init_from, init_checkpoint,
           imitation_fn, deadline):
  record = None
  if init_from is not None:
    if config.imitation_iterations:
      raise BoxstepError("--init-from and imitation_iterations both choose where the run starts: pass one of them")
    if resume:
      raise BoxstepError("--init-from starts a new run and --resume continues one: pass one of them")
    # Read before anything is built or written: a bad source costs no compile and leaves no run behind.
    params, normalizer, record = read_init_source(config, init_from, init_checkpoint)
  trainer = get_trainer(plan, config)
  state = trainer.init_state()
  start_epoch = 0
  if record is not None:
    state = _warm_start(trainer, state, params, normalizer)
  run = (checkpoints.RunDirectory(checkpoint_dir, config, plan, resume=resume, init_from=record)
         if checkpoint_dir else None)
  if config.imitation_iterations and record is None:
    if run is None or not resume:
      state = _imitation_start(trainer, state, config, run, imitation_fn)
    elif run.latest.latest_step() is None:
      # Killed before its first checkpoint: from the saved start, or (killed during the imitation) a new one,
      # the same as the first (same seed).
      if checkpoints.checkpoint_steps(run.path)[checkpoints.START]:
        params, _, _, _, _ = checkpoints.load_policy(run.path, checkpoints.START)
        state = _warm_start(trainer, state, params, None)
      else:
        state = _imitation_start(trainer, state, config, run, imitation_fn)
  if run is not None and resume:
    source = run.init_from
    if source is not None and run.latest.latest_step() is None:
      # A warm-started run killed before its first checkpoint starts from the same parameters again.
      params, normalizer, _ = read_init_source(config, source["run"], source["epoch"])
      state = _warm_start(trainer, state, params, normalizer)
    state, last = run.restore_latest(state)
    start_epoch = last + 1

  book = _RunBook(trainer, config, run, progress_fn, start_epoch, _seconds_to(deadline))
  t_start = time.perf_counter()
  end = config.epochs if stop_after is None else min(config.epochs, start_epoch + stop_after)
  stopped_by = "epochs" if end == config.epochs else "stop_after"
  interrupt = _GracefulInterrupt()
  try:
    for epoch in range(start_epoch, end):
      interrupt.check()
      t0 = time.perf_counter()
      new_state, metrics = trainer.epoch_step(state, epoch)
      row = _host(metrics)
      state, book.last_epoch = new_state, epoch
      end_by = book.record(epoch, state, row, time.perf_counter() - t0, time.perf_counter() - t_start)
      interrupt.check()
      book.check_finite(state, epoch)
      if end_by is not None:
        stopped_by = end_by
        break
  except KeyboardInterrupt:
    saved = book.interrupted(state)
    if saved is None:
      raise
    raise saved from None
  finally:
    interrupt.restore()
    if run is not None:
      run.close()
  return book.result(state, stopped_by)


def _seconds_to(deadline: float | None) -> float | None:
  """A `time.time()` deadline as seconds from now (None: none)."""
  return None if deadline is None else deadline - time.time()


class _RunBook:
  """One run's bookkeeping after each epoch, the same for a run trained alone (`_train`) and for one of several
  trained as one program (`_train_together`): its metrics row, validation, best and latest checkpoints, progress,
  the stop on non-finite epochs, and what a Ctrl-C saves."""

  def __init__(self, trainer: Trainer, config: TrainConfig, run, progress_fn, start_epoch: int,
               deadline_s: float | None = None):
    self.trainer, self.config, self.run, self.progress_fn = trainer, config, run, progress_fn
    # `deadline_s`: a deadline as seconds from the epoch loop's start (see _seconds_to), so that `due` depends on
    # the elapsed seconds alone and says the same when asked twice in an epoch (train_together asks before `record`).
    self.deadline_s = deadline_s
    self.history: list[dict] = []
    self.best = run.best_value() if run is not None else float("inf")
    self.best_epoch = run.best.best_step() if run is not None else None
    self.start_epoch, self.last_epoch = start_epoch, start_epoch - 1
    self.skipped_total = 0

  def due(self, epoch: int, elapsed: float) -> tuple[str | None, bool, bool]:
    """(what ends the run after `epoch`: 'time_budget', 'deadline' or None; `epoch` is its last; it validates),
    `elapsed` seconds since the loop began."""
    config = self.config
    end_by = None
    if config.time_budget_s is not None and elapsed >= config.time_budget_s:
      end_by = "time_budget"
    elif self.deadline_s is not None and elapsed >= self.deadline_s:
      end_by = "deadline"
    final = epoch == config.epochs - 1 or end_by is not None
    return end_by, final, epoch % config.validation_every == 0 or final

  def record(self, epoch: int, state: TrainState, row: dict, seconds: float, elapsed: float,
             validated: dict | None = None) -> str | None:
    """Books `epoch` (the caller has set `last_epoch` to it with the state), done in `seconds` (`elapsed` since
    the loop began), with its state and host metrics `row`; what ends the run here, as `due` says. `validated`:
    the epoch's validation row if the caller has computed it (when `due` says so), else it is computed here."""
    config, run = self.config, self.run
    self.skipped_total += row["skipped"]
    row.update(epoch=epoch, wall_time=round(elapsed, 3),
               env_steps_per_s=config.batch_size * config.horizon / seconds, skipped_total=self.skipped_total)
    end_by, final, validate = self.due(epoch, elapsed)
    if validate:
      row.update(validated if validated is not None else validation(self.trainer, state, config))
    self.history.append(row)
    if run is not None:
      run.log(row)
      if validate and row[config.best_metric] < self.best:  # a NaN is never the best
        self.best, self.best_epoch = row[config.best_metric], epoch
        run.save_best(epoch, state, self.best)
      if (epoch + 1) % config.checkpoint_every == 0 or final:
        run.save_latest(epoch, state)
    self.progress_fn(epoch, row)
    return end_by

  def check_finite(self, state: TrainState, epoch: int) -> None:
    config, run = self.config, self.run
    if int(state.nonfinite_in_a_row) >= config.max_nonfinite_in_a_row:
      raise BoxstepError(f"train: {config.max_nonfinite_in_a_row} non-finite losses or gradients in a row "
                         f"at epoch {epoch}; stopped (parameters were left at their last finite values"
                         + (f", checkpoints in {run.path / 'checkpoints'} are intact)" if run else ")"))

  def interrupted(self, state: TrainState) -> KeyboardInterrupt | None:
    """A Ctrl-C: what the completed epochs learnt (`state`, the last epoch's) saved, so that --resume loses
    nothing; the interruption to raise (None without a run directory: the Ctrl-C as it came)."""
    run, last = self.run, self.last_epoch
    if run is not None and last >= self.start_epoch:
      run.save_latest(last, state)
      return KeyboardInterrupt(f"interrupted after epoch {last}; checkpoint saved, continue with --resume")
    if run is not None:
      return KeyboardInterrupt(f"interrupted in epoch {self.start_epoch}, before it finished; the run's "
                               "checkpoints are as they were, continue with --resume")
    return None

  def result(self, state: TrainState, stopped_by: str):
    """`train`'s return value: (make_policy, params, metrics)."""
    config = self.config
    params = {"policy": state.params, "normalizer": state.normalizer if config.normalize_observations else None}
    make = lambda p: networks.make_policy(p["policy"], p["normalizer"])  # noqa: E731
    # best_epoch/best: the run's best checkpoint (earlier calls of a resumed run included); None/inf without one.
    return make, params, {"history": self.history, "last_epoch": self.last_epoch, "stopped_by": stopped_by,
                          "best_epoch": self.best_epoch, "best": self.best}
