"""The imitation start (train/imitation.py): its expert, its fit, its bookkeeping, and the settings it refuses."""

import json

import jax
import jax.numpy as jp
import numpy as np
import pytest

from boxstep_brax.errors import BoxstepError
from boxstep_brax.geometry import rotation
from train import networks
from train.config import TrainConfig
from train.imitation import (IMITATION_LOG, OPTIMIZER, Imitation, expert_rollout, pressed, raw_input,
                             standardised_input, tracking_expert)

from jax_compiles import compiles_logged

GUIDED_TRANSITS = ["relocation_transit_speed=0.5", "episode_transits=true"]


@pytest.fixture(scope="module")
def plan():
  from planners.cmgmp import default_plan
  return default_plan().plan


def test_press_moves_the_target_into_the_face_it_touches():
  for theta in (0.0, 0.3, np.pi / 2):
    box = np.array([1.0, 0.5, theta])
    rot = np.asarray(rotation(theta))
    for u, normal in (((-0.3, 0.1), (-1.0, 0.0)), ((0.05, 0.3), (0.0, 1.0))):
      finger = box[:2] + rot @ np.array(u)
      target = jp.asarray(np.r_[box, finger, 0.0])
      np.testing.assert_allclose(pressed(target, 0.04), finger - 0.04 * (rot @ np.array(normal)), atol=1e-6)
  np.testing.assert_allclose(pressed(target, 0.0), finger, atol=1e-7)


def test_standardised_parameters_give_the_same_policy():
  params = networks.init_policy_params(jax.random.PRNGKey(3))
  x = jax.random.normal(jax.random.PRNGKey(4), (5, 12)) * 3.0
  mean = jax.random.normal(jax.random.PRNGKey(5), (12,))
  std = jp.exp(jax.random.normal(jax.random.PRNGKey(6), (12,)))
  moved = standardised_input(params, mean, std)
  np.testing.assert_allclose(networks.apply_policy(moved, (x - mean) / std), networks.apply_policy(params, x),
                             rtol=1e-4, atol=1e-5)
  back = raw_input(moved, mean, std)
  for a, b in zip(jax.tree_util.tree_leaves(back), jax.tree_util.tree_leaves(params)):
    np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("overrides, message", [
    (["mode=unguided", "validation_rollout_steps=20"], "needs mode guided"),
    (["validation_rollout_steps=20"], "needs relocation_transit_speed > 0"),
    (GUIDED_TRANSITS + ["validation_rollout_steps=20", "normalize_observations=true"], "normalize_observations false"),
    (GUIDED_TRANSITS + ["validation_rollout_steps=20", "imitation_episodes=3"], "must be even"),
    (GUIDED_TRANSITS, "needs validation_rollout_steps > 0"),
])
def test_config_refuses_an_imitation_it_cannot_do(overrides, message):
  with pytest.raises(BoxstepError, match=message):
    TrainConfig.create(overrides=["imitation_iterations=2"] + overrides)


def test_a_stop_error_without_an_imitation_is_refused():
  with pytest.raises(BoxstepError, match="imitation_stop_error needs imitation_iterations > 0"):
    TrainConfig.create(overrides=["imitation_stop_error=0.03"])


def test_imitation_and_init_from_are_refused_together(plan, tmp_path):
  from train.trainer import train
  config = TrainConfig.create(overrides=["imitation_iterations=1", "validation_rollout_steps=20"] + GUIDED_TRANSITS)
  with pytest.raises(BoxstepError, match="--init-from and imitation_iterations"):
    train(plan=plan, config=config, init_from=tmp_path / "elsewhere")
  assert not any(tmp_path.iterdir())


TINY = GUIDED_TRANSITS + ["imitation_iterations=2", "imitation_episodes=4", "imitation_steps=40",
                          "imitation_fit_steps=300", "validation_size=2", "validation_rollout_steps=20",
                          "batch_size=4", "horizon=4"]


@pytest.fixture(scope="module")
def trainer(plan):
  from train.trainer import Trainer
  config = TrainConfig.create(overrides=TINY)
  with jax.enable_x64(config.float64):
    yield Trainer(plan, config)


def test_the_expert_brings_every_g1_box_to_the_goal_and_stops_it(trainer, plan):
  """The claim the imitation start rests on (bench/probes/feedback_expert.py): the state-feedback PD law on the
  guided targets gets boxes from G1 states up the step, round the relocation and to rest at the goal."""
  from eval.evaluate import validation_states
  from eval.rollout import final_metrics, settling_metrics

  with jax.enable_x64(True):
    x0 = validation_states(plan, 2, 0)
    expert = tracking_expert(trainer.env, lookahead=8, press_taper=150)
    traj = np.asarray(jax.jit(lambda s: expert_rollout(trainer.env, expert, s, 900))(x0))
  m = final_metrics(traj[:, -1], plan.task)
  assert m["position_error_max"] < plan.task.goal_threshold, m["position_error"]
  assert m["finger_place_counts"]["behind"] == 2  # relocated round the box, not left on top
  assert settling_metrics(np.concatenate([np.asarray(x0)[:, None], traj], 1), plan.task)["moving_at_end"] == 0


