"""A start for guided APG from the plan itself: DAgger imitation of a PD controller that tracks the guided targets.

Why (measured, bench/probes/feedback_expert.py, CPU, 2026-12-16): the tracking baseline's PD law on the guided
loss's own targets x_d (nearest plan state at the start, one target a control step on, the finger moved round
the box at the relocation at `relocation_transit_speed`) brings the box to the goal and leaves it there at rest
from every one of 16 G1 states (0.035 m), while no guided APG run from a random start learnt the relocation
in 16 sessions (docs/experiments.md). That expert needs the episode's clock (its target index), which the
policy does not see, and a policy fitted to it does not fit (the fit's error grows with the data). A PD law on
the nearest target alone, a function of the state, leaves 14 of 16 boxes on the floor; aimed 8 targets past the
nearest, with its press faded out over the plan's last 150 targets, it brings all 16 to the goal and stops them
(0.030 m): that state feedback is the expert here. DAgger (Ross et al., 2011; the paper samples its states with
it too) fits the policy to the expert's actions on the states the policy itself visits, so that what it learns
works where it goes, not only along the expert's path.

The expert is a teacher for the network's start, not part of the method's loss: guided APG (Algorithm 2 on
eq. (1)) then trains from it, and checkpoints are kept by validation as in any run. This is a deviation from
the paper, whose network starts from scaled random weights; it is off unless asked for
(`TrainConfig.imitation_iterations`).

Iteration i rolls out `imitation_episodes` Algorithm 1 states (half from G1, half from G2) for
`imitation_steps` control steps, each step acting with the expert with probability β_i = BETA_DECAY^i and with
the policy otherwise (DAgger's mixture; i = 0 is the expert alone), labels every KEEP_EVERY-th visited state
with the expert's action, adds them to the data set, and fits the policy to all of it by Adam on the squared action
error (actions in the env's [-1, 1] units). The iteration whose policy does best on the run's own validation
(its states' final error after `validation_rollout_steps`, the run's best_metric) is the start, and that error is
the start checkpoint's metric: an epoch becomes the best only if it beats it. With `imitation_stop_error` set,
the iterations stop at the first one whose validation error is at or under it, and that one is the start.
"""

from __future__ import annotations

import functools
import math
import time
from typing import Callable

import jax
import jax.numpy as jp
import numpy as np
import optax

from boxstep_brax.env import trajectory
from boxstep_brax.errors import BoxstepError
from boxstep_brax.geometry import rotation
from boxstep_brax.loss import nearest_plan_index
from boxstep_brax.reward import PLAN_INDEX, PlanRewardWrapper, state_vector
from boxstep_brax.sampler import sample_states
from eval.baselines import PDGains, pd_action
from train import networks


IMITATION_LOG = "imitation.jsonl"  # in the run directory: one row an iteration
KEEP_EVERY = 2          # every 2nd visited state goes into the data set (neighbours add little)
BETA_DECAY = 0.5
MINIBATCH = 1024
LEARNING_RATE = 1e-3
OPTIMIZER = optax.adam(LEARNING_RATE)  # the fit's; a pure transformation, so one serves every run


def pressed(target, depth: float):
  """The finger target (x, z) pushed `depth` into the box along the normal of the face it touches (the
  tracking baseline's press: a target on the contact asks for no normal force, the plan needs one)."""
  box, finger = target[0:3], target[3:5]
  rot = rotation(box[2])
  u = rot.T @ (finger - box[:2])
  normal = jp.where(jp.abs(u[0]) >= jp.abs(u[1]), jp.stack([jp.sign(u[0]), 0.0]), jp.stack([0.0, jp.sign(u[1])]))
  return finger - depth * (rot @ normal.astype(finger.dtype))


