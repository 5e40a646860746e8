"""The guided targets: the plan's states, with a finger transit round the box at each relocation."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from boxstep_brax.geometry import finger_gap, floor_height
from boxstep_brax.guidance import guidance_targets, relocation_transit
from boxstep_brax.task import DEFAULT_TASK as T

SPEED = 0.5


@pytest.fixture(scope="module")
def plan():
  from planners.cmgmp import plan_motion
  plan = plan_motion(seed=1).plan  # pivots onto the step, then one relocation from the box's top to its rear
  assert plan.relocation.sum() == 1
  return plan


def clear_of_box_and_ground(points, box_pose, margin=1e-9):
  with jax.enable_x64(True):
    gaps = np.array([float(finger_gap(np.asarray(box_pose), p, T)) for p in points])
  ground = np.asarray(floor_height(points[:, 0], T)) + T.finger_radius
  return bool(np.all(gaps >= -margin) and np.all(points[:, 1] >= ground - margin))


def test_speed_zero_gives_the_plan_states_as_they_are(plan):
  targets, in_transit = guidance_targets(plan, 0.0)
  np.testing.assert_array_equal(targets, np.concatenate([plan.box, plan.finger], axis=1))
  assert not in_transit.any()


def test_a_transit_holds_the_box_and_moves_the_finger_round_it_at_the_speed(plan):
  targets, in_transit = guidance_targets(plan, SPEED)
  # Outside the transit, the plan's own states in their order.
  np.testing.assert_array_equal(targets[~in_transit], np.concatenate([plan.box, plan.finger], axis=1))
  k = int(np.flatnonzero(plan.relocation)[0])
  transit = np.flatnonzero(in_transit)
  assert transit[0] == k and np.all(np.diff(transit) == 1)  # one block, where the plan jumped
  np.testing.assert_array_equal(targets[transit, 0:3], np.tile(plan.box[k - 1], (len(transit), 1)))
  # From the old contact to the new one, no step longer than speed × dt.
  finger = targets[transit[0] - 1:transit[-1] + 2, 3:5]
  np.testing.assert_allclose(finger[0], plan.finger[k - 1, :2])
  np.testing.assert_allclose(finger[-1], plan.finger[k, :2])
  steps = np.linalg.norm(np.diff(finger, axis=0), axis=1)
  assert steps.max() <= SPEED * T.control_dt + 1e-9
  length = steps.sum()
  straight = np.linalg.norm(plan.finger[k, :2] - plan.finger[k - 1, :2])
  assert length > straight  # round the box, not through it
  assert len(transit) + 1 == int(np.ceil(length / (SPEED * T.control_dt) - 1e-9))
  assert clear_of_box_and_ground(targets[transit, 3:5], plan.box[k - 1])


def side(box_pose, which):
  x, z = box_pose[:2]
  off = T.box_half + T.finger_radius
  return np.array({"left": (x - off, z), "right": (x + off, z), "top": (x, z + off)}[which])


def test_the_short_way_round_unless_it_goes_through_the_floor():
  box = np.array([0.0, T.box_half, 0.0])  # on the floor
  # Left face to top: the short way, over the top-left corner.
  path = relocation_transit(box, side(box, "left"), side(box, "top"), T, SPEED)
  assert path[:, 0].min() < box[0] - T.box_half and path[:, 0].max() <= box[0] + 1e-9
  # Left face to right face: both ways are as long; the one under the box is in the floor, so over the top.
  path = relocation_transit(box, side(box, "left"), side(box, "right"), T, SPEED)
  assert path[:, 1].max() > box[1] + T.box_half + T.finger_radius
  assert clear_of_box_and_ground(path, box)


def test_a_turned_box_is_walked_round_in_its_own_frame():
  box = np.array([0.0, 0.6, 0.3])  # held up in the air, turned: only the box is in the way
  theta = box[2]
  rot = np.array([[np.cos(theta), np.sin(theta)], [-np.sin(theta), np.cos(theta)]])
  start = box[:2] + rot @ np.array([-(T.box_half + T.finger_radius), 0.0])
  end = box[:2] + rot @ np.array([T.box_half + T.finger_radius, 0.0])
  path = relocation_transit(box, start, end, T, SPEED)
  assert clear_of_box_and_ground(path, box)


def test_bad_speed_is_refused(plan):
  for bad in (-0.1, float("nan"), float("inf")):
    with pytest.raises(ValueError, match="transit_speed"):
      guidance_targets(plan, bad)


def test_the_guided_reward_targets_the_transit(plan):
  from boxstep_brax.env import BoxStepEnv
  from boxstep_brax.loss import GUIDED
  from boxstep_brax.reward import PlanRewardWrapper

  env = BoxStepEnv(T, solver_iterations=1)
  with_transit = PlanRewardWrapper(env, plan, GUIDED, transit_speed=SPEED)
  targets, in_transit = guidance_targets(plan, SPEED)
  assert with_transit.plan_length == len(targets) == len(plan) + in_transit.sum()
  assert PlanRewardWrapper(env, plan, GUIDED, transit_speed=0.0).plan_length == len(plan)
  # A finger halfway round the box, the box where the plan left it: the nearest target is in the transit.
  middle = int(np.flatnonzero(in_transit)[in_transit.sum() // 2])
  x = np.concatenate([targets[middle], np.zeros(6)])
  assert int(with_transit.first_index(x)) == middle


# -- an episode's own transit --------------------------------------------------------------------------

def test_a_straight_way_through_the_box_is_told_from_one_past_it():
  from boxstep_brax.guidance import crosses_box
  box = np.array([1.8, T.step_height + T.box_half, 0.0])  # on the step
  top, rear = side(box, "top"), side(box, "left")
  assert bool(crosses_box(box, top, rear - [0.0, 0.1], T))
  assert not bool(crosses_box(box, rear, rear - [0.0, 0.1], T))         # down the rear face
  assert not bool(crosses_box(box, top, top + [0.2, 0.0], T))           # along the top face
  assert not bool(crosses_box(box, rear - [0.3, 0.0], rear - [0.1, 0.0], T))  # in free space behind it


@pytest.fixture(scope="module")
def top_face_episode(plan):
  """A finger on the top face of a box on the step (Algorithm 1's top-face sample), with its first targets."""
  from boxstep_brax.env import BoxStepEnv
  from boxstep_brax.loss import GUIDED
  from boxstep_brax.reward import PlanRewardWrapper

  wrapper = PlanRewardWrapper(BoxStepEnv(T, solver_iterations=1), plan, GUIDED, transit_speed=SPEED,
                              episode_transits=True)
  box = np.array([1.8, T.step_height + T.box_half, 0.0])
  x0 = np.concatenate([box, side(box, "top") + [0.05, 0.02], [0.0], np.zeros(6)])
  with jax.enable_x64(True):
    from boxstep_brax.guidance import episode_transit
    from boxstep_brax.reward import EPISODE_STEP, PLAN_INDEX, TRANSIT, TRANSIT_STEPS
    index = wrapper.first_index(x0)
    transit, steps = episode_transit(x0, wrapper.target(index), T, SPEED)
    info = {PLAN_INDEX: index, EPISODE_STEP: np.int32(0), TRANSIT: transit, TRANSIT_STEPS: steps}
    infos, targets = [info], [np.asarray(wrapper.current_target(info))]
    for _ in range(int(steps) + 3):
      info = dict(info, **wrapper.next_info(info, x0))
      infos.append(info)
      targets.append(np.asarray(wrapper.current_target(info)))
  return wrapper, x0, int(index), int(steps), infos, np.stack(targets)


def test_an_episode_from_the_top_face_starts_with_a_transit_of_its_own(top_face_episode):
  wrapper, x0, index, steps, infos, targets = top_face_episode
  first = np.asarray(wrapper.target(index))
  assert first[3] < first[0] - T.box_half  # the nearest plan state has the finger behind the box
  assert steps > 0
  during = targets[:steps]
  np.testing.assert_allclose(during[:, 0:3], np.tile(x0[0:3], (steps, 1)))  # the box held where it starts
  np.testing.assert_allclose(during[0, 3:5], x0[3:5])  # from the finger where it is
  # To the target's contact point moved with the box (the box starts a little off the plan's box).
  end = x0[0:2] + first[3:5] - first[0:2]
  moves = np.linalg.norm(np.diff(np.vstack([during[:, 3:5], end]), axis=0), axis=1)
  assert moves.max() <= SPEED * T.control_dt + 1e-9
  assert clear_of_box_and_ground(during[1:, 3:5], x0[0:3])
  # Then the plan from the nearest state on, one index a step; the plan index waited for the transit.
  assert [int(i["plan_index"]) for i in infos[:steps + 1]] == [index] * (steps + 1)
  np.testing.assert_allclose(targets[steps], first)
  np.testing.assert_allclose(targets[steps + 1], np.asarray(wrapper.target(index + 1)))


def test_a_finger_already_behind_the_box_gets_no_transit(plan, top_face_episode):
  from boxstep_brax.guidance import episode_transit
  wrapper = top_face_episode[0]
  box = np.array([1.8, T.step_height + T.box_half, 0.0])
  x0 = np.concatenate([box, side(box, "left") + [-0.02, 0.05], [0.0], np.zeros(6)])
  with jax.enable_x64(True):
    _, steps = episode_transit(x0, wrapper.target(wrapper.first_index(x0)), T, SPEED)
  assert int(steps) == 0


def test_episode_transits_need_a_speed(plan):
  from boxstep_brax.env import BoxStepEnv
  from boxstep_brax.errors import BoxstepError
  from boxstep_brax.loss import GUIDED
  from boxstep_brax.reward import PlanRewardWrapper
  from train.config import TrainConfig

  with pytest.raises(BoxstepError, match="transit_speed > 0"):
    PlanRewardWrapper(BoxStepEnv(T, solver_iterations=1), plan, GUIDED, episode_transits=True)
  with pytest.raises(BoxstepError, match="episode_transits needs relocation_transit_speed"):
    TrainConfig.create(overrides=["episode_transits=true"])


def test_the_wrapper_steps_an_episode_through_its_transit(top_face_episode):
  wrapper, x0, index, steps, _, targets = top_face_episode

  def run(x):
    state = wrapper.reset_to(x)
    first = (state.metrics["loss/mm"], state.info["transit_steps"])
    for _ in range(3):
      state = wrapper.step(state, np.zeros(3))
    return first, state.info["plan_index"], state.info["episode_step"], state.metrics["loss/mm"], state.reward

  with jax.enable_x64(True):
    (mm0, n), plan_index, k, mm3, reward = jax.jit(run)(x0)
  assert float(mm0) == 0.0 and int(n) == steps  # the transit starts at the finger
  assert int(plan_index) == index and int(k) == 3 and np.isfinite(float(reward))
  assert float(mm3) > 0.0  # the target has moved on, the finger (no force) has not


@pytest.mark.parametrize("speed", [0.0, SPEED])
def test_the_relocation_gate_holds_the_target_until_the_box_is_where_the_plan_relocates(plan, speed):
  from boxstep_brax.env import BoxStepEnv
  from boxstep_brax.loss import GUIDED
  from boxstep_brax.reward import EPISODE_STEP, PLAN_INDEX, PlanRewardWrapper

  gated = PlanRewardWrapper(BoxStepEnv(T, solver_iterations=1), plan, GUIDED, transit_speed=speed,
                            relocation_gate=0.05)
  table, in_transit = guidance_targets(plan, speed)
  # The gate is the last target before the relocation: its transit's first row, or the jump's new contact.
  gate = int(np.argmax(in_transit)) - 1 if speed else int(np.argmax(plan.relocation)) - 1
  assert not in_transit[gate] and np.allclose(table[gate + 1, 0:3], table[gate, 0:3])

  def next_index(index, box):
    x = np.concatenate([box, table[index, 3:6], np.zeros(6)])
    with jax.enable_x64(True):
      info = {PLAN_INDEX: np.int32(index), EPISODE_STEP: np.int32(0)}
      return int(gated.next_info(info, x)[PLAN_INDEX])

  at = table[gate, 0:3]
  behind = at - [0.1, 0.0, 0.0]   # 0.1 m short of where the plan relocates: farther than the gate
  assert next_index(gate, behind) == gate                           # waits
  assert next_index(gate, at + [0.04, 0.0, 0.0]) == gate + 1        # within the gate: on
  assert next_index(gate - 5, behind) == gate - 4                   # anywhere else the target advances
  assert next_index(gate + 1, behind) == gate + 2
  ungated = PlanRewardWrapper(BoxStepEnv(T, solver_iterations=1), plan, GUIDED, transit_speed=speed)
  with jax.enable_x64(True):
    info = {PLAN_INDEX: np.int32(gate), EPISODE_STEP: np.int32(0)}
    assert int(ungated.next_info(info, np.concatenate([behind, np.zeros(9)]))[PLAN_INDEX]) == gate + 1


def test_a_bad_relocation_gate_is_refused_in_one_line(plan):
  from boxstep_brax.env import BoxStepEnv
  from boxstep_brax.errors import BoxstepError
  from boxstep_brax.loss import GUIDED
  from boxstep_brax.reward import PlanRewardWrapper

  for bad in (-0.1, float("nan"), float("inf")):
    with pytest.raises(BoxstepError, match="relocation_gate"):
      PlanRewardWrapper(BoxStepEnv(T, solver_iterations=1), plan, GUIDED, transit_speed=SPEED, relocation_gate=bad)


def test_the_trainer_env_takes_the_gate_from_the_config_in_guided_mode_only(plan):
  from train.config import TrainConfig
  from train.trainer import make_env

  guided = TrainConfig.create(overrides=["relocation_gate=0.05", "relocation_transit_speed=0.5",
                                         "solver_iterations=1"])
  unguided = TrainConfig.create(overrides=["mode=unguided", "relocation_gate=0.05", "solver_iterations=1"])
  with jax.enable_x64(True):
    assert make_env(plan, guided).relocation_gate == 0.05
    assert make_env(plan, unguided).relocation_gate == 0.0
  # A run saved before the setting existed reads as no gate (what it trained with).
  old = TrainConfig.saved({k: v for k, v in guided.model_dump().items() if k != "relocation_gate"})
  assert old.relocation_gate == 0.0


def test_the_transit_finger_weight_scales_the_finger_term_on_transits_only(plan, top_face_episode):
  from boxstep_brax.env import BoxStepEnv
  from boxstep_brax.loss import GUIDED, LossTerms, weighted_sum
  from boxstep_brax.reward import EPISODE_STEP, PLAN_INDEX, TRANSIT_STEPS, PlanRewardWrapper

  plain, x0, index, steps, infos, _ = top_face_episode
  weighted = PlanRewardWrapper(BoxStepEnv(T, solver_iterations=1), plan, GUIDED, transit_speed=SPEED,
                               episode_transits=True, transit_finger_weight=10.0)
  terms = LossTerms(*(np.float64(v) for v in (0.3, 0.2, 0.1, 0.05, 0.02, 0.01)))
  with jax.enable_x64(True):  # the float64 terms, summed as the wrapper's own loss sums them below
    base = float(weighted_sum(terms, GUIDED))
  boosted = base + 9.0 * GUIDED.w_mm * 0.1
  _, in_transit = guidance_targets(plan, SPEED)
  on_table, off_table = int(np.argmax(in_transit)), int(np.argmax(~in_transit))

  def loss(wrapper, plan_index, episode_step=0, transit_steps=0):
    info = {PLAN_INDEX: np.int32(plan_index), EPISODE_STEP: np.int32(episode_step),
            TRANSIT_STEPS: np.int32(transit_steps)}
    with jax.enable_x64(True):
      return float(wrapper.weighted_loss(terms, info))

  assert not in_transit[index]                       # the top-face episode's plan state is no transit row
  assert loss(weighted, on_table) == pytest.approx(boosted)
  assert loss(weighted, off_table) == pytest.approx(base)
  assert loss(weighted, index, 0, steps) == pytest.approx(boosted)        # its own transit under way
  assert loss(weighted, index, steps, steps) == pytest.approx(base)       # done: the plan's target
  assert loss(plain, on_table) == pytest.approx(base)                     # the default weight: eq. (1)
  with jax.enable_x64(True):
    state = jax.jit(weighted.reset_to)(x0)
    unboosted = float(weighted_sum(LossTerms(*(state.metrics["loss/" + k] for k in LossTerms._fields)), GUIDED))
  assert float(state.metrics["loss/total"]) == pytest.approx(unboosted + 9.0 * GUIDED.w_mm
                                                             * float(state.metrics["loss/mm"]))


def test_a_bad_transit_finger_weight_is_refused_in_one_line(plan):
  from boxstep_brax.env import BoxStepEnv
  from boxstep_brax.errors import BoxstepError
  from boxstep_brax.loss import GUIDED
  from boxstep_brax.reward import PlanRewardWrapper
  from train.config import TrainConfig
  from train.trainer import make_env

  env = BoxStepEnv(T, solver_iterations=1)
  for bad in (0.5, float("nan"), float("inf")):
    with pytest.raises(BoxstepError, match="transit_finger_weight"):
      PlanRewardWrapper(env, plan, GUIDED, transit_speed=SPEED, transit_finger_weight=bad)
  with pytest.raises(BoxstepError, match="needs guided mode and a transit_speed"):
    PlanRewardWrapper(env, plan, GUIDED, transit_finger_weight=5.0)
  with pytest.raises(BoxstepError, match="transit_finger_weight needs relocation_transit_speed"):
    TrainConfig.create(overrides=["transit_finger_weight=5"])
  guided = TrainConfig.create(overrides=["transit_finger_weight=5", "relocation_transit_speed=0.5",
                                         "solver_iterations=1"])
  with jax.enable_x64(True):
    assert make_env(plan, guided).transit_finger_weight == 5.0
    assert make_env(plan, guided.model_copy(update={"mode": "unguided"})).transit_finger_weight == 1.0


def test_past_goal_hold_targets_a_box_past_the_goal_where_it_starts(plan):
  from boxstep_brax.env import BoxStepEnv
  from boxstep_brax.loss import GUIDED
  from boxstep_brax.reward import HOLD_OFFSET, PlanRewardWrapper

  held = PlanRewardWrapper(BoxStepEnv(T, solver_iterations=1), plan, GUIDED, past_goal_hold=True)
  plain = PlanRewardWrapper(BoxStepEnv(T, solver_iterations=1), plan, GUIDED)
  goal_box = np.asarray(T.goal_pose)
  finger_at_goal = plan.finger[-1] - np.append(plan.box[-1, :2] - goal_box[:2], 0.0)

  def state(dx, box_vx=0.0):
    box = goal_box + [dx, 0.0, 0.0]
    return np.concatenate([box, finger_at_goal + [dx, 0.0, 0.0], [box_vx], np.zeros(5)])

  past, short, crossing = state(0.3), state(-0.3), state(-0.01, box_vx=1.0)

  def run(x):
    s = held.reset_to(x)
    first = (s.info[HOLD_OFFSET], s.metrics["loss/oo"], s.metrics["loss/mm"])
    for _ in range(4):
      s = held.step(s, np.zeros(3))
    return first, s.info[HOLD_OFFSET], s.pipeline_state.qpos[0], s.metrics["loss/oo"]

  with jax.enable_x64(True):
    (offset0, oo0, mm0), offset, box_x, oo = jax.vmap(jax.jit(run))(np.stack([past, short, crossing]))
    index = int(plain.first_index(past))
    plain_target = np.asarray(plain.target(index))
    held_target = np.asarray(held.current_target({"plan_index": np.int32(index), HOLD_OFFSET: np.float64(0.3)}))
  assert index == plain.plan_length - 1  # the goal, the plain target of a box past it
  np.testing.assert_allclose(held_target, plain_target + [0.3, 0, 0, 0.3, 0, 0])
  np.testing.assert_allclose(np.asarray(offset0), [0.3, 0.0, 0.0], atol=1e-12)
  # Past the goal: the box and the finger are where the held target has them, a loss of zero.
  assert float(oo0[0]) < 1e-12 and float(mm0[0]) < 1e-12
  # Short of it and pushed through it: the goal stays the target, so passing it still costs.
  assert float(box_x[2]) > goal_box[0] and float(offset[2]) == 0.0 and float(oo[2]) > 0.0
  np.testing.assert_array_equal(np.asarray(offset), np.asarray(offset0))  # fixed at the start


@pytest.mark.parametrize("switch, needs", [("past_goal_hold", ["g_past_goal=0.5"]), ("target_catch_up", [])])
def test_a_guided_only_switch_is_refused_unguided_and_off_for_old_runs(plan, switch, needs):
  from boxstep_brax.env import BoxStepEnv
  from boxstep_brax.errors import BoxstepError
  from boxstep_brax.loss import UNGUIDED
  from boxstep_brax.reward import PlanRewardWrapper
  from train.config import TrainConfig
  from train.trainer import make_env

  with pytest.raises(BoxstepError, match=f"{switch} needs guided mode"):
    PlanRewardWrapper(BoxStepEnv(T, solver_iterations=1), plan, UNGUIDED, guided=False, **{switch: True})
  guided = TrainConfig.create(overrides=[f"{switch}=true", *needs, "solver_iterations=1"])
  unguided = TrainConfig.create(overrides=["mode=unguided", f"{switch}=true", "solver_iterations=1"])
  with jax.enable_x64(True):
    assert getattr(make_env(plan, guided), switch) and not getattr(make_env(plan, unguided), switch)
  assert switch not in unguided.epoch_settings()
  old = TrainConfig.saved({k: v for k, v in guided.model_dump().items() if k != switch})
  assert getattr(old, switch) is False


def test_target_catch_up_moves_the_target_to_a_box_ahead_of_the_clock_and_not_behind_it(plan):
  from boxstep_brax.env import BoxStepEnv
  from boxstep_brax.loss import GUIDED
  from boxstep_brax.reward import EPISODE_STEP, PLAN_INDEX, PlanRewardWrapper

  caught = PlanRewardWrapper(BoxStepEnv(T, solver_iterations=1), plan, GUIDED, target_catch_up=True)
  plain = PlanRewardWrapper(BoxStepEnv(T, solver_iterations=1), plan, GUIDED)
  table = np.asarray(caught.plan_configs)

  def next_index(wrapper, index, box):
    x = np.concatenate([box, table[index, 3:6], np.zeros(6)])
    with jax.enable_x64(True):
      info = {PLAN_INDEX: np.int32(index), EPISODE_STEP: np.int32(0)}
      return int(jax.jit(wrapper.next_info)(info, x)[PLAN_INDEX])

  # On the floor, where the plan pushes the box along x: a box 60 rows ahead, and one 20 rows behind.
  i = 60
  assert np.all(np.diff(table[i - 20:i + 61, 0]) >= 0) and table[i + 60, 0] > table[i + 1, 0] + 0.05
  ahead, behind = table[i + 60, 0:3], table[i - 20, 0:3]
  first_like_ahead = int(np.flatnonzero(np.all(np.isclose(table[:, 0:3], ahead), axis=1))[0])
  assert first_like_ahead > i + 1
  assert next_index(caught, i, ahead) == first_like_ahead  # where the box is, not where the clock is
  assert next_index(caught, i, behind) == i + 1            # behind: the clock's target, as without catch-up
  assert next_index(caught, i, table[i + 1, 0:3]) == i + 1
  assert next_index(plain, i, ahead) == i + 1              # the paper's reading: the clock alone
  last = len(table) - 1
  assert next_index(caught, last, ahead) == last           # clamped at the plan's end
