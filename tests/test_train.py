"""The trainer: Algorithm 3 trimming, DAgger batches, a short real run, checkpoints, resume, devices."""

import json
import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jp
import numpy as np
import pytest

from boxstep_brax import BoxstepError
from boxstep_brax.geometry import finger_on_pushing_side
from train import checkpoints, networks
from train.config import TrainConfig
from train.reset import MAX_BOX_SPEED, dagger_batch, trim_length
from train.trainer import Trainer, compiled_settings, get_trainer, mean_of_finite_episodes, train, train_together

from jax_compiles import compiles_logged
from plans import step_plan
from processes import set_args

# Two Newton iterations, not the default 6: the unrolled solve (BoxStepEnv's step) is still in every gradient,
# and the first epoch (tracing and compiling, no cache) takes 113 s instead of 146 s on one core of this machine
# (2026-12-17, Trainer(step_plan(), TINY).epoch_step timed in a fresh process); physics against converged
# MuJoCo is tests/test_physics.py's.
TINY = dict(batch_size=4, horizon=4, epochs=5, validation_every=2, validation_size=4, checkpoint_every=2,
            learning_rate=1e-2, solver_iterations=2)


@pytest.fixture(scope="module")
def plan():
  return step_plan()


# -- Algorithm 3 ------------------------------------------------------------------------------------

def _trajectory(task, n=10):
  """Box sliding along the floor at 0.5 m/s with the finger touching its pushing face."""
  states = np.zeros((n, 12))
  states[:, 0] = np.linspace(0.0, 0.3, n)
  states[:, 1] = task.box_half
  states[:, 6] = 0.5
  finger = np.stack([np.asarray(finger_on_pushing_side(s[:3], 0.0, 0.0, task)) for s in states])
  states[:, 3:5] = finger
  return states


@pytest.mark.parametrize("cut_at,how", [(None, "none"), (6, "leaves G"), (3, "overspeed"), (7, "loses contact")])
def test_trimming_cuts_at_the_first_offending_state(task, cut_at, how):
  states = _trajectory(task)
  g = jp.array([-0.1, 0.25])
  if how == "leaves G":
    states = _trajectory(task)
    g = jp.array([-0.1, states[5, 0] + 1e-3])  # state 6 is the first beyond G
  elif how == "overspeed":
    states[3:, 6] = MAX_BOX_SPEED + 0.5
    g = jp.array([-0.1, 1.0])
  elif how == "loses contact":
    states[7:, 3] -= 0.15
    g = jp.array([-0.1, 1.0])
  else:
    g = jp.array([-0.1, 1.0])
  kept = int(trim_length(jp.asarray(states), g, task))
  assert kept == (len(states) if cut_at is None else cut_at)


# -- DAgger -----------------------------------------------------------------------------------------

G1_LIKE = jp.array([0.0, 0.75])


@pytest.fixture(scope="module")
def dagger_fn(env32, task):
  """dagger_batch under a constant-push policy, one jit per (n, stride, rollouts)."""
  fns = {}

  def get(n, stride=1, rollouts=1):
    if (n, stride, rollouts) not in fns:
      fns[n, stride, rollouts] = jax.jit(lambda push: dagger_batch(
          jax.random.PRNGKey(0), env32, lambda obs: push, G1_LIKE, n, task, stride, rollouts))
    return fns[n, stride, rollouts]
  return get


def test_dagger_batch_comes_from_a_rollout_of_the_policy(dagger_fn, task):
  soft, kept_soft = dagger_fn(8)(jp.array([0.1, 0.0, 0.0]))
  hard, kept_hard = dagger_fn(8)(jp.array([0.6, 0.0, 0.0]))
  k = int(min(kept_soft, kept_hard))
  assert k >= 2
  # Same start, different policies: the visited states differ, and the harder push moved the box further.
  assert not np.allclose(np.asarray(soft[:k]), np.asarray(hard[:k]))
  assert float(hard[k - 1, 6]) > float(soft[k - 1, 6])
  # Consecutive rows are consecutive control steps of one rollout: the box x advances by about v·dt.
  dx = np.diff(np.asarray(hard[:k, 0]))
  assert np.all(dx > -1e-3) and np.all(dx < MAX_BOX_SPEED * task.control_dt)


def test_dagger_stride_keeps_every_sth_state_of_a_longer_rollout(dagger_fn):
  push = jp.array([0.6, 0.0, 0.0])
  full, kept_full = dagger_fn(8)(push)
  strided, kept_strided = dagger_fn(4, stride=2)(push)
  assert int(kept_full) == 8 and int(kept_strided) == 4
  np.testing.assert_allclose(np.asarray(strided), np.asarray(full)[1::2], rtol=0, atol=1e-12)


def test_dagger_rollouts_split_the_batch_into_independent_rollouts(dagger_fn, task):
  states, kept = dagger_fn(8, rollouts=2)(jp.array([0.6, 0.0, 0.0]))
  assert int(kept) == 8
  halves = np.asarray(states).reshape(2, 4, -1)
  # Each half is one rollout (box x advances step by step); the two start from different samples.
  for half in halves:
    dx = np.diff(half[:, 0])
    assert np.all(dx > -1e-3) and np.all(dx < MAX_BOX_SPEED * task.control_dt)
  assert abs(halves[0, 0, 0] - halves[1, 0, 0]) > 1e-3


def test_dagger_rollouts_must_divide_the_batch():
  with pytest.raises(BoxstepError, match="dagger_rollouts=3 must divide batch_size=8"):
    TrainConfig.validated(dict(batch_size=8, dagger_rollouts=3))


# -- a short real run -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tiny_run(plan, tmp_path_factory):
  out = tmp_path_factory.mktemp("run") / "guided"
  config = TrainConfig(**TINY)
  make_policy, params, metrics = train(plan=plan, config=config, checkpoint_dir=out)
  return out, config, params, metrics