def test_the_fit_learns_the_labels_it_is_given(trainer):
  """Adam on standardised states fits a smooth action map well below the untrained policy's error."""
  im = Imitation(trainer, trainer.config)
  with jax.enable_x64(True):
    key = jax.random.PRNGKey(0)
    obs = jax.random.normal(key, (4096, 12)) * jp.linspace(0.1, 3.0, 12) + 1.0
    actions = jp.tanh(obs[:, :3] - obs[:, 3:6] * 0.5)
    params = trainer.init_state().params
    mean, std = jp.mean(obs, 0), jp.std(obs, 0)
    error = lambda p: float(jp.mean(jp.sum((networks.apply_policy(p, obs) - actions) ** 2, -1)))  # noqa: E731
    fitted, _, _ = im.fit(params, OPTIMIZER.init(params), obs, actions, 300, jax.random.PRNGKey(1), 4096, mean,
                          std)
    assert error(fitted) < 0.2 * error(params)


def test_imitation_start_logs_its_iterations_and_moves_the_parameters(trainer, tmp_path):
  from train.checkpoints import RunDirectory, find_checkpoint, load_policy
  from train.trainer import _imitation_start, validation

  rows, on_disk = [], []

  def progress(row):  # each row is in the run's log by the time the progress line for it is shown
    rows.append(row)
    on_disk.append((tmp_path / "run" / IMITATION_LOG).read_text().splitlines())

  with jax.enable_x64(True), compiles_logged() as compiled:
    run = RunDirectory(tmp_path / "run", trainer.config, trainer.plan)
    start = trainer.init_state()
    state = _imitation_start(trainer, start, trainer.config, run, progress)
  # Each iteration's rollout, fit and validation run one compiled program: the second iteration compiles none.
  for name in ("jit(rollout)", "jit(fit)", "jit(_validation)"):
    assert compiled.count(name) <= 1, (name, compiled)
  assert [[json.loads(line) for line in lines] for lines in on_disk] == [rows[:1], rows]
  assert [r["iteration"] for r in rows] == [0, 1] and [r["beta"] for r in rows] == [1.0, 0.5]
  assert rows[-1]["labelled_states"] == 2 * 4 * 40 // 2
  assert all(np.isfinite(r["fit_loss"]) and np.isfinite(r["validation_final_error"]) for r in rows)
  logged = (tmp_path / "run" / IMITATION_LOG).read_text().splitlines()
  assert len(logged) == 2
  moved = [float(jp.max(jp.abs(a - b))) for a, b in zip(jax.tree_util.tree_leaves(state.params),
                                                        jax.tree_util.tree_leaves(start.params))]
  assert max(moved) > 1e-2
  # The start is a checkpoint of its own, before epoch 0, which eval reads as `--checkpoint start`, and the
  # run's best until an epoch beats its validation.
  assert run.best_value() == pytest.approx(validation(trainer, state, trainer.config)[trainer.config.best_metric])
  assert find_checkpoint(tmp_path / "run", "best") == ("start", 0)
  params, _, _, _, epoch = load_policy(tmp_path / "run", "start")
  assert epoch == -1
  for a, b in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(state.params)):
    np.testing.assert_array_equal(a, np.asarray(b))
  with pytest.raises(BoxstepError, match="no checkpoint at epoch 0"):
    load_policy(tmp_path / "run", 0)  # the start is not epoch 0
  # A run killed after its start was saved, before its first checkpoint, resumes from the saved start.
  from train.trainer import train
  _, resumed, _ = train(plan=trainer.plan, config=trainer.config, checkpoint_dir=tmp_path / "run", resume=True,
                        stop_after=0)
  for a, b in zip(jax.tree_util.tree_leaves(resumed["policy"]), jax.tree_util.tree_leaves(state.params)):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
  RunDirectory(tmp_path / "plain", trainer.config, trainer.plan)
  with pytest.raises(BoxstepError, match="no start checkpoint"):
    load_policy(tmp_path / "plain", "start")


def test_imitation_stops_at_the_first_iteration_at_or_under_its_stop_error(trainer):
  """With imitation_stop_error above any validation error, the first iteration is the start and the second is
  not run; without it (the fixture's config) both run (test_imitation_start_logs_its_iterations...)."""
  config = TrainConfig.create(overrides=TINY + ["imitation_stop_error=1e6"])
  with jax.enable_x64(True):
    params, error, history = Imitation(trainer, config).run(trainer.init_state(), jax.random.PRNGKey(0))
  assert [r["iteration"] for r in history] == [0]
  assert error == history[0]["validation_final_error"] <= 1e6
  assert jax.tree_util.tree_structure(params) == jax.tree_util.tree_structure(trainer.init_state().params)
