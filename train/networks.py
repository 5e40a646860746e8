"""The policy of Table 2: a deterministic MLP 12 → 32 → 16 → 8 → 3, ELU, linear output, 1107 parameters.

Weights and biases are initialised randomly and then multiplied by a user-set scale (paper, 5.1: the
network must start out able to output forces large enough to move the box). Other hidden sizes
(`TrainConfig.hidden_sizes`) are a deviation from Table 2, for testing whether its capacity limits what is
learnt; the sizes are read back from the parameters' shapes, so a policy is applied from its parameters alone.
"""

from __future__ import annotations

from typing import Callable

import flax.linen as nn
import jax
import jax.numpy as jp

from boxstep_brax.env import ACTION_SIZE, STATE_SIZE

HIDDEN_SIZES = (32, 16, 8)
TABLE2_PARAMETERS = 1107


class PolicyMLP(nn.Module):
  hidden_sizes: tuple[int, ...] = HIDDEN_SIZES
  action_size: int = ACTION_SIZE

  @nn.compact
  def __call__(self, obs):
    x = obs
    # Random biases too (the paper initialises both), so that init_scale scales a non-trivial offset.
    bias_init = nn.initializers.uniform(scale=0.1)
    for i, size in enumerate(self.hidden_sizes):
      x = nn.elu(nn.Dense(size, bias_init=bias_init, name=f"hidden_{i}")(x))
    return nn.Dense(self.action_size, bias_init=bias_init, name="output")(x)


def parameter_count(params) -> int:
  return sum(int(p.size) for p in jax.tree_util.tree_leaves(params))


def init_policy_params(key, init_scale: float = 1.0, hidden_sizes: tuple[int, ...] = HIDDEN_SIZES):
  params = PolicyMLP(hidden_sizes=tuple(hidden_sizes)).init(key, jp.zeros(STATE_SIZE))
  params = jax.tree_util.tree_map(lambda p: p * init_scale, params)
  n = parameter_count(params)
  assert tuple(hidden_sizes) != HIDDEN_SIZES or n == TABLE2_PARAMETERS, (
      f"policy has {n} parameters, Table 2 says {TABLE2_PARAMETERS}")
  return params


def hidden_sizes_of(params) -> tuple[int, ...]:
  """The hidden layer widths of a PolicyMLP's parameters (static: read from shapes)."""
  layers = params["params"]
  return tuple(int(layers[f"hidden_{i}"]["kernel"].shape[1]) for i in range(len(layers) - 1))


def apply_policy(params, obs):
  return PolicyMLP(hidden_sizes=hidden_sizes_of(params)).apply(params, obs)


def make_policy(params, normalizer=None) -> Callable[[jax.Array], jax.Array]:
  """obs (…, 12) -> action (…, 3) in the env's [-1, 1] units, deterministic."""
  from brax.training.acme import running_statistics

  def policy(obs):
    if normalizer is not None:
      obs = running_statistics.normalize(obs, normalizer)
    return apply_policy(params, obs)

  return policy
