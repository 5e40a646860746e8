"""`boxstep reproduce --scale test`: end to end, every promised file; refusals of bad input.

The guided run's trainer compile is shared with tests/test_eval.py's fixture (same config but epochs)
when both run in one session.
"""

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from boxstep.cli import main
from boxstep_brax import DEFAULT_TASK
from eval.reproduce import COLUMNS, PAPER
from eval.scales import SCALES, get_scale
from train import checkpoints

from processes import ROOT, wait_for_a_checkpoint



@pytest.fixture(scope="module")
def results(tmp_path_factory):
  out = tmp_path_factory.mktemp("reproduce") / "results"
  rc = main(["reproduce", "--scale", "test", "--out", str(out), "--no-progress"])
  assert rc == 0
  return out


def test_reproduce_writes_every_promised_file(results):
  for name in ("plan.npz", "plan.png", "table3.md", "table3.json", "baselines.json", "reproduce.json",
               "fig2_final_positions.png", "fig3_losses.png", "fig4_timelapse.png",
               "eval/guided_s0.json", "eval/unguided_s0.json", "eval/guided_imitation_s0.json",
               "runs/guided_imitation_s0/imitation.jsonl"):
    assert (results / name).is_file() and (results / name).stat().st_size > 0, name
  videos = list(results.glob("guided_rollout.*"))
  assert len(videos) == 1 and videos[0].suffix in (".mp4", ".gif") and videos[0].stat().st_size > 0
  for kind in ("guided", "unguided", "guided_imitation"):
    assert (results / "runs" / f"{kind}_s0" / "checkpoints" / "latest").is_dir()
  assert (results / "runs" / "guided_imitation_s0" / "checkpoints" / "start").is_dir()
  assert not (results / "runs" / "guided_s0" / "checkpoints" / "start").exists()
  for png in results.glob("*.png"):
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_table3_has_the_papers_four_columns_and_the_imitation_start(results):
  t = json.loads((results / "table3.json").read_text())
  assert set(t["columns"]) == set(PAPER) | {"guided_imitation"} == {k for k, _ in COLUMNS}
  for key, col in t["columns"].items():
    assert col["paper_position_error"] == PAPER.get(key)
    assert set(col["position_error"]) >= {"mean", "std", "n", "per_seed"}
    assert col["position_error"]["n"] == 1 and 0.0 <= col["success_rate"]["mean"] <= 1.0
    assert sum(col["end_place_counts"].values()) == col["episodes_per_seed"]
    assert 0.0 <= col["success_at_rest_rate"]["mean"] <= col["success_rate"]["mean"]
  for kind in ("guided", "guided_imitation"):
    evaluated = json.loads((results / "eval" / f"{kind}_s0.json").read_text())
    assert t["columns"][kind]["position_error"]["mean"] == pytest.approx(evaluated["position_error_mean"])
  md = (results / "table3.md").read_text()
  for number in ("0.0707", "0.8945", "2.5306", "0.0305", "EE relocation", "success rate", "at rest", "boxes ended",
                 "imitation start"):
    assert number in md


def test_reproduce_json_records_command_hardware_versions_scale_and_stage_times(results):
  from boxstep_brax.provenance import stack_versions
  from eval.train_runs import default_jobs
  r = json.loads((results / "reproduce.json").read_text())
  assert r["finished"] is True
  assert r["command"].startswith("boxstep reproduce --scale test")
  assert r["hardware"] and r["devices"]
  assert r["versions"] == stack_versions() and r["versions"]["mujoco-mjx"]
  # The test scale's two compiled trainers, one process each as the cores and the memory it saw allow.
  assert r["jobs"] == default_jobs(2, r["available_memory_bytes"]) and r["available_memory_bytes"] > 0
  assert r["scale"]["train"] == SCALES["test"]["train"]
  assert set(r["stage_wall_s"]) == {"plan", "train", "baselines", "evaluate", "table", "figures"}
  assert all(v >= 0 for v in r["stage_wall_s"].values())