def tracking_expert(env: PlanRewardWrapper, lookahead: int = 0, press_taper: int = 0,
                    gains: PDGains = PDGains()) -> Callable:
  """expert(state) -> action: the PD law of `eval.baselines.pd_action` toward a target finger position
  (pressed `gains.press_depth` into the box unless the target is on a transit), with that target's velocity
  to the next one.

  The target: with `lookahead` 0, the episode's own x_d (the guided loss's: it needs the episode's clock);
  with `lookahead` L > 0, the target L steps past the plan state nearest to the state (a state feedback).
  `press_taper` T > 0 fades the press out over the plan's last T targets, so that at the end the finger holds
  the box instead of pushing it on past the goal."""
  task, configs, last = env.task, env.plan_configs, env.plan_length - 1
  rows = env.transit_rows

  def aim(target, in_transit, index):
    fade = jp.clip((last - index) / press_taper, 0.0, 1.0) if press_taper else 1.0
    press = pressed(target, gains.press_depth * fade)
    return jp.where(in_transit, target[3:5], press)

  def clock_targets(state):
    info = state.info
    later = {**info, **env.next_info(info, state_vector(state.pipeline_state))}
    return tuple(aim(env.current_target(i), env.in_transit(i), i[PLAN_INDEX]) for i in (info, later))

  def nearest_targets(state):
    here = nearest_plan_index(state.obs, configs, env.weights)
    k = jp.minimum(here + lookahead, last)
    k1 = jp.minimum(k + 1, last)
    return aim(configs[k], rows[k], k), aim(configs[k1], rows[k1], k1)

  def expert(state):
    now, later = (nearest_targets if lookahead else clock_targets)(state)
    return pd_action(state.obs, now, (later - now) / task.control_dt, task, gains)

  return expert


def expert_rollout(env, expert, states, horizon: int):
  """Trajectories (E, horizon, 12) of the expert alone from initial states (E, 12): the state after each step."""
  return jax.vmap(lambda x: trajectory(env, expert, env.reset_to(x, forward=False), horizon))(states)


def standardised_input(params, mean, std):
  """The same policy on standardised states z = (x − mean) / std: first layer W' = diag(std) W, b' = b + mean W."""
  layer = params["params"]["hidden_0"]
  kernel, bias = layer["kernel"], layer["bias"]
  new = {"kernel": kernel * std[:, None], "bias": bias + mean @ kernel}
  return {"params": {**params["params"], "hidden_0": new}}


def raw_input(params, mean, std):
  """The inverse of `standardised_input`: the policy of standardised-state parameters on raw states."""
  layer = params["params"]["hidden_0"]
  kernel = layer["kernel"] / std[:, None]
  return {"params": {**params["params"], "hidden_0": {"kernel": kernel, "bias": layer["bias"] - mean @ kernel}}}


def mixed_rollout(env: PlanRewardWrapper, expert: Callable, steps: int) -> Callable:
  """rollout(params, x0 (E, 12), key, beta) -> observations (E, steps, 12) and expert actions (E, steps, 3) along
  rollouts that act with the expert with probability beta at each step and with the policy otherwise."""

  def rollout(params, x0, key, beta):
    policy = networks.make_policy(params)

    def one(x, k):
      def body(state, kt):
        a_expert = expert(state)
        use_expert = jax.random.uniform(kt) < beta
        action = jp.where(use_expert, a_expert, policy(state.obs))
        return env.step(state, action), (state.obs, a_expert)

      return jax.lax.scan(body, env.reset_to(x, forward=False), jax.random.split(k, steps))[1]

    return jax.vmap(one)(x0, jax.random.split(key, x0.shape[0]))

  return rollout


def fit(optimizer, params, opt_state, obs, actions, steps: int, key, count, mean, std):
  """`steps` optimizer steps on minibatches drawn from the first `count` rows of (obs, actions). The fit sees
  the states standardised by (mean, std) (positions span metres, angular rates tens of rad/s: raw, Adam's
  one step size fits neither); `params` act on raw states, so they are mapped there and back."""
  # In the parameters' precision (float32, as Flax makes them) whatever the simulator's.
  dtype = jax.tree_util.tree_leaves(params)[0].dtype
  mean, std = mean.astype(dtype), std.astype(dtype)

  def loss(p, o, a):
    o, a = o.astype(dtype), a.astype(dtype)
    return jp.mean(jp.sum((networks.apply_policy(p, (o - mean) / std) - a) ** 2, axis=-1))

  def body(carry, k):
    p, s = carry
    idx = jax.random.randint(k, (MINIBATCH,), 0, count)
    value, grads = jax.value_and_grad(loss)(p, obs[idx], actions[idx])
    updates, s = optimizer.update(grads, s, p)
    return (optax.apply_updates(p, updates), s), value

  start = standardised_input(params, mean, std)
  (params, opt_state), values = jax.lax.scan(body, (start, opt_state), jax.random.split(key, steps))
  return raw_input(params, mean, std), opt_state, jp.mean(values[-100:])


def reaches_stop(config, error: float) -> bool:
  """Whether a validation error ends the imitation (`imitation_stop_error`; never when it is unset)."""
  return config.imitation_stop_error is not None and error <= config.imitation_stop_error