def test_run_writes_every_output(tiny_run):
  out, config, _, metrics = tiny_run
  assert json.loads((out / "config.json").read_text()) == config.model_dump(mode="json")
  rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
  assert [r["epoch"] for r in rows] == list(range(config.epochs))
  for key in ("loss", "grad_norm", "loss/oo", "loss/mm", "loss/og", "dagger", "env_steps_per_s", "wall_time",
              "nonfinite_episodes"):
    assert all(key in r for r in rows), key
  assert sum("validation_loss" in r for r in rows) >= 2
  assert list((out / "tb").glob("events.out.tfevents.*"))
  steps = checkpoints.checkpoint_steps(out)
  assert steps["latest"][-1] == config.epochs - 1 and len(steps["best"]) == 1
  assert (out / "plan.npz").is_file()


def test_tiny_run_from_the_command_line(tiny_run, plan, capsys, tmp_path):
  # `boxstep train` in this process, on TINY's settings and the same plan read back from a file: it gets
  # tiny_run's trainer (train.trainer.get_trainer) and compiles nothing.
  from boxstep.cli import main
  from boxstep_brax import save_plan
  plan_file = str(save_plan(plan, tmp_path / "plan.npz"))
  out = tmp_path / "run"
  command = ["train", "--mode", "guided", "--plan", plan_file, "--out", str(out), "--no-progress", *set_args(TINY)]
  rc = main(command)
  cap = capsys.readouterr()
  assert rc == 0, cap.err
  assert "best validation loss" in cap.out and str(out / "checkpoints") in cap.out
  assert json.loads((out / "config.json").read_text())["batch_size"] == 4
  # Resumed, the summary's best is the whole run's (the first call's epochs included), as best/ holds it.
  rc = main(command + ["--set", "epochs=7", "--resume"])
  cap = capsys.readouterr()
  assert rc == 0, cap.err
  rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
  best, at = min((r["validation_loss"], r["epoch"]) for r in rows if "validation_loss" in r)
  assert {r["epoch"] for r in rows} == set(range(7))
  assert f"best validation loss {best:.4g} at epoch {at} (of the run's epochs 0-6)" in cap.out


def test_training_lowers_the_guided_loss(tiny_run, plan):
  # The objective (eq. (1) over N steps) on the run's validation states, G1 states that no epoch trained on,
  # with the initial policy and the trained one, through the trainer's validation function that the run
  # compiled (no compile of its own: a batch-drawing and loss compile of its own took ~240 s of CI). It fell
  # from 0.479 to 0.427 when measured (2026-12-17); the 1e-3 margin is a drop, not noise.
  out, config, params, metrics = tiny_run
  with jax.enable_x64(config.float64):
    trainer = get_trainer(plan, config)
    initial = trainer.init_state()
    before = float(trainer.validation_loss(initial))
    trained = initial.replace(params=jax.device_put(params["policy"], trainer.replicated))
    after = float(trainer.validation_loss(trained))
  assert np.isfinite(before) and after < before - 1e-3, (before, after)
  assert checkpoints.read_metrics(out)[-1]["validation_loss"] == pytest.approx(after, rel=1e-9)  # the run's own
  assert not any(r["skipped"] for r in metrics["history"])


def test_checkpoint_restores_identical_parameters(tiny_run):
  out, config, params, _ = tiny_run
  restored, _, saved_config, _, epoch = checkpoints.load_policy(out, "latest")
  assert epoch == config.epochs - 1 and saved_config == config
  for a, b in zip(jax.tree_util.tree_leaves(restored), jax.tree_util.tree_leaves(params["policy"])):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
  assert networks.parameter_count(restored) == networks.TABLE2_PARAMETERS


def test_interrupted_and_resumed_equals_uninterrupted(tiny_run, plan, tmp_path):
  _, config, params, _ = tiny_run
  out = tmp_path / "resumed"
  with compiles_logged() as compiled:
    train(plan=plan, config=config, checkpoint_dir=out, stop_after=3)   # checkpoint at epoch 1; epoch 2 lost
    assert checkpoints.checkpoint_steps(out)["latest"] == [1]
    _, resumed, _ = train(plan=plan, config=config, checkpoint_dir=out, resume=True)
  for a, b in zip(jax.tree_util.tree_leaves(resumed["policy"]), jax.tree_util.tree_leaves(params["policy"])):
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-9)
  rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
  assert [r["epoch"] for r in rows] == list(range(config.epochs))  # the lost epoch 2 logged once
  # One compiled epoch function for fresh, restored, DAgger and sampled epochs alike: tiny_run compiled it,
  # and neither the interrupted run nor its resume compiles it again.
  assert "jit(_epoch_step)" not in compiled, compiled


def test_seeds_trained_together_equal_each_seed_trained_alone(tiny_run, plan, tmp_path):
  # One program for both seeds (the vmapped epoch); each run as `train` writes it, and as the seed alone trains
  # (its own batches, DAgger draws and updates) but for float32 rounding of the policy.
  out0, config, params0, metrics0 = tiny_run
  config1 = TrainConfig(**dict(TINY, seed=1))
  out1 = tmp_path / "alone1"
  _, params1, metrics1 = train(plan=plan, config=config1, checkpoint_dir=out1)  # tiny_run's trainer, another seed
  dirs = [tmp_path / "s0", tmp_path / "s1"]
  together = train_together(plan, [config, config1], dirs)
  for (_, params, metrics), (ref_params, ref) in zip(together, [(params0, metrics0), (params1, metrics1)]):
    rows, ref_rows = metrics["history"], ref["history"]
    assert [r["epoch"] for r in rows] == list(range(config.epochs))
    assert [r["dagger"] for r in rows] == [r["dagger"] for r in ref_rows]
    for key in ("loss", "grad_norm", "validation_loss"):
      np.testing.assert_allclose([r.get(key, np.nan) for r in rows], [r.get(key, np.nan) for r in ref_rows],
                                 rtol=1e-4, err_msg=key)
    for a, b in zip(jax.tree_util.tree_leaves(params["policy"]), jax.tree_util.tree_leaves(ref_params["policy"])):
      np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-6)
    assert metrics["best_epoch"] == ref["best_epoch"] and metrics["stopped_by"] == "epochs"
  assert metrics0["history"][0]["loss"] != metrics1["history"][0]["loss"]  # two runs, not one twice
  for d, alone in zip(dirs, (out0, out1)):
    assert checkpoints.checkpoint_steps(d) == checkpoints.checkpoint_steps(alone)
    assert len(checkpoints.read_metrics(d)) == config.epochs
    restored = checkpoints.load_policy(d, "latest")
    assert restored[4] == config.epochs - 1


