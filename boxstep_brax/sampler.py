"""Algorithm 1 of the paper: sampling initial states near the plan, with the finger at an admissible contact.

Sampling regions (section 4.3, "Partitioning G" in 5.1). G is the convex hull of the plan's box positions
projected on the ground plane; the world is planar (y ≡ 0), so G is the interval [min_k x_o,k, max_k x_o,k].
G1 is the part of G where the box stands wholly on the floor before the riser (x_o ≤ step_x − a), G2 the part
where it stands wholly on the step top (step_x + a ≤ x_o ≤ step_end − a), a the box half side. With
`g2_overhang`, G2 starts at the riser instead (step_x ≤ x_o): boxes whose centre is over the step top and whose
rear overhangs the floor, which is where a plan's roll over the edge leaves the box (x_o ≈ 1.05 on the default
task) and where its finger relocation happens; the whole-box G2 never samples them. G1 and G2 then meet at the
riser but for the band step_x − a < x_o < step_x, where no box can rest on the floor.

One sample (Algorithm 1):
- x_o ~ U(region); z_o = resting height + U[0, ε] with ε = `SamplerConfig.lift_max` (default: the task's
  `max_contact_gap`, the paper's single ε). `geometry.resting_z` puts the bottom on the highest surface under
  the footprint, so a box straddling the riser rests on the step's edge, never inside it.
- θ_o ~ U{0, π/2}: the square's two resting orientations.
- The finger (section 5.1): on the vertical face away from the step (the face nearer x = 0) at a height
  z_o + U(−s, s), s = `contact_span`; if the box's centre is over the step top, with probability
  `top_contact_prob` instead above the top face at x_o + U(−s, s). Gap to the face ~ U[0, max_contact_gap].
  θ_m = 0: a sphere's angle changes no contact, and the loss ignores it by default (see `loss`).
- Velocities, a bounded set shaped by the contact conditions of the unperturbed box (resting on its
  support, finger at its face):
    ẋ_o ~ U[−box_vx_back, box_vx_forward]   mostly forward: the task pushes the box toward +x and G2 states
                                            should teach braking on the top;
    θ̇_o ~ U[−box_omega_max, box_omega_max];
    ż_o = a·|θ̇_o| + U[0, box_vz_max]      a resting box must not move into its support: a bottom corner
                                            sinks at a·|θ̇_o| − ż_o, so ż_o is lifted by a·|θ̇_o|;
    finger velocity = the box's velocity at the contact point + U[−finger_rel_v_max, finger_rel_v_max]²
                      (the finger moves with its contact, so the sample neither flies off nor rams the box
                      on average), θ̇_m ~ U[−finger_omega_max, finger_omega_max].

Everything after `sampling_regions` is pure JAX: one `sample_states` call draws a batch and jits.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jp
import numpy as np

from boxstep_brax.errors import BoxstepError
from boxstep_brax.geometry import finger_on_pushing_side, finger_on_top, floor_height, resting_z
from boxstep_brax.plan import Plan
from boxstep_brax.task import TaskSpec

REGION_NAMES = ("G", "G1", "G2")
MIN_REGION_WIDTH = 1e-6  # metres; a narrower interval is a plan that does not move the box there


@dataclasses.dataclass(frozen=True)
class SamplingRegions:
  """The intervals of box x that Algorithm 1 samples from: G (all), G1 (floor before the step), G2 (step)."""

  G: tuple[float, float]
  G1: tuple[float, float]
  G2: tuple[float, float]

  def interval(self, region: str) -> tuple[float, float]:
    if region not in REGION_NAMES:
      raise BoxstepError(f"sampling region must be one of {', '.join(REGION_NAMES)}, got {region!r}")
    return getattr(self, region)

  def contains(self, x_o, region: str = "G"):
    """Whether box x positions lie in a region (Algorithm 3's test for leaving G); JAX-traceable."""
    lo, hi = self.interval(region)
    x_o = jp.asarray(x_o)
    return (x_o >= lo) & (x_o <= hi)


def sampling_regions(plan: Plan, task: TaskSpec | None = None, g2_overhang: bool = False,
                     past_goal: float = 0.0) -> SamplingRegions:
  """G, G1, G2 from a plan's box positions (G2 from the riser with `g2_overhang`; G and G2 reach `past_goal`
  metres beyond the plan's farthest box position, as far as a box stands on the step); a plan that cannot
  define one of them raises `BoxstepError`."""
  if not (math.isfinite(past_goal) and past_goal >= 0):
    raise BoxstepError(f"sampling regions: past_goal={past_goal!r} must be a finite number >= 0")
  task = plan.task if task is None else task
  a = task.box_half
  x = np.asarray(plan.box, dtype=float)[:, 0]
  g = (float(x.min()), float(x.max()))
  if g[1] - g[0] < MIN_REGION_WIDTH:
    raise BoxstepError(f"plan: the box never moves along x (all states at x_o = {g[0]:.4g}), so the sampling "
                       "region G is a single point")
  g1 = (g[0], min(g[1], task.step_x - a))
  if g1[1] - g1[0] < MIN_REGION_WIDTH:
    raise BoxstepError(f"plan: the box is never wholly on the floor before the step (needs x_o <= "
                       f"step_x - box_half = {task.step_x - a:.4g}; plan x_o spans [{g[0]:.4g}, {g[1]:.4g}]), "
                       "so the sampling region G1 is empty")
  g2_start = task.step_x if g2_overhang else task.step_x + a
  g2 = (max(g[0], g2_start), min(g[1], task.step_end - a))
  if past_goal > 0:
    g = (g[0], max(g[1], min(g[1] + past_goal, task.step_end - a)))
    g2 = (g2[0], max(g2[1], min(g2[1] + past_goal, task.step_end - a)))
  if g2[1] - g2[0] < MIN_REGION_WIDTH:
    raise BoxstepError(f"plan: the box never stands on the step (needs x_o in [{g2_start:.4g}, "
                       f"{task.step_end - a:.4g}]; plan x_o spans [{g[0]:.4g}, {g[1]:.4g}]), so the sampling "
                       "region G2 is empty")
  return SamplingRegions(G=g, G1=g1, G2=g2)


@dataclasses.dataclass(frozen=True)
class SamplerConfig:
  """The sampler's bounds (see the module docstring for why each is what it is)."""

  lift_max: float | None = None  # ε of Algorithm 1; None: the task's max_contact_gap
  top_contact_prob: float = 0.5
  box_vx_back: float = 0.1
  box_vx_forward: float = 0.5
  box_vz_max: float = 0.1
  box_omega_max: float = 0.5
  finger_rel_v_max: float = 0.25
  finger_omega_max: float = 1.0

  def __post_init__(self):
    for f in dataclasses.fields(self):
      v = getattr(self, f.name)
      if v is None and f.name == "lift_max":
        continue
      if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0):
        raise BoxstepError(f"sampler config: {f.name}={v!r} must be a finite number >= 0")
    if self.top_contact_prob > 1:
      raise BoxstepError(f"sampler config: top_contact_prob={self.top_contact_prob} must be in [0, 1]")

  def lift(self, task: TaskSpec) -> float:
    return task.max_contact_gap if self.lift_max is None else self.lift_max


