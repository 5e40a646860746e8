"""`boxstep train` from the command line: one clear line for each bad input. (The tiny run from the command line
is in test_train.py, beside the run whose compiled trainer it reuses.)"""

import dataclasses

import pytest

from boxstep.cli import main
from boxstep_brax import DEFAULT_TASK, save_plan

from plans import step_plan


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
  return str(save_plan(step_plan(), tmp_path_factory.mktemp("plans") / "plan.npz"))


def run(capsys, *argv):
  rc = main(list(argv))
  return rc, capsys.readouterr()


@pytest.mark.parametrize("extra,match", [
    (["--set", "colour=red"], "unknown config key"),
    (["--set", "dagger_prob=1.5"], "dagger_prob"),
    (["--set", "batch_size=-4"], "batch_size"),
    (["--set", "relocation_transit_speed=-0.5"], "relocation_transit_speed"),
    (["--set", "relocation_transit_speed=.inf"], "relocation_transit_speed"),
    (["--config", "/nonexistent/config.yaml"], "no such config file"),
    (["--set", "hidden_sizes=[]"], "hidden_sizes"),
    (["--set", "hidden_sizes=[16,0]"], "hidden_sizes"),
])
def test_bad_config_gives_one_line(capsys, plan_file, tmp_path, extra, match):
  rc, cap = run(capsys, "train", "--plan", plan_file, "--out", str(tmp_path / "r"), *extra)
  assert rc == 2
  assert match in cap.err and len(cap.err.strip().splitlines()) == 1
  assert not (tmp_path / "r").exists()


def test_plan_for_another_task_is_refused(capsys, tmp_path):
  other = dataclasses.replace(DEFAULT_TASK, floor_friction=0.3)
  path = save_plan(step_plan(other), tmp_path / "other.npz")
  rc, cap = run(capsys, "train", "--plan", str(path), "--out", str(tmp_path / "r"))
  assert rc == 2 and "another task spec" in cap.err and "floor_friction" in cap.err


def test_plan_for_another_task_is_taken_with_its_task_file(capsys, plan_file, tmp_path):
  other = dataclasses.replace(DEFAULT_TASK, finger_friction=0.3)
  path = save_plan(step_plan(other), tmp_path / "other.npz")
  task_file = tmp_path / "task.json"
  task_file.write_text(other.to_json())
  out = tmp_path / "taken"
  out.mkdir()
  (out / "notes.txt").write_text("mine")
  # With the plan's own task the task check passes: the run directory is what refuses it, later.
  rc, cap = run(capsys, "train", "--plan", str(path), "--task", str(task_file), "--out", str(out))
  assert rc == 2 and "already exists" in cap.err
  rc, cap = run(capsys, "train", "--plan", plan_file, "--task", str(task_file), "--out", str(tmp_path / "r"))
  assert rc == 2 and "another task spec" in cap.err and "finger_friction" in cap.err and "--task" not in cap.err
  rc, cap = run(capsys, "train", "--plan", str(path), "--out", str(tmp_path / "r"))
  assert rc == 2 and "finger_friction" in cap.err and "--task JSON" in cap.err
  rc, cap = run(capsys, "train", "--plan", str(path), "--task", str(tmp_path / "none.json"), "--out", str(out))
  assert rc == 2 and "cannot read" in cap.err and len(cap.err.strip().splitlines()) == 1
  assert not (tmp_path / "r").exists() and sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_missing_plan_is_refused(capsys, tmp_path):
  rc, cap = run(capsys, "train", "--plan", str(tmp_path / "none.npz"), "--out", str(tmp_path / "r"))
  assert rc == 2 and "no such plan file" in cap.err


def test_existing_run_needs_resume_and_resume_needs_a_run(capsys, plan_file, tmp_path):
  out = tmp_path / "taken"
  out.mkdir()
  (out / "notes.txt").write_text("mine")
  rc, cap = run(capsys, "train", "--plan", plan_file, "--out", str(out))
  assert rc == 2 and "already exists" in cap.err
  assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
  rc, cap = run(capsys, "train", "--plan", plan_file, "--out", str(tmp_path / "never"), "--resume")
  assert rc == 2 and "nothing to resume" in cap.err
  assert cap.out == ""  # refused before the "training ..." banner, which would name settings it never ran