def test_runs_trained_together_differ_only_in_their_seed_and_resume_from_one_epoch(tiny_run, plan, tmp_path):
  _, config, _, _ = tiny_run
  a, b = tmp_path / "a", tmp_path / "b"
  for configs, match in (([config, TrainConfig(**dict(TINY, seed=1, learning_rate=1e-3))], "equal but for the seed"),
                         ([config, config], "a seed of its own"),
                         ([TrainConfig(**dict(TINY, seed=s, imitation_iterations=1, relocation_transit_speed=0.5,
                                              validation_rollout_steps=4)) for s in (0, 1)], "imitation start")):
    with pytest.raises(BoxstepError, match=match):
      train_together(plan, configs, [a, b])
  assert not a.exists() and not b.exists()
  # Runs at different epochs (checkpoints at epochs 1 and 3) are not continued together, and left as they were.
  config1 = TrainConfig(**dict(TINY, seed=1))
  train(plan=plan, config=config, checkpoint_dir=a, stop_after=2)
  train(plan=plan, config=config1, checkpoint_dir=b, stop_after=4)
  before = [(checkpoints.checkpoint_steps(d), checkpoints.read_metrics(d)) for d in (a, b)]
  with pytest.raises(BoxstepError, match=r"epochs \[1, 3\]"):
    train_together(plan, [config, config1], [a, b], resume=True)
  assert [(checkpoints.checkpoint_steps(d), checkpoints.read_metrics(d)) for d in (a, b)] == before


@pytest.mark.parametrize("resume", [False, True])
def test_ctrl_c_in_the_first_epoch_says_nothing_was_saved_and_leaves_the_checkpoints(tiny_run, plan, tmp_path,
                                                                                       monkeypatch, resume):
  import shutil
  out, config, _, _ = tiny_run
  run_dir = tmp_path / "r"
  if resume:  # a finished run resumed with more epochs, interrupted in the first of them
    shutil.copytree(out, run_dir)
    config = config.model_copy(update={"epochs": config.epochs + 2})
  before = checkpoints.checkpoint_steps(run_dir) if resume else None
  with jax.enable_x64(config.float64):  # as train() asks for it: the same cached trainer
    trainer = get_trainer(plan, config)

  def interrupted(state, epoch):
    raise KeyboardInterrupt
  monkeypatch.setattr(trainer, "epoch_step", interrupted)
  first = TINY["epochs"] if resume else 0
  with pytest.raises(KeyboardInterrupt, match=f"interrupted in epoch {first}, before it finished; the run's "
                                              "checkpoints are as they were"):
    train(plan=plan, config=config, checkpoint_dir=run_dir, resume=resume)
  assert checkpoints.checkpoint_steps(run_dir) == (before or {"latest": [], "best": [], "start": []})


def test_a_checkpoint_cut_short_by_a_kill_is_dropped_on_resume(tiny_run, plan, tmp_path):
  import shutil
  out, config, params, _ = tiny_run
  cut = tmp_path / "cut"
  shutil.copytree(out, cut)
  last = config.epochs - 1
  # A kill mid-save (seen in tests/test_crash.py) left the step folder without Orbax's metadata.
  (cut / "checkpoints" / "latest" / str(last) / "_CHECKPOINT_METADATA").unlink()
  assert checkpoints.checkpoint_steps(cut)["latest"] == [1, 3]
  _, resumed, _ = train(plan=plan, config=config, checkpoint_dir=cut, resume=True)
  assert checkpoints.checkpoint_steps(cut)["latest"] == [1, 3, last]
  for a, b in zip(jax.tree_util.tree_leaves(resumed["policy"]), jax.tree_util.tree_leaves(params["policy"])):
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-9)
  checkpoints.load_policy(cut, last)


def test_a_spent_time_budget_ends_the_run_like_its_last_epoch(tiny_run, plan, tmp_path):
  _, config, _, _ = tiny_run
  budget = config.model_copy(update={"time_budget_s": 1e-6, "validation_every": 100})  # shares the compile
  out = tmp_path / "budget"
  _, _, metrics = train(plan=plan, config=budget, checkpoint_dir=out)
  assert metrics["stopped_by"] == "time_budget" and metrics["last_epoch"] == 0
  assert [r["epoch"] for r in metrics["history"]] == [0] and "validation_loss" in metrics["history"][0]
  assert checkpoints.checkpoint_steps(out) == {"latest": [0], "best": [0], "start": []}  # no imitation start
  # A run stopped by its budget continues with another budget (or none): run-length settings may change.
  with pytest.raises(BoxstepError, match=r"different config \(learning_rate\)"):
    train(plan=plan, config=budget.model_copy(update={"learning_rate": 0.5}), checkpoint_dir=out, resume=True)
  _, _, metrics = train(plan=plan, config=config.model_copy(update={"checkpoint_every": 1}), checkpoint_dir=out,
                        resume=True)
  assert metrics["stopped_by"] == "epochs" and metrics["last_epoch"] == config.epochs - 1
  rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
  assert [r["epoch"] for r in rows] == list(range(config.epochs))
  assert json.loads((out / "config.json").read_text())["time_budget_s"] is None


