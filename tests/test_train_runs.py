"""eval/train_runs.py: runs grouped by the trainer they compile; a worker process's failure reaches the main one.
(An interrupted reproduce with a worker: tests/test_reproduce.py.)"""

import os

import pytest

from boxstep_brax.errors import BoxstepError
from eval.reproduce import run_configs
from eval.scales import get_scale
from eval.train_runs import default_jobs, train_runs, training_groups
from train.config import TrainConfig


def test_runs_that_share_a_compiled_trainer_are_one_group():
  # The test scale's guided column has the imitation column's epoch settings; the quick scale's fifth column
  # has its own learning rate, so three trainers.
  assert training_groups(run_configs(get_scale("test"))) == [[("guided", 0), ("guided_imitation", 0)],
                                                             [("unguided", 0)]]
  assert training_groups(run_configs(get_scale("quick"))) == [[("guided", 0)], [("unguided", 0)],
                                                              [("guided_imitation", 0)]]
  # The seed is not compiled (train.trainer.compiled_settings): a group holds every seed of its columns.
  assert training_groups(run_configs(get_scale("test", 2))) == [
      [("guided", 0), ("guided_imitation", 0), ("guided", 1), ("guided_imitation", 1)], [("unguided", 0), ("unguided", 1)]]


def test_default_jobs_on_a_cpu_is_a_process_per_group_up_to_one_more_than_the_cores_as_memory_allows():
  from boxstep_brax.provenance import usable_cores
  from eval.train_runs import MAIN_PROCESS_BYTES, PROCESS_MEMORY_BYTES, available_memory_bytes
  cores = usable_cores()
  assert cores <= (os.cpu_count() or 1)
  plenty = 1000 * PROCESS_MEMORY_BYTES
  assert default_jobs(1, plenty) == 1
  assert default_jobs(3, plenty) == min(3, cores + 1)
  assert default_jobs(100, plenty) == cores + 1
  # Memory for two workers and the main process beside them: two, however many cores; for two workers alone,
  # one (the main process trains); for less than one: one.
  assert default_jobs(100, 2 * PROCESS_MEMORY_BYTES + MAIN_PROCESS_BYTES) == min(2, cores + 1)
  assert default_jobs(100, 2 * PROCESS_MEMORY_BYTES) == 1
  assert default_jobs(100, 0.5 * PROCESS_MEMORY_BYTES) == 1
  memory = available_memory_bytes()  # this machine's (Linux): a positive number
  assert memory is None or memory > 0


def test_a_workers_failure_is_raised_in_the_main_process(tmp_path):
  config = TrainConfig(batch_size=4, horizon=4, epochs=2)
  called = []
  with pytest.raises(BoxstepError, match="a plan is needed"):
    train_runs(None, [[("guided", config, tmp_path / "a")], []], jobs=2, no_progress=True, on_trained=called.append)
  assert 0 not in called  # the failed group is not handed on (the empty one may be, if it ended first)


def test_a_worker_that_dies_is_one_line_with_resume(tmp_path):
  import multiprocessing
  import threading

  from plans import step_plan

  # The worker is killed (as the OOM killer would) while it builds and compiles its trainer.
  config = TrainConfig(batch_size=4, horizon=4, epochs=2)
  killer = threading.Timer(8.0, lambda: [child.kill() for child in multiprocessing.active_children()])
  killer.start()
  try:
    with pytest.raises(BoxstepError, match=r"worker process died .*--jobs 1.*--resume"):
      train_runs(step_plan(), [[("guided", config, tmp_path / "a")], []], jobs=2, no_progress=True)
  finally:
    killer.cancel()