def test_resume_trains_what_is_missing_and_redoes_the_rest(results, tmp_path, capfd):
  out = tmp_path / "r"
  shutil.copytree(results, out)
  shutil.rmtree(out / "runs" / "unguided_s0")  # as if killed before the unguided run began
  (out / "table3.md").unlink()
  (out / "eval" / "guided_s0.json").unlink()
  guided_log = (out / "runs" / "guided_s0" / "metrics.jsonl").read_bytes()
  # First with a deadline that leaves no time to start the unguided run: the missing run is named and left for the
  # next --resume, and nothing is evaluated (that --resume evaluates every run) nor tabled.
  capfd.readouterr()
  assert main(["reproduce", "--scale", "test", "--out", str(out), "--no-progress", "--resume",
               "--stop-after", "1"]) == 0
  printed = capfd.readouterr().out  # the fd's: a training worker process prints what it did not start
  assert "unguided seed 0: left to a --resume, 0 s of the deadline left" in printed
  assert ("stopped: --stop-after 1 s is spent, 1 of 3 runs have not finished (unguided_s0); continue with "
          "--resume") in printed
  assert not (out / "runs" / "unguided_s0").exists() and not (out / "table3.md").exists()
  assert not (out / "eval" / "guided_s0.json").exists()
  r = json.loads((out / "reproduce.json").read_text())
  assert r["finished"] is False and r["unfinished"] == ["unguided_s0"]
  assert r["command"].endswith("--stop-after 1 --resume")
  assert main(["reproduce", "--scale", "test", "--out", str(out), "--no-progress", "--resume"]) == 0
  assert (out / "runs" / "guided_s0" / "metrics.jsonl").read_bytes() == guided_log  # finished: not retrained
  rows = (out / "runs" / "unguided_s0" / "metrics.jsonl").read_text().splitlines()
  assert [json.loads(r)["epoch"] for r in rows] == list(range(SCALES["test"]["train"]["epochs"]))
  assert (out / "table3.md").is_file() and (out / "eval" / "guided_s0.json").is_file()
  r = json.loads((out / "reproduce.json").read_text())
  assert r["finished"] and r["command"].endswith("--resume")
  assert r["earlier"][0]["command"].startswith("boxstep reproduce --scale test") and r["earlier"][0]["finished"]
  assert r["earlier"][0]["versions"] == r["versions"]
  assert r["earlier"][1]["unfinished"] == ["unguided_s0"] and not r["earlier"][1]["finished"]
  assert "unfinished" not in r