def test_a_deadline_ends_runs_alone_and_together_like_a_spent_budget(tiny_run, plan, tmp_path):
  # reproduce --stop-after's deadline (eval/train_runs.py): the last epoch saved and validated, stopped_by says
  # it was the deadline, and the runs' own time budgets (none) are left as they were for the next call.
  import time
  _, config, _, _ = tiny_run
  config1 = TrainConfig(**dict(TINY, seed=1))
  alone, dirs = tmp_path / "alone", [tmp_path / "s0", tmp_path / "s1"]
  runs = [(train(plan=plan, config=config, checkpoint_dir=alone, deadline=time.time() - 1), alone)]
  runs += list(zip(train_together(plan, [config, config1], dirs, deadline=time.time() - 1), dirs))
  for (_, _, metrics), out in runs:
    assert metrics["stopped_by"] == "deadline" and metrics["last_epoch"] == 0
    assert "validation_loss" in metrics["history"][0]
    assert checkpoints.checkpoint_steps(out)["latest"] == [0]
    assert json.loads((out / "config.json").read_text())["time_budget_s"] is None
  # A deadline far off stops nothing.
  _, _, metrics = train(plan=plan, config=config, checkpoint_dir=alone, resume=True, deadline=time.time() + 3600)
  assert metrics["stopped_by"] == "epochs" and metrics["last_epoch"] == config.epochs - 1


def test_a_run_started_from_another_runs_parameters(tiny_run, plan, tmp_path):
  source, config, params, _ = tiny_run
  leaves = lambda p: [np.asarray(a) for a in jax.tree_util.tree_leaves(p)]  # noqa: E731
  # No epoch yet: the new run holds the source's parameters, and says where they came from.
  _, started, _ = train(plan=plan, config=config, checkpoint_dir=tmp_path / "warm", stop_after=0,
                        init_from=source, init_checkpoint="latest")
  for a, b in zip(leaves(started["policy"]), leaves(params["policy"])):
    np.testing.assert_array_equal(a, b)
  record = json.loads((tmp_path / "warm" / "init_from.json").read_text())
  assert record["epoch"] == config.epochs - 1 and record["run"] == str(source.resolve())
  # Killed before its first checkpoint, the run resumes from the same parameters, not from scratch: one
  # epoch then equals one epoch of a second run warm-started from that checkpoint by its epoch number.
  _, resumed, _ = train(plan=plan, config=config, checkpoint_dir=tmp_path / "warm", resume=True, stop_after=1)
  _, again, _ = train(plan=plan, config=config, checkpoint_dir=tmp_path / "again", stop_after=1,
                      init_from=source, init_checkpoint=config.epochs - 1)
  for a, b, c in zip(leaves(resumed["policy"]), leaves(again["policy"]), leaves(params["policy"])):
    np.testing.assert_array_equal(a, b)
  assert any(not np.array_equal(a, c) for a, c in zip(leaves(resumed["policy"]), leaves(params["policy"])))
  assert checkpoints.read_metrics(tmp_path / "again")[0]["epoch"] == 0  # a new run counts its own epochs


def test_a_bad_warm_start_is_refused_before_anything_is_written(tiny_run, plan, tmp_path):
  source, config, _, _ = tiny_run
  with pytest.raises(BoxstepError, match="not a run directory"):
    train(plan=plan, config=config, checkpoint_dir=tmp_path / "a", init_from=tmp_path / "none")
  with pytest.raises(BoxstepError, match="normalize_observations"):
    train(plan=plan, config=config.model_copy(update={"normalize_observations": True}),
          checkpoint_dir=tmp_path / "b", init_from=source)
  with pytest.raises(BoxstepError, match="no checkpoint at epoch 77"):
    train(plan=plan, config=config, checkpoint_dir=tmp_path / "c", init_from=source, init_checkpoint=77)
  with pytest.raises(BoxstepError, match="--resume continues one"):
    train(plan=plan, config=config, checkpoint_dir=source, init_from=source, resume=True)
  assert not any((tmp_path / name).exists() for name in "abc")


def test_a_validation_rollout_chooses_the_best_checkpoint_by_final_error(tiny_run, plan, tmp_path):
  _, config, _, _ = tiny_run
  config = config.model_copy(update={"validation_rollout_steps": 3})
  out = tmp_path / "final_error"
  with compiles_logged() as compiled:
    train(plan=plan, config=config, checkpoint_dir=out)
  assert "jit(_epoch_step)" not in compiled, compiled  # the rollout's length is not an epoch setting
  # One program validates, the loss and the final error from one rollout (it was two, 230 of the quick job's
  # 1011 CPU-s of XLA compilation).
  assert compiled.count("jit(_validation)") == 1, compiled
  validated = [r for r in checkpoints.read_metrics(out) if "validation_loss" in r]
  assert [r["epoch"] for r in validated] == [0, 2, 4]
  assert all(0.0 <= r["validation_success"] <= 1.0 for r in validated)
  best = min(validated, key=lambda r: r["validation_final_error"])
  assert checkpoints.checkpoint_steps(out)["best"] == [best["epoch"]]
  # The logged error is Table 3's metric of the saved policy, and the logged loss eq. (1) over the horizon:
  # a Python loop of jitted steps of the bare env and of the reward-wrapped one, from the validation states,
  # gives the same numbers. (The validation's one rollout is longer than the horizon here: 3 < N = 4 steps.)
  params, normalizer, saved, _, epoch = checkpoints.load_policy(out, "best")
  assert epoch == best["epoch"] and saved.best_metric == "validation_final_error"
  assert config.validation_rollout_steps < config.horizon
  with jax.enable_x64(config.float64):
    trainer = get_trainer(plan, config)
    wrapped, policy = trainer.env, networks.make_policy(params, normalizer)
    env = wrapped.unwrapped
    # Jitted, both envs in one program: op by op it took ~100 s (a one-off timing, not a bench).
    step = jax.jit(jax.vmap(lambda s, w: (env.step(s, policy(s.obs)), wrapped.step(w, policy(w.obs)))))
    state, wrapped_state = jax.jit(jax.vmap(lambda x: (env.reset_to(x), wrapped.reset_to(x))))(
        trainer.validation_states)
    rewards = []
    for t in range(config.horizon):
      state, wrapped_state = step(state, wrapped_state)
      rewards.append(np.asarray(wrapped_state.reward))
      if t + 1 == config.validation_rollout_steps:
        error = np.linalg.norm(np.asarray(state.obs)[:, :2] - np.asarray(plan.task.goal_pose[:2]), axis=1)
  np.testing.assert_allclose(best["validation_final_error"], error.mean(), rtol=1e-9)
  assert best["validation_success"] == np.mean(error < plan.task.goal_threshold)
  np.testing.assert_allclose(best["validation_loss"], -np.mean(rewards), rtol=1e-9)
  # The best checkpoint would mean something else: a resume refuses another rollout length or none.
  for steps in (4, 0):
    with pytest.raises(BoxstepError, match=r"different config \(validation_rollout_steps\)"):
      train(plan=plan, config=config.model_copy(update={"validation_rollout_steps": steps}), checkpoint_dir=out,
            resume=True)


