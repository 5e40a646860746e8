"""Eq. (1) of the paper: the per-state loss L(x, x_d) that the APG learner minimises.

  L = w_og ‖q^o − q^g‖² + w_oo* ‖q^o − q^o_d‖² + w_mm* ‖q^m − q^m_d‖²
      + w_ov ‖v^o‖² + w_mv ‖v^m‖² + w_mo |g(x)|

on the planar state x = (x_o, z_o, θ_o, x_m, z_m, θ_m, ẋ_o, ż_o, θ̇_o, ẋ_m, ż_m, θ̇_m) (section 5.1) and a
target x_d = (q^o_d, q^m_d), the box and finger poses of a plan state.

How the norms treat angles (a choice the paper leaves open):

- Goal term: position only. The goal's θ is free (section 5, "arbitrary orientations incur no cost").
- Box-to-plan term: (Δx, Δz) plus the angle difference wrapped modulo π/2 into [−π/4, π/4). The box is
  square, so θ and θ + π/2 are the same body in the same place; a plan that rolls the box a quarter turn
  is tracked by a box that slides, and the error never exceeds (π/4)² however often the box has rolled.
- Finger-to-plan term: position only by default (`finger_angle_scale = 0`). The finger is a sphere, so
  its angle changes no contact geometry, and the CMGMP plans carry the box's angle as the finger's θ_m
  (a contact-frame artefact): tracking it would ask the 0.02 N·m torque limit to spin the sphere a
  quarter turn for nothing, and would skew the nearest-plan-state search toward plan states whose θ_m
  happens to match. `finger_angle_scale = 1` gives the paper's literal pose norm, the angle difference
  then wrapped modulo 2π into [−π, π).
- Velocities: all three components (linear and angular) of v^o and v^m.

The wrapped differences are piecewise linear with slope 1, so every term has a finite gradient
everywhere; the gap uses `geometry.finger_gap`, whose norm is guarded at the boundary, and |g| is
differentiable except at g = 0 where JAX takes the subgradient 1 (finite).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jp

from boxstep_brax.errors import BoxstepError
from boxstep_brax.geometry import finger_gap, wrap_angle
from boxstep_brax.task import TaskSpec

QUARTER_TURN = math.pi / 2


@dataclasses.dataclass(frozen=True)
class LossWeights:
  """The weights of eq. (1), plus the scale of the angle component inside each pose norm."""

  w_og: float = 0.0
  w_oo: float = 0.0
  w_mm: float = 0.0
  w_ov: float = 0.0
  w_mv: float = 0.0
  w_mo: float = 0.0
  box_angle_scale: float = 1.0
  finger_angle_scale: float = 0.0

  def __post_init__(self):
    for f in dataclasses.fields(self):
      v = getattr(self, f.name)
      if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0):
        raise BoxstepError(f"loss weights: {f.name}={v!r} must be a finite number >= 0")
      object.__setattr__(self, f.name, float(v))

  @property
  def uses_plan(self) -> bool:
    return self.w_oo > 0 or self.w_mm > 0

  def replace(self, **changes) -> "LossWeights":
    return dataclasses.replace(self, **changes)


UNGUIDED = LossWeights(w_og=30.0, w_ov=0.5, w_mv=0.5, w_mo=1.0)
"""Section 5.1, unguided training: goal, velocities and contact; no plan terms."""

GUIDED_W_OG = 0.0
"""The paper lists the guided weights without w_og; we read that as 0, as the unguided list omits the plan
terms. The plan ends at the goal, and the target clamps at the plan's last state, so the tracking terms carry
the box there. A goal term is still settable (`TrainConfig.guided_w_og`). Measured (CPU, 2026-12-15, one
seed, |B| = N = 32, dagger_stride = 8, 600 epochs, 16 G1 episodes): with w_og = 0 the policy had begun to
pivot the box over the edge (mean angle off resting 0.29 rad, error 1.76 m); with w_og = 1 it pushed the box
against the riser and stopped (0.07 rad, 1.75 m). A w_og of 1 also adds a near-constant ~2-4 (the squared
distance to the goal) to a loss whose tracking part is ~0.1-0.5, which hides the tracking progress in the
logged and validation losses."""

GUIDED = LossWeights(w_og=GUIDED_W_OG, w_oo=25.0, w_mm=2.0, w_ov=0.125, w_mv=0.0, w_mo=0.0)
"""Section 5.1, guided training (w_og: see `GUIDED_W_OG`)."""


class LossTerms(NamedTuple):
  """The unweighted terms of eq. (1) (a pytree: vmaps and jits like an array)."""

  og: jax.Array  # ‖p^o − p^g‖², box position to goal position
  oo: jax.Array  # ‖q^o − q^o_d‖², box pose to the target (plan) box pose
  mm: jax.Array  # ‖q^m − q^m_d‖², finger pose to the target finger pose
  ov: jax.Array  # ‖v^o‖²
  mv: jax.Array  # ‖v^m‖²
  mo: jax.Array  # |g(x)|, the finger-box gap

  def as_metrics(self, prefix: str = "loss/") -> dict[str, jax.Array]:
    return {prefix + name: value for name, value in self._asdict().items()}


def wrap_quarter_turn(theta):
  """Angle wrapped to [−π/4, π/4): the orientation error of a square, which looks alike every π/2."""
  return (theta + QUARTER_TURN / 2) % QUARTER_TURN - QUARTER_TURN / 2


def box_pose_error_sq(pose, target, angle_scale: float = 1.0):
  """‖q^o − q^o_d‖² with the angle taken modulo the square's quarter-turn symmetry."""
  pose, target = jp.asarray(pose), jp.asarray(target)
  d_pos = pose[:2] - target[:2]
  d_theta = wrap_quarter_turn(pose[2] - target[2])
  return jp.sum(d_pos ** 2) + angle_scale * d_theta ** 2