def test_warm_start_flags_are_checked_before_anything_runs(capsys, plan_file, tmp_path):
  rc, cap = run(capsys, "train", "--plan", plan_file, "--out", str(tmp_path / "r"), "--resume",
                "--init-from", str(tmp_path))
  assert rc == 2 and "pass one of them" in cap.err
  rc, cap = run(capsys, "train", "--plan", plan_file, "--out", str(tmp_path / "r"), "--init-checkpoint", "3")
  assert rc == 2 and "needs --init-from" in cap.err
  rc, cap = run(capsys, "train", "--plan", plan_file, "--out", str(tmp_path / "r"), "--init-from",
                str(tmp_path / "none"))
  assert rc == 2 and "not a run directory" in cap.err and len(cap.err.strip().splitlines()) == 1
  rc, cap = run(capsys, "train", "--plan", plan_file, "--out", str(tmp_path / "r"), "--init-from", str(tmp_path),
                "--init-checkpoint", "foo")
  assert rc == 2 and "--init-checkpoint 'foo'" in cap.err and len(cap.err.strip().splitlines()) == 1
  assert not (tmp_path / "r").exists()


def test_warm_start_from_another_network_is_refused_before_anything_runs(capsys, plan_file, tmp_path):
  import jax

  from boxstep_brax import load_plan
  from train import networks
  from train.checkpoints import RunDirectory
  from train.config import TrainConfig
  source = tmp_path / "table2"
  run_dir = RunDirectory(source, TrainConfig.create(), load_plan(plan_file))
  run_dir.save_latest(0, {"params": networks.init_policy_params(jax.random.PRNGKey(0))})
  run_dir.close()
  rc, cap = run(capsys, "train", "--plan", plan_file, "--out", str(tmp_path / "r"), "--init-from", str(source),
                "--init-checkpoint", "latest", "--set", "hidden_sizes=[64,64]")
  assert rc == 2 and len(cap.err.strip().splitlines()) == 1
  assert "hidden layers [32, 16, 8]" in cap.err and "hidden_sizes=[64, 64]" in cap.err
  assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("raised,line", [
    (KeyboardInterrupt(), "boxstep train: interrupted"),
    (KeyboardInterrupt("interrupted after epoch 3; checkpoint saved"), "boxstep train: interrupted after epoch 3"),
])
def test_ctrl_c_gives_one_line_that_says_so(capsys, monkeypatch, plan_file, tmp_path, raised, line):
  # A second Ctrl-C inside an epoch raises a bare KeyboardInterrupt, whose message is empty.
  def interrupted(args):
    raise raised
  monkeypatch.setattr("train.cli.run", interrupted)
  rc, cap = run(capsys, "train", "--plan", plan_file, "--out", str(tmp_path / "r"))
  assert rc == 130
  assert cap.err.startswith(line) and len(cap.err.strip().splitlines()) == 1


def test_a_resume_on_another_simulator_says_so_before_training(capsys, monkeypatch, plan_file, tmp_path):
  import json

  from boxstep_brax import load_plan
  from boxstep_brax.provenance import stack_versions
  from train.checkpoints import RunDirectory
  from train.config import TrainConfig
  RunDirectory(tmp_path / "r", TrainConfig.create(), load_plan(plan_file)).close()
  older = dict(stack_versions(), mujoco="3.3.0")
  (tmp_path / "r" / "versions.json").write_text(json.dumps([{"from_epoch": 0, "versions": older}]))

  def stop(**kwargs):
    raise KeyboardInterrupt("stopped by the test")
  monkeypatch.setattr("train.trainer.train", stop)
  rc, cap = run(capsys, "train", "--plan", plan_file, "--out", str(tmp_path / "r"), "--resume")
  assert rc == 130
  assert f"resuming on other versions than the run's last epochs trained with (mujoco 3.3.0 -> " \
         f"{stack_versions()['mujoco']})" in cap.out