def test_resume_compares_only_what_an_epoch_computes_from(plan, tmp_path):
  unguided = TrainConfig(mode="unguided", batch_size=4, horizon=4, guided_w_og=1.0)
  checkpoints.RunDirectory(tmp_path / "u", unguided, plan)
  # The unguided loss does not read the guided goal weight; run-length settings may change.
  checkpoints.RunDirectory(tmp_path / "u", unguided.model_copy(update={"guided_w_og": 0.0, "epochs": 9}), plan,
                           resume=True)
  guided = unguided.model_copy(update={"mode": "guided"})
  checkpoints.RunDirectory(tmp_path / "g", guided, plan)
  with pytest.raises(BoxstepError, match=r"different config \(guided_w_og\)"):
    checkpoints.RunDirectory(tmp_path / "g", guided.model_copy(update={"guided_w_og": 0.0}), plan, resume=True)
  cosine = guided.model_copy(update={"lr_schedule": "cosine"})
  assert "epochs" in cosine.epoch_settings() and "epochs" not in guided.epoch_settings()
  assert "guided_w_og" not in unguided.epoch_settings() and "time_budget_s" not in guided.epoch_settings()


def test_the_guided_box_velocity_weight_is_settable_guided_only():
  from boxstep_brax.loss import GUIDED, UNGUIDED
  from train.trainer import loss_weights

  slower = TrainConfig.create(overrides=["guided_w_ov=0.01"])
  assert loss_weights(slower) == GUIDED.replace(w_ov=0.01)
  assert loss_weights(TrainConfig.create()) == GUIDED  # the paper's 1/8 by default
  assert loss_weights(slower.model_copy(update={"mode": "unguided"})) == UNGUIDED
  assert "guided_w_ov" in slower.epoch_settings()
  assert "guided_w_ov" not in slower.model_copy(update={"mode": "unguided"}).epoch_settings()
  old = TrainConfig.saved({k: v for k, v in slower.model_dump().items() if k != "guided_w_ov"})
  assert old.guided_w_ov == GUIDED.w_ov


def test_a_run_saved_before_a_setting_existed_reads_as_it_was_trained(plan, tmp_path):
  guided = TrainConfig(mode="guided", batch_size=4, horizon=4, relocation_transit_speed=0.5)
  checkpoints.RunDirectory(tmp_path / "g", guided, plan)
  saved = json.loads((tmp_path / "g" / "config.json").read_text())
  del saved["relocation_transit_speed"]  # as a run from before the setting wrote it
  (tmp_path / "g" / "config.json").write_text(json.dumps(saved))
  assert TrainConfig.saved(saved).relocation_transit_speed == 0.0
  with pytest.raises(BoxstepError, match=r"different config \(relocation_transit_speed\)"):
    checkpoints.RunDirectory(tmp_path / "g", guided, plan, resume=True)
  checkpoints.RunDirectory(tmp_path / "g", guided.model_copy(update={"relocation_transit_speed": 0.0}), plan,
                           resume=True)


def test_metrics_log_read_back_drops_only_a_last_line_cut_short(tmp_path):
  (tmp_path / "metrics.jsonl").write_text('{"epoch": 0}\n{"epoch": 1}\n{"epo')  # killed mid-write
  assert checkpoints.read_metrics(tmp_path) == [{"epoch": 0}, {"epoch": 1}]
  (tmp_path / "metrics.jsonl").write_text('{"epoch": 0}\n{"epo\n{"epoch": 2}\n')
  with pytest.raises(BoxstepError, match="line 2 is not valid JSON"):
    checkpoints.read_metrics(tmp_path)
  assert checkpoints.read_metrics(tmp_path / "none") == []
  checkpoints.append_jsonl(tmp_path / "imitation.jsonl", {"iteration": 0})  # the imitation log reads the same way
  assert checkpoints.read_jsonl(tmp_path / "imitation.jsonl") == [{"iteration": 0}]


def test_the_best_value_is_read_from_the_best_checkpoint_itself(plan, tmp_path):
  config = TrainConfig(**TINY)
  run = checkpoints.RunDirectory(tmp_path / "r", config, plan)
  assert run.best_value() == float("inf")
  state = {"params": networks.init_policy_params(jax.random.PRNGKey(0))}
  run.save_best(3, state, 0.25)
  run.save_best(5, state, 0.125)
  run.close()
  assert not (tmp_path / "r" / "metrics.jsonl").exists()  # no metrics row: the value comes with the checkpoint
  again = checkpoints.RunDirectory(tmp_path / "r", config, plan, resume=True)
  assert again.best.best_step() == 5 and again.best_value() == 0.125


def test_existing_run_is_not_overwritten(tiny_run, plan):
  out, config, _, _ = tiny_run
  before = (out / "metrics.jsonl").read_bytes()
  with pytest.raises(BoxstepError, match="already exists"):
    train(plan=plan, config=config, checkpoint_dir=out)
  assert (out / "metrics.jsonl").read_bytes() == before