class Imitation:
  """The compiled pieces of a trainer's imitation start: mixed rollouts with expert labels, and the fit."""

  def __init__(self, trainer, config):
    # `config` is the run's: a shared trainer (train.trainer.get_trainer) may hold another run's imitation and
    # validation-length settings, which are not part of what it compiles.
    if not config.imitation_iterations:
      raise BoxstepError("imitation: imitation_iterations is 0")
    self.trainer, self.config = trainer, config
    # Shared by the imitations of one compiled trainer (all its seeds) with the same expert and rollout length:
    # what the seed changes (states, keys) goes in as arguments. The compiled functions are built from the key's
    # settings alone, so a run can't reuse one compiled for another run's different setting.
    lookahead, taper, steps = config.imitation_lookahead, config.imitation_press_taper, config.imitation_steps
    key = ("imitation", lookahead, taper, steps)
    if key not in trainer.compiled_extras:
      expert = tracking_expert(trainer.env, lookahead, taper)
      trainer.compiled_extras[key] = (jax.jit(mixed_rollout(trainer.env, expert, steps)),
                                      jax.jit(functools.partial(fit, OPTIMIZER), static_argnums=4))
    self.rollout, self.fit = trainer.compiled_extras[key]

  def initial_states(self, key):
    t = self.trainer
    half = self.config.imitation_episodes // 2
    k1, k2 = jax.random.split(key)
    return jp.concatenate([sample_states(k1, t.regions, t.task, "G1", half, t.sampler),
                           sample_states(k2, t.regions, t.task, "G2", half, t.sampler)])

  def validate(self, state, params):
    error, success = self.trainer.validation_final_error(state.replace(params=params),
                                                         self.config.validation_rollout_steps)
    return float(error), float(success)

  def run(self, state, key, progress: Callable[[dict], None] | None = None):
    """DAgger from `state`'s parameters; returns the parameters of the best-validated iteration, their
    validation final error and the rows of imitation.jsonl."""
    c = self.config
    per_iteration = c.imitation_episodes * (c.imitation_steps // KEEP_EVERY)
    capacity = per_iteration * c.imitation_iterations
    params = state.params
    history, best, count = [], (math.inf, params), 0
    for i in range(c.imitation_iterations):
      t0 = time.perf_counter()
      key, k_states, k_mix, k_fit = jax.random.split(key, 4)
      beta = BETA_DECAY ** i
      o, a = self.rollout(params, self.initial_states(k_states), k_mix, beta)
      o = o[:, KEEP_EVERY - 1::KEEP_EVERY].reshape(-1, 12)
      a = a[:, KEEP_EVERY - 1::KEEP_EVERY].reshape(-1, 3)
      finite = np.asarray(jp.all(jp.isfinite(o), axis=1) & jp.all(jp.isfinite(a), axis=1))
      o, a = o[finite], a[finite]
      if i == 0:  # the data set in the simulator's precision, its room for all iterations taken at once
        obs, actions = jp.zeros((capacity, 12), o.dtype), jp.zeros((capacity, 3), a.dtype)
      obs = jax.lax.dynamic_update_slice(obs, o, (count, 0))
      actions = jax.lax.dynamic_update_slice(actions, a, (count, 0))
      count += int(o.shape[0])
      if i == 0:  # the expert's own states fix the standardisation (and so Adam's frame) for the whole run
        mean, std = jp.mean(o, axis=0), jp.maximum(jp.std(o, axis=0), 1e-3)
        # Placed as the fit's outputs are: an uncommitted state is another input sharding, and the fit
        # compiled a second time at the next iteration.
        opt_state = jax.device_put(OPTIMIZER.init(standardised_input(params, mean, std)), self.trainer.replicated)
      params, opt_state, fit_loss = self.fit(params, opt_state, obs, actions, c.imitation_fit_steps, k_fit,
                                             count, mean, std)
      error, success = self.validate(state, params)
      row = {"iteration": i, "beta": beta, "labelled_states": count, "fit_loss": float(fit_loss),
             "validation_final_error": error, "validation_success": success,
             "seconds": round(time.perf_counter() - t0, 2)}
      history.append(row)
      if error < best[0]:  # a NaN is never the best
        best = (error, params)
      if progress is not None:
        progress(row)
      if reaches_stop(c, error):
        break
    return best[1], best[0], history