def test_on_trained_runs_here_while_the_others_train_and_its_error_stops_them_and_no_other_child(tmp_path):
  import multiprocessing
  import os
  import time

  from plans import step_plan

  # A worker trains the first group; the second, empty, has trained at once, and its on_trained comes in this
  # process while the first still builds its trainer, then fails (as an evaluation of reproduce's could).
  bystander = multiprocessing.get_context("spawn").Process(target=time.sleep, args=(120,))
  bystander.start()
  seen = []

  def on_trained(position):
    seen.append((position, os.getpid(), len(multiprocessing.active_children()),
                 (tmp_path / "a" / "metrics.jsonl").exists()))
    raise RuntimeError("evaluation failed")

  try:
    config = TrainConfig(batch_size=4, horizon=4, epochs=2)
    with pytest.raises(RuntimeError, match="evaluation failed"):
      train_runs(step_plan(), [[("guided", config, tmp_path / "a")], []], jobs=2, no_progress=True,
                 on_trained=on_trained)
    # Both workers alive beside the bystander (the pool starts one per group handed out), the first group not yet
    # trained.
    assert seen == [(1, os.getpid(), 3, False)]
    assert bystander.is_alive(), "a child process that the pool did not start was stopped"
    assert multiprocessing.active_children() == [bystander]
    assert not (tmp_path / "a" / "metrics.jsonl").exists(), "the worker trained on after the main process failed"
  finally:
    bystander.kill()


def test_on_trained_follows_each_group_in_one_process(tmp_path):
  called = []
  train_runs(None, [[], []], jobs=1, no_progress=True, on_trained=called.append)
  assert called == [0, 1]


def test_seed_batches_put_a_columns_seeds_in_one_program_and_imitation_runs_alone(tmp_path):
  from eval.train_runs import seed_batches
  configs = run_configs(get_scale("paper"))  # 3 seeds × guided, unguided, guided from the imitation start
  for group in training_groups(configs):
    runs = [(kind, configs[kind, seed], tmp_path / f"{kind}_s{seed}") for kind, seed in group]
    batches = seed_batches(runs)
    if group[0][0] == "guided_imitation":
      assert batches == [[run] for run in runs]
    else:
      assert batches == [runs]
  # A run already begun (here, its directory made and no checkpoint yet) does not join new ones.
  kind_runs = [("guided", configs["guided", s], tmp_path / f"g{s}") for s in range(3)]
  (tmp_path / "g1").mkdir()
  (tmp_path / "g1" / "config.json").write_text("{}")
  assert seed_batches(kind_runs) == [[kind_runs[0], kind_runs[2]], [kind_runs[1]]]
  # Runs of two kinds, even of one compiled trainer (the test scale's guided columns), are two programs.
  test = run_configs(get_scale("test", 2))
  group = [(k, test[k, s], tmp_path / f"t{k}{s}") for k, s in training_groups(test)[0]]
  assert [[r[0] for r in b] for b in seed_batches(group)] == [["guided", "guided"], ["guided_imitation"],
                                                              ["guided_imitation"]]


def test_a_deadline_stops_a_runs_epochs_and_its_group_trains_on_in_the_next_call(tmp_path, monkeypatch):
  import json
  import time

  import eval.train_runs
  from plans import step_plan
  from test_train import TINY

  monkeypatch.setattr(eval.train_runs, "MIN_START_S", 0.0)  # start with whatever is left
  # tests/test_train.py's run (5 epochs, no time budget of its own): its compiles are in the shared cache by now
  # (that file's tests start first), and the trainer honouring a time budget is tested there.
  config = TrainConfig(**TINY)
  run_dir, called = tmp_path / "guided_s0", []

  def epochs():
    return [json.loads(line)["epoch"] for line in (run_dir / "metrics.jsonl").read_text().splitlines()]

  left_out = train_runs(step_plan(), [[("guided", config, run_dir)]], jobs=1, no_progress=True,
                        on_trained=called.append, deadline=time.time() + 0.01)
  # The first epoch outlasts the 10 ms: the run stops after it, saved, and has not finished. (Half a second was
  # not enough where this process had compiled the run already: three epochs fit in it, 2026-12-22.)
  assert left_out == ["guided_s0"] and called == [] and epochs() == [0]
  # The deadline is the invocation's, not the run's: its saved config keeps its own (no) time budget.
  assert json.loads((run_dir / "config.json").read_text())["time_budget_s"] is None
  # Without a deadline it trains on from its checkpoint to its last epoch, and its group has trained.
  assert train_runs(step_plan(), [[("guided", config, run_dir)]], jobs=1, no_progress=True,
                    on_trained=called.append) == []
  assert called == [0] and epochs() == list(range(config.epochs))
  # A deadline already past starts nothing, a finished run is not one it left out, and while a run is unfinished no
  # group is reported trained; once none is, every group is, after the training.
  groups = [[("guided", config, run_dir)], [("guided", config, tmp_path / "new")]]
  assert train_runs(step_plan(), groups, jobs=1, no_progress=True, on_trained=called.append,
                    deadline=time.time() - 1) == ["new"]
  assert called == [0] and not (tmp_path / "new").exists()
  assert train_runs(step_plan(), groups[:1], jobs=1, no_progress=True, on_trained=called.append,
                    deadline=time.time() - 1) == []
  assert called == [0, 0]