def test_policy_has_table2_size():
  params = networks.init_policy_params(jax.random.PRNGKey(0), init_scale=2.0)
  assert networks.parameter_count(params) == 1107
  small = networks.init_policy_params(jax.random.PRNGKey(0), init_scale=1.0)
  np.testing.assert_allclose(np.asarray(params["params"]["output"]["bias"]),
                             2.0 * np.asarray(small["params"]["output"]["bias"]))


def test_hidden_sizes_set_the_trainers_network_and_old_runs_read_as_table2(plan):
  with jax.enable_x64(True):
    state = Trainer(plan, TrainConfig(**dict(TINY, hidden_sizes=(24, 6)))).init_state()
  assert networks.hidden_sizes_of(state.params) == (24, 6)
  assert networks.parameter_count(state.params) == 12 * 24 + 24 + 24 * 6 + 6 + 6 * 3 + 3
  saved = json.loads(TrainConfig(**TINY).to_json())
  assert saved["hidden_sizes"] == [32, 16, 8]
  del saved["hidden_sizes"]  # a run from before the setting existed
  assert TrainConfig.saved(saved).hidden_sizes == networks.HIDDEN_SIZES


@pytest.mark.parametrize("overrides,match", [
    (["dagger_prob=1.5"], "dagger_prob"), (["batch_size=0"], "batch_size"), (["colour=red"], "unknown"),
    (["horizon=abc"], "horizon"), (["mode"], "key=value"),
])
def test_bad_config_is_refused_naming_the_key(overrides, match):
  with pytest.raises(BoxstepError, match=match):
    TrainConfig.create(None, overrides)


# -- devices ----------------------------------------------------------------------------------------

def test_two_host_devices_give_the_first_epoch_loss_of_one(tiny_run, plan, tmp_path):
  # The one-device loss from tiny_run's trainer in this process (compiled already); the two-device one in a
  # process with two host devices (the device count is fixed at JAX's start). Only the latter compiles.
  with jax.enable_x64(True):
    trainer = get_trainer(plan, TrainConfig(**TINY))
    one = float(trainer.epoch_step(trainer.init_state(), 0)[1]["loss"])
  script = textwrap.dedent("""
      import json, sys
      sys.path.insert(0, "tests")
      import jax
      from plans import step_plan
      from train.config import TrainConfig
      from train.trainer import Trainer
      jax.config.update("jax_enable_x64", True)
      tr = Trainer(step_plan(), TrainConfig(**json.loads(sys.argv[1])), devices=jax.devices()[:2])
      _, m = tr.epoch_step(tr.init_state(), 0)
      print(json.dumps({"n": jax.device_count(), "loss": float(m["loss"])}))
  """)
  # Appended: the process compiles with the same XLA flags as this one (tests/conftest.py), or its loss differs in
  # the last bits.
  flags = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2"
  env = dict(os.environ, XLA_FLAGS=flags.strip())
  out = subprocess.run([sys.executable, "-c", script, json.dumps(TINY)], capture_output=True, text=True, env=env,
                       timeout=900, cwd=os.path.dirname(os.path.dirname(__file__)))
  assert out.returncode == 0, out.stderr[-2000:]
  result = json.loads(out.stdout.strip().splitlines()[-1])
  assert result["n"] == 2
  assert np.isfinite(one) and result["loss"] == pytest.approx(one, rel=1e-9)


def test_a_batch_drawn_on_the_host_gives_the_epochs_of_one_drawn_in_the_epochs_program(tiny_run, plan):
  # On an accelerator ("auto") the batch is drawn by a program of its own on the host's CPU; here the host is the
  # training device too, so only the split into two programs is tested: the same epochs, DAgger ones among them.
  # (That the draw's constants may live on another device: by hand with two host devices, 2026-12-22.)
  with jax.enable_x64(True):
    fused = get_trainer(plan, TrainConfig(**TINY))
    split = get_trainer(plan, TrainConfig(**TINY, batch_draw_device="cpu"))
    assert fused.draw_device is None and split.draw_device == jax.devices("cpu")[0]
    a = b = fused.init_state()
    kinds = []
    for epoch in range(3):
      (a, ma), (b, mb) = fused.epoch_step(a, epoch), split.epoch_step(b, epoch)
      kinds.append(bool(mb["dagger"]))
      for k in ma:
        np.testing.assert_allclose(np.asarray(mb[k]), np.asarray(ma[k]), rtol=1e-10, err_msg=k)
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
      np.testing.assert_allclose(np.asarray(y), np.asarray(x), rtol=1e-10)
  assert True in kinds, kinds


def test_the_batch_is_drawn_on_the_host_only_when_training_on_an_accelerator(monkeypatch):
  from types import SimpleNamespace

  from train.trainer import draw_device
  gpu, cpu = SimpleNamespace(platform="gpu"), SimpleNamespace(platform="cpu")
  host = jax.devices("cpu")[0]
  assert draw_device(TrainConfig(), [gpu]) == host and draw_device(TrainConfig(), [cpu]) is None
  assert draw_device(TrainConfig(batch_draw_device="training"), [gpu]) is None
  assert draw_device(TrainConfig(batch_draw_device="cpu"), [cpu]) == host
  # JAX_PLATFORMS=cuda leaves the CPU backend out: auto draws on the device, an explicit cpu is refused in a line.
  devices = jax.devices

  def no_cpu_backend(backend=None):
    if backend == "cpu":
      raise RuntimeError("Unknown backend cpu")
    return devices(backend)

  monkeypatch.setattr(jax, "devices", no_cpu_backend)
  assert draw_device(TrainConfig(), [gpu]) is None
  with pytest.raises(BoxstepError, match="no CPU backend"):
    draw_device(TrainConfig(batch_draw_device="cpu"), [gpu])
  monkeypatch.undo()
  # Where the batch is drawn changes no result: a run resumes under another setting, and an old run reads as drawn
  # on its training devices.
  assert TrainConfig(batch_draw_device="cpu").resume_settings() == TrainConfig().resume_settings()
  assert TrainConfig.saved({}).batch_draw_device == "training"