def finger_pose_error_sq(pose, target, angle_scale: float = 1.0):
  """‖q^m − q^m_d‖² with the angle wrapped to [−π, π)."""
  pose, target = jp.asarray(pose), jp.asarray(target)
  d_pos = pose[:2] - target[:2]
  d_theta = wrap_angle(pose[2] - target[2])
  return jp.sum(d_pos ** 2) + angle_scale * d_theta ** 2


def loss_terms(x, x_d, goal, weights: LossWeights, task: TaskSpec) -> LossTerms:
  """Each term of eq. (1) for state `x` (12,), target `x_d` (6,: box pose, finger pose), `goal` ((2,) or
  (3,); only its position is used). `weights` supplies only the angle scales here."""
  x, x_d, goal = jp.asarray(x), jp.asarray(x_d), jp.asarray(goal)
  box, finger = x[0:3], x[3:6]
  return LossTerms(
      og=jp.sum((box[:2] - goal[:2]) ** 2),
      oo=box_pose_error_sq(box, x_d[0:3], weights.box_angle_scale),
      mm=finger_pose_error_sq(finger, x_d[3:6], weights.finger_angle_scale),
      ov=jp.sum(x[6:9] ** 2),
      mv=jp.sum(x[9:12] ** 2),
      mo=jp.abs(finger_gap(box, finger[:2], task)),
  )


def weighted_sum(terms: LossTerms, weights: LossWeights):
  """Σ w_i · term_i: eq. (1) from its terms."""
  return (weights.w_og * terms.og + weights.w_oo * terms.oo + weights.w_mm * terms.mm
          + weights.w_ov * terms.ov + weights.w_mv * terms.mv + weights.w_mo * terms.mo)


def loss(x, x_d, goal, weights: LossWeights, task: TaskSpec):
  """Eq. (1): L(x, x_d) for one state; pure, jit/vmap/grad-able."""
  return weighted_sum(loss_terms(x, x_d, goal, weights, task), weights)


def configuration_distance_sq(q, q_d, weights: LossWeights):
  """The plan-tracking part of eq. (1), w_oo*‖q^o − q^o_d‖² + w_mm*‖q^m − q^m_d‖², on 6-dim
  configurations: the distance that picks a state's target on the plan (the target starts where tracking
  it costs least)."""
  q, q_d = jp.asarray(q), jp.asarray(q_d)
  return (weights.w_oo * box_pose_error_sq(q[0:3], q_d[0:3], weights.box_angle_scale)
          + weights.w_mm * finger_pose_error_sq(q[3:6], q_d[3:6], weights.finger_angle_scale))


def nearest_plan_index(x, plan_configs, weights: LossWeights):
  """Index of the plan configuration (rows of `plan_configs`, (N, 6)) nearest to state `x`'s
  configuration (paper, "Defining a Target State"); ties go to the earliest index."""
  if not weights.uses_plan:
    raise BoxstepError("nearest plan state: the weights have w_oo = w_mm = 0, so no plan distance is defined")
  q = jp.asarray(x)[:6]
  d = jax.vmap(lambda q_d: configuration_distance_sq(q, q_d, weights))(jp.asarray(plan_configs))
  return jp.argmin(d).astype(jp.int32)