@pytest.mark.parametrize("extra, words", [([], "nothing to resume"), (["--seeds", "2"], "not 'test' with 2")])
def test_resume_refuses_what_it_cannot_continue(results, tmp_path, capsys, extra, words):
  out = tmp_path / "r"
  if extra:
    shutil.copytree(results, out)
  else:
    out.mkdir()
  assert main(["reproduce", "--scale", "test", "--out", str(out), "--resume", *extra]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and words in err[0]


@pytest.mark.parametrize("record, words", [("{not json", "not valid JSON"), ("[]", "not a reproduce record"),
                                           ('{"scale": "test"}', "not a reproduce record")])
def test_resume_refuses_a_damaged_record(results, tmp_path, capsys, record, words):
  out = tmp_path / "r"
  shutil.copytree(results, out)
  (out / "reproduce.json").write_text(record)
  before = sorted((p, p.stat().st_mtime_ns) for p in out.rglob("*"))
  assert main(["reproduce", "--scale", "test", "--out", str(out), "--resume"]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and words in err[0], err
  assert sorted((p, p.stat().st_mtime_ns) for p in out.rglob("*")) == before


def test_resume_refuses_another_task_and_a_bad_task_file(results, tmp_path, capsys):
  out = tmp_path / "r"
  shutil.copytree(results, out)
  before = sorted((p, p.stat().st_mtime_ns) for p in out.rglob("*"))
  task_file = tmp_path / "task.json"
  task_file.write_text(dataclasses.replace(DEFAULT_TASK, finger_friction=0.3).to_json())
  assert main(["reproduce", "--scale", "test", "--out", str(out), "--resume", "--task", str(task_file)]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and "another task spec" in err[0] and "finger_friction" in err[0]
  task_file.write_text("{not json")
  assert main(["reproduce", "--scale", "test", "--out", str(tmp_path / "new"), "--task", str(task_file)]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and "not valid JSON" in err[0]
  assert not (tmp_path / "new").exists()
  assert sorted((p, p.stat().st_mtime_ns) for p in out.rglob("*")) == before


def test_sigterm_to_a_reproduce_stops_its_workers_too_each_run_saved(results, tmp_path, private_cache_env):
  # Two trainers at the test scale, each in a worker process (after `results`: the compilation cache holds both
  # trainers). The SIGTERM goes to the main process alone (as `kill` or `timeout` sends it): it must stop the
  # workers as well, each run with its last logged epoch checkpointed, and leave no process training on.
  out = tmp_path / "results"
  proc = subprocess.Popen([sys.executable, "-m", "boxstep.cli", "reproduce", "--scale", "test", "--jobs", "2",
                           "--set", "epochs=100000", "--set", "checkpoint_every=1", "--out", str(out),
                           "--no-progress"], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          env=private_cache_env)
  runs = [out / "runs" / "guided_s0", out / "runs" / "unguided_s0"]
  try:
    for run in runs:
      wait_for_a_checkpoint(proc, run)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
  finally:
    proc.kill()
  assert proc.returncode == 130, err[-2000:]
  assert "--resume" in err
  logged = {}
  for run in runs:
    epochs = [json.loads(line)["epoch"] for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert checkpoints.checkpoint_steps(run)["latest"][-1] == epochs[-1], run.name
    logged[run] = len(epochs)
  time.sleep(5)
  assert {run: len((run / "metrics.jsonl").read_text().splitlines()) for run in runs} == logged  # nothing trains on


def test_reproduce_refuses_a_non_empty_out(tmp_path, capsys):
  (tmp_path / "something").write_text("x")
  assert main(["reproduce", "--scale", "test", "--out", str(tmp_path)]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and "not empty" in err[0]
  assert main(["reproduce", "--scale", "test", "--out", str(tmp_path / "something")]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and "is a file" in err[0]
  assert (tmp_path / "something").read_text() == "x"


@pytest.mark.parametrize("flag, value", [("--seeds", "0"), ("--stop-after", "0"), ("--stop-after", "-5"),
                                         ("--stop-after", "nan")])
def test_reproduce_refuses_zero_seeds_and_a_deadline_that_is_no_time(tmp_path, capsys, flag, value):
  assert main(["reproduce", "--scale", "test", flag, value, "--out", str(tmp_path / "r")]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and flag in err[0] and value in err[0]
  assert not (tmp_path / "r").exists()


def test_reproduce_refuses_a_deadline_that_is_no_number(tmp_path, capsys):
  # argparse's usage line and its error, exit 2.
  with pytest.raises(SystemExit) as e:
    main(["reproduce", "--scale", "test", "--stop-after", "ten", "--out", str(tmp_path / "r")])
  assert e.value.code == 2 and "--stop-after: invalid float value: 'ten'" in capsys.readouterr().err
  assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("item, words", [("mode=unguided", "mode"), ("seed=3", "seed"),
                                          ("dagger_rollouts=3", "must divide batch_size"),
                                          ("normalize_observations=true", "imitation_iterations needs"),
                                          ("colour=red", "unknown")])
def test_reproduce_refuses_a_bad_set_before_writing(tmp_path, capsys, item, words):
  assert main(["reproduce", "--scale", "test", "--set", item, "--out", str(tmp_path / "r")]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and words in err[0]
  assert not (tmp_path / "r").exists()


def test_dry_run_prints_every_runs_config_and_writes_nothing(tmp_path, capsys):
  from eval.reproduce import apply_sets, run_configs
  from train.config import TrainConfig
  out = tmp_path / "r"
  sets = ["--set", "epochs=7", "--set", "imitation_episodes=12"]
  assert main(["reproduce", "--scale", "quick", "--seeds", "2", *sets, "--out", str(out), "--dry-run"]) == 0
  printed = json.loads(capsys.readouterr().out)
  expected = run_configs(apply_sets(get_scale("quick", seeds=2), ["epochs=7", "imitation_episodes=12"]))
  assert set(printed["runs"]) == {f"{kind}_s{seed}" for kind, seed in expected} and len(expected) == 6
  for (kind, seed), config in expected.items():
    assert TrainConfig.create(**printed["runs"][f"{kind}_s{seed}"]) == config  # what `train --config` would build
  assert printed["scale"]["seeds"] == 2 and printed["scale"]["train"]["epochs"] == 7
  assert not out.exists()
  # Without --out, only a dry run goes ahead; a real one says so in one line.
  assert main(["reproduce", "--scale", "test", "--dry-run"]) == 0
  capsys.readouterr()
  assert main(["reproduce", "--scale", "test"]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and "--out is required" in err[0]


def test_several_jobs_keep_jax_from_preallocating_the_accelerator(monkeypatch, capsys):
  # Set before any JAX backend starts: with the default 75 % of a GPU's memory taken by the main process, its
  # workers would have none. One job leaves JAX's default; the default number (two on a GPU) does not; a user's
  # own setting wins.
  environ = {k: v for k, v in os.environ.items() if k != "XLA_PYTHON_CLIENT_PREALLOCATE"}
  monkeypatch.setattr(os, "environ", environ)
  assert main(["reproduce", "--scale", "test", "--jobs", "1", "--dry-run"]) == 0
  assert "XLA_PYTHON_CLIENT_PREALLOCATE" not in environ
  assert main(["reproduce", "--scale", "test", "--dry-run"]) == 0
  assert environ.pop("XLA_PYTHON_CLIENT_PREALLOCATE") == "false"
  assert main(["reproduce", "--scale", "test", "--jobs", "3", "--dry-run"]) == 0
  assert environ["XLA_PYTHON_CLIENT_PREALLOCATE"] == "false"
  environ["XLA_PYTHON_CLIENT_PREALLOCATE"] = "true"
  assert main(["reproduce", "--scale", "test", "--jobs", "3", "--dry-run"]) == 0
  assert environ["XLA_PYTHON_CLIENT_PREALLOCATE"] == "true"
  capsys.readouterr()


def test_scales_are_data_with_train_and_eval_settings():
  from train.config import TrainConfig
  for name in SCALES:
    s = get_scale(name)
    TrainConfig.create(**s["train"], mode="guided")  # every override is a valid config key and value
    assert TrainConfig.create(**{**s["train"], **s["imitation"]}, mode="guided").imitation_iterations > 0
    assert {"episodes", "horizon", "seed"} <= set(s["eval"]) and s["seeds"] >= 1
  assert get_scale("paper", seeds=5)["seeds"] == 5 and SCALES["paper"]["seeds"] == 3


def test_a_set_reaches_every_run_the_imitation_columns_preset_included():
  from eval.reproduce import apply_sets, run_configs
  quick = get_scale("quick")
  assert quick["imitation"]["validation_size"] != 16 and quick["imitation"]["epochs"] != 10
  configs = run_configs(apply_sets(quick, ["validation_size=16", "epochs=10"]))
  assert {(c.validation_size, c.epochs) for c in configs.values()} == {(16, 10)}
  # Keys the user leaves alone keep the imitation preset, and the scale itself is not changed.
  assert configs["guided_imitation", 0].learning_rate == quick["imitation"]["learning_rate"] != \
      configs["guided", 0].learning_rate
  assert get_scale("quick") == quick


def test_table3_of_the_papers_four_columns_alone():
  """A results dict without the imitation-start column (as notebook 03 builds one) gives the paper's four."""
  from eval.reproduce import table3, table3_markdown
  row = {"position_error_mean": 0.1, "success_rate": 0.5, "success_at_rest_rate": 0.5, "episodes": 2,
         "end_place_counts": {"floor": 1, "short": 0, "goal": 1, "past": 0}}
  table = table3({key: [row] for key in PAPER})
  assert set(table) == set(PAPER)
  md = table3_markdown(table, {"name": "quick", "success_threshold": 0.05,
                               "eval": {"episodes": 2, "seed": 0, "horizon": 3}}, "cpu")
  assert "imitation" not in md and md.splitlines()[2].count("|") == len(PAPER) + 2