def test_g2_overhang_reaches_the_trainers_regions(plan):
  with jax.enable_x64(True):
    narrow = Trainer(plan, TrainConfig(**TINY)).regions
    wide = Trainer(plan, TrainConfig(**dict(TINY, g2_overhang=True))).regions
  assert narrow.G2[0] == pytest.approx(plan.task.step_x + plan.task.box_half)
  assert wide.G2[0] == pytest.approx(plan.task.step_x)
  assert (wide.G, wide.G1, wide.G2[1]) == (narrow.G, narrow.G1, narrow.G2[1])


@pytest.mark.parametrize("p_top", [0.0, 1.0])
def test_top_contact_prob_decides_where_the_finger_starts_on_the_step(plan, p_top):
  from boxstep_brax.sampler import sampling_regions
  from train.reset import region_batch
  regions = sampling_regions(plan)
  g1, g2 = (jp.asarray(regions.interval(r)) for r in ("G1", "G2"))
  with jax.enable_x64(True):
    trainer_sampler = Trainer(plan, TrainConfig(**dict(TINY, top_contact_prob=p_top))).sampler
    for seed in range(20):
      states, in_g2 = region_batch(jax.random.PRNGKey(seed), g1, g2, 16, plan.task, trainer_sampler)
      if bool(in_g2):
        break
    assert bool(in_g2)
  states = np.asarray(states)
  on_top = states[:, 4] > states[:, 1] + plan.task.box_half
  assert np.all(on_top) if p_top == 1.0 else not np.any(on_top)


def test_goal_band_draws_half_the_g2_batches_near_the_goal(plan):
  from boxstep_brax.sampler import sampling_regions
  from train.reset import region_batch
  regions = sampling_regions(plan)
  g1, g2 = (jp.asarray(regions.interval(r)) for r in ("G1", "G2"))
  band = 0.3
  near, spread = 0, 0
  with jax.enable_x64(True):
    for seed in range(40):
      key = jax.random.PRNGKey(seed)
      states, in_g2 = region_batch(key, g1, g2, 16, plan.task, goal_band=band)
      plain, plain_g2 = region_batch(key, g1, g2, 16, plan.task)
      assert bool(in_g2) == bool(plain_g2)  # the band does not change which region a batch is from
      x = np.asarray(states)[:, 0]
      if not bool(in_g2):
        np.testing.assert_array_equal(np.asarray(states), np.asarray(plain))
        continue
      assert np.all((x >= float(g2[0]) - 1e-9) & (x <= float(g2[1]) + 1e-9))
      if np.all(x >= float(g2[1]) - band - 1e-9):
        near += 1
      else:
        spread += 1
  assert near >= 4 and spread >= 4  # both kinds of G2 batch come up (16 uniform G2 draws all in 0.3 m: ~1e-7)


def test_nonfinite_updates_are_skipped_and_stop_the_run(plan, tmp_path, monkeypatch):
  # A NaN in the policy's output bias makes one action, and so the physics, every episode's loss and every
  # gradient NaN, as a contact solve that blew up would. It enters the epoch as data (the training state), so
  # the run uses TINY's compiled epoch: NaN states from a patched sampler would change the epoch's code and cost
  # a compile of their own. max_nonfinite_in_a_row is a run-only setting (train/config.py).
  def with_a_nan_bias(params):
    params = jax.tree_util.tree_map(jp.asarray, params)  # a copy: the nested dicts are new
    params["params"]["output"]["bias"] = params["params"]["output"]["bias"].at[0].set(jp.nan)
    return params

  real_init_state = Trainer.init_state

  def nan_bias_state(self):
    state = real_init_state(self)
    return state.replace(params=with_a_nan_bias(state.params))

  monkeypatch.setattr(Trainer, "init_state", nan_bias_state)
  config = TrainConfig(**dict(TINY, max_nonfinite_in_a_row=2))
  assert compiled_settings(config) == compiled_settings(TrainConfig(**TINY))
  out = tmp_path / "nan"
  rows = []
  with pytest.raises(BoxstepError, match="2 non-finite losses or gradients in a row"):
    train(plan=plan, config=config, checkpoint_dir=out, progress_fn=lambda e, r: rows.append(r))
  assert [r["skipped"] for r in rows] == [True, True] and rows[-1]["skipped_total"] == 2
  assert all(r["nonfinite_episodes"] == config.batch_size for r in rows)
  saved, *_ = checkpoints.load_policy(out, "latest")
  start = with_a_nan_bias(networks.init_policy_params(jax.random.split(jax.random.PRNGKey(config.seed))[0],
                                                      config.init_scale))
  # Never updated: the one NaN where the start had it (assert_array_equal matches NaN to NaN), every other
  # parameter finite and as it started (an update from a NaN gradient would have made every parameter NaN).
  for a, b in zip(jax.tree_util.tree_leaves(saved), jax.tree_util.tree_leaves(start)):
    assert np.isfinite(np.asarray(a)).sum() == np.isfinite(np.asarray(b)).sum()
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_each_episode_gradient_is_clipped_to_its_own_norm():
  from train.trainer import clip_each_episode
  grads = {"a": jp.asarray([[3.0, 0.0], [0.3, 0.0], [jp.nan, 0.0]]), "b": jp.asarray([[4.0], [0.4], [1.0]])}
  clipped = clip_each_episode(grads, 1.0)
  np.testing.assert_allclose(clipped["a"][:2], [[0.6, 0.0], [0.3, 0.0]], rtol=1e-6)  # norm 5 → 1; 0.5 kept
  np.testing.assert_allclose(clipped["b"][:2], [[0.8], [0.4]], rtol=1e-6)
  assert not np.all(np.isfinite(np.asarray(clipped["a"][2])))  # still left out of the mean afterwards
  assert clipped["a"].dtype == grads["a"].dtype
  with pytest.raises(BoxstepError, match="episode_grad_clip"):
    TrainConfig.create(overrides=["episode_grad_clip=-1"])
  assert TrainConfig.saved({}).episode_grad_clip == 0.0