def test_a_progress_line_is_one_write_so_that_worker_processes_do_not_interleave_it(monkeypatch):
  # print() writes a line's text and its newline apart: two workers sharing a pipe interleaved them.
  import sys

  from eval.train_runs import _progress_bar

  class Recorder:
    def __init__(self):
      self.writes = []

    def write(self, text):
      self.writes.append(text)

    def flush(self):
      pass

  out = Recorder()
  monkeypatch.setattr(sys, "stdout", out)
  bar, progress = _progress_bar("guided seed 2", TrainConfig(epochs=50), True, 0)
  progress(25, {"loss": 1.5, "validation_loss": 2.0, "validation_final_error": 0.25})
  progress(26, {"loss": 1.0})  # not a 25th epoch: no line
  bar.close()
  assert out.writes == ["      guided seed 2 epoch 25: loss 1.5, validation 2, final error 0.25 m\n"]


def test_an_imitation_start_begins_before_a_deadline_only_with_as_long_as_another_seeds_took_left(
    tmp_path, monkeypatch, capsys):
  # The deadline stops epochs, not an imitation start: begun with too little left, a start (147-185 s on an H100
  # at the paper scale) would run on past it, and past the call that gave the deadline.
  import json
  import time

  import eval.train_runs
  from eval.train_runs import train_group

  config = run_configs(get_scale("test"))["guided_imitation", 0]
  assert config.imitation_iterations > 0
  done, new = tmp_path / "guided_imitation_s0", tmp_path / "guided_imitation_s1"
  # Seed 0's start is saved (an Orbax step folder is a checkpoint once its metadata is written) and took 300 s.
  (done / "checkpoints" / "start" / "0").mkdir(parents=True)
  (done / "checkpoints" / "start" / "0" / "_CHECKPOINT_METADATA").write_text("{}")
  (done / "imitation.jsonl").write_text("".join(json.dumps({"iteration": i, "seconds": s}) + "\n"
                                                for i, s in enumerate([120.0, 90.0, 90.0])))
  trained = []
  monkeypatch.setattr(eval.train_runs, "train_one",
                      lambda plan, config, run_dir, *args: trained.append(run_dir.name) or "epochs")
  group = [("guided_imitation", config.model_copy(update={"seed": 1}), new), ("guided_imitation", config, done)]
  # 200 s left: enough to go on from seed 0's start (over MIN_START_S), not for seed 1's own.
  assert train_group(None, group, True, deadline=time.time() + 200) == ["guided_imitation_s1"]
  assert trained == ["guided_imitation_s0"]
  out = capsys.readouterr().out
  assert "guided_imitation seed 1: left to a --resume" in out and "(an imitation start took 300 s)" in out
  # 500 s left (over 300 + MIN_START_S): both.
  trained.clear()
  assert train_group(None, group, True, deadline=time.time() + 500) == []
  assert trained == ["guided_imitation_s1", "guided_imitation_s0"]