DEFAULT_SAMPLER = SamplerConfig()


def velocity_at(box_pose, box_velocity, point):
  """World velocity of a point fixed to the box (θ about +y: a point at offset d moves θ̇·(d_z, −d_x))."""
  d = point - box_pose[:2]
  return box_velocity[:2] + box_velocity[2] * jp.stack([d[1], -d[0]])


def sample_state(key, interval, task: TaskSpec, config: SamplerConfig = DEFAULT_SAMPLER):
  """One Algorithm 1 state (12,) with x_o ~ U(interval); `interval` = (lo, hi) may be a traced array."""
  lo, hi = jp.asarray(interval, dtype=float)
  a = task.box_half
  keys = jax.random.split(key, 10)

  def u(k, low, high):
    return jax.random.uniform(k, (), minval=low, maxval=high)

  x_o = u(keys[0], lo, hi)
  z_o = resting_z(x_o, task) + u(keys[1], 0.0, config.lift(task))
  theta_o = jp.where(jax.random.bernoulli(keys[2]), jp.pi / 2, 0.0)
  box = jp.stack([x_o, z_o, theta_o])

  # "On the step" by the unperturbed support: the box's centre is over the step top.
  on_step = floor_height(x_o, task) > 0
  on_top = on_step & jax.random.bernoulli(keys[3], config.top_contact_prob)
  along = u(keys[4], -1.0, 1.0)
  gap = u(keys[5], 0.0, task.max_contact_gap)
  finger_xz = jp.where(on_top, finger_on_top(box, along, gap, task), finger_on_pushing_side(box, along, gap, task))

  omega_o = u(keys[6], -config.box_omega_max, config.box_omega_max)
  v_o = jp.stack([u(keys[7], -config.box_vx_back, config.box_vx_forward),
                  a * jp.abs(omega_o) + u(keys[8], 0.0, config.box_vz_max),
                  omega_o])
  k_rel, k_spin = jax.random.split(keys[9])
  # The point of the box face nearest the finger: where the finger would touch.
  reach = task.finger_radius + gap
  contact_point = jp.where(on_top, finger_xz - jp.stack([0.0, reach]), finger_xz + jp.stack([reach, 0.0]))
  v_rel = jax.random.uniform(k_rel, (2,), minval=-config.finger_rel_v_max, maxval=config.finger_rel_v_max)
  v_m = jp.concatenate([velocity_at(box, v_o, contact_point) + v_rel,
                        u(k_spin, -config.finger_omega_max, config.finger_omega_max)[None]])
  return jp.concatenate([box, finger_xz, jp.zeros(1), v_o, v_m])


@functools.partial(jax.jit, static_argnames=("n", "task", "config"))
def sample_batch(key, interval, n: int, task: TaskSpec, config: SamplerConfig = DEFAULT_SAMPLER):
  """|B| = n Algorithm 1 states (n, 12) from one interval (a traced (2,) array: the trainer may pick the
  region per epoch inside its own jit)."""
  return jax.vmap(lambda k: sample_state(k, interval, task, config))(jax.random.split(key, n))


def sample_states(key, regions: SamplingRegions, task: TaskSpec, region: str, n: int,
                  config: SamplerConfig = DEFAULT_SAMPLER):
  """|B| = n Algorithm 1 states (n, 12) from region 'G', 'G1' or 'G2'."""
  if not isinstance(n, int) or n < 1:
    raise BoxstepError(f"sample_states: n must be an integer >= 1, got {n!r}")
  return sample_batch(key, jp.asarray(regions.interval(region)), n, task, config)