def test_an_episode_with_a_nonfinite_loss_or_gradient_is_left_out_of_the_mean():
  losses = jp.array([1.0, 2.0, jp.nan, 4.0])
  terms = {"loss/oo": jp.array([0.5, 1.0, 1.5, 2.0])}
  grads = {"w": jp.arange(24.0).reshape(4, 2, 3), "b": jp.array([[1.0], [2.0], [3.0], [jp.inf]])}
  loss, mean_terms, grad, left_out = mean_of_finite_episodes(losses, terms, grads)
  # Episode 2 has a NaN loss, episode 3 an infinite gradient entry: the means are over episodes 0 and 1.
  assert int(left_out) == 2 and float(loss) == 1.5 and float(mean_terms["loss/oo"]) == 0.75
  np.testing.assert_array_equal(grad["w"], (grads["w"][0] + grads["w"][1]) / 2)
  np.testing.assert_array_equal(grad["b"], [1.5])
  # None finite: NaN means, which the epoch step takes as a skipped update.
  loss, _, grad, left_out = mean_of_finite_episodes(losses * jp.nan, terms, grads)
  assert int(left_out) == 4 and np.isnan(float(loss)) and np.all(np.isnan(grad["w"]))
  # Each mean keeps its input's dtype (the policy's float32 parameters beside a float64 loss).
  with jax.enable_x64(True):
    _, _, grad, _ = mean_of_finite_episodes(jp.ones(4, jp.float64), {}, {"w": jp.ones((4, 2), jp.float32)})
    assert grad["w"].dtype == jp.float32


def test_same_seed_gives_identical_metrics_on_cpu(tiny_run, plan):
  _, config, params, metrics = tiny_run
  timing = {"wall_time", "env_steps_per_s"}
  _, again_params, again = train(plan=plan, config=config)
  strip = lambda rows: [{k: v for k, v in r.items() if k not in timing} for r in rows]  # noqa: E731
  assert strip(again["history"]) == strip(metrics["history"])
  for a, b in zip(jax.tree_util.tree_leaves(again_params["policy"]), jax.tree_util.tree_leaves(params["policy"])):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_another_seed_shares_the_compiled_trainer_and_draws_its_own_batches(tiny_run, plan, tmp_path):
  # The seed's epoch key and validation states are arguments of the compiled functions: a run of seed 1
  # compiles neither, and its batches and validation states are its own (constants compiled in would repeat
  # seed 0's: the same state would give the same epoch loss and validation loss under both seeds).
  _, config, _, _ = tiny_run
  other = TrainConfig(**dict(TINY, seed=1))
  with jax.enable_x64(config.float64), compiles_logged() as compiled:
    zero, one = get_trainer(plan, config), get_trainer(plan, other)
    assert one.epoch_fn is zero.epoch_fn and one.config.seed == 1
    state = zero.init_state()
    losses = [float(t.epoch_step(state, 0)[1]["loss"]) for t in (zero, one)]
    validation = [float(t.validation_loss(state)) for t in (zero, one)]
    _, _, metrics = train(plan=plan, config=other, checkpoint_dir=tmp_path / "seed1")
  assert not [name for name in compiled if "_epoch_step" in name or "_validation" in name], compiled
  assert losses[0] != losses[1] and validation[0] != validation[1]
  assert np.isfinite(losses).all() and np.isfinite(validation).all()
  assert metrics["history"][0]["validation_loss"] != validation[0]  # seed 1's own start, on its own states
  assert checkpoints.load_policy(tmp_path / "seed1", "latest")[2].seed == 1


def test_a_damaged_checkpoint_is_refused_in_one_line(tiny_run, tmp_path):
  import shutil
  out, config, _, _ = tiny_run
  copy = tmp_path / "copy"
  shutil.copytree(out, copy)
  step_dir = copy / "checkpoints" / "latest" / str(config.epochs - 1)
  files = sorted((p for p in step_dir.rglob("*") if p.is_file()), key=lambda p: p.stat().st_size)
  for p in files[-3:]:  # the data files: cut them short, as a disk filling up mid-write would
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 3])
  with pytest.raises(BoxstepError, match="cannot be read") as err:
    checkpoints.load_policy(copy, config.epochs - 1)
  assert "\n" not in str(err.value)


def test_no_compiles_after_the_first_epoch(tiny_run, plan, tmp_path):
  # DAgger and sampled epochs share one compiled epoch function; validation, logging and checkpointing
  # compile nothing either, so every epoch after the first runs compiled code only.
  _, config, _, _ = tiny_run
  per_epoch = []
  with compiles_logged() as compiled:
    _, _, metrics = train(plan=plan, config=config.model_copy(update={"epochs": 8}),
                          checkpoint_dir=tmp_path / "run", progress_fn=lambda e, r: per_epoch.append(len(compiled)))
  kinds = {r["dagger"] for r in metrics["history"]}
  assert kinds == {True, False}  # both batch kinds ran
  assert per_epoch[1:] == [per_epoch[0]] * (len(per_epoch) - 1), compiled[per_epoch[0]:]


def test_a_learning_rate_warmup_ramps_adam_steps_up_from_zero():
  from train.trainer import make_optimizer

  def steps(config, n=7):
    opt = make_optimizer(config)
    params = {"w": jp.ones(2)}
    state, out = opt.init(params), []
    for _ in range(n):
      # A tiny gradient: plain Adam still moves by the full learning rate from its first step.
      updates, state = opt.update({"w": jp.array([1e-4, -1e-4])}, state, params)
      out.append(float(jp.abs(updates["w"][0])))
    return np.array(out)

  lr = 1e-3
  np.testing.assert_allclose(steps(TrainConfig(learning_rate=lr)), lr, rtol=1e-3)
  ramp = steps(TrainConfig(learning_rate=lr, lr_warmup_epochs=4))
  np.testing.assert_allclose(ramp, [0, lr / 4, lr / 2, 3 * lr / 4, lr, lr, lr], rtol=1e-3, atol=1e-12)
  assert "lr_warmup_epochs" in TrainConfig().epoch_settings()  # a resume may not change it

