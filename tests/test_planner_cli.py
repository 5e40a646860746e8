"""`boxstep plan` in-process: outputs, and bad input refused with exit 2, one line, nothing written."""

from __future__ import annotations

import json

import pytest

from boxstep.cli import main
from boxstep_brax.plan import load_plan
from boxstep_brax.task import DEFAULT_TASK

from cli_output import one_line_error


def files_under(path):
  return sorted(p.relative_to(path) for p in path.rglob("*"))


def test_plan_writes_plan_and_picture_and_says_where(tmp_path, capsys):
  out = tmp_path / "plans" / "p.npz"
  assert main(["plan", "--seed", "1", "--out", str(out), "--no-progress"]) == 0
  printed = capsys.readouterr().out
  assert str(out) in printed and str(out.with_suffix(".png")) in printed
  assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
  plan = load_plan(out)
  assert plan.seed == 1 and plan.task == DEFAULT_TASK
  assert main(["plan", "--check", str(out)]) == 0
  # Refuses to overwrite without --force, and leaves the file as it was.
  before = out.read_bytes()
  assert main(["plan", "--seed", "2", "--out", str(out), "--no-progress"]) == 2
  one_line_error(capsys, "already exists", "--force")
  assert out.read_bytes() == before


@pytest.mark.parametrize("argv, words", [
    (["--max-samples", "0"], ["--max-samples"]),
    (["--max-samples", "-3"], ["--max-samples"]),
    (["--seed", "-1"], ["--seed"]),
    (["--tries", "0"], ["--tries"]),
    (["--out", "{tmp}/plan.txt"], [".npz"]),
    (["--out", "{tmp}/a_file/plan.npz"], ["not a directory"]),
    (["--out", "/proc/no_such_dir/plan.npz"], ["cannot write"]),
])
def test_bad_arguments_exit_2_and_write_nothing(tmp_path, capsys, argv, words):
  (tmp_path / "a_file").write_text("x")
  argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
  if "--out" not in argv:
    argv += ["--out", str(tmp_path / "out" / "plan.npz")]
  before = files_under(tmp_path)
  assert main(["plan", "--no-progress", *argv]) == 2
  one_line_error(capsys, *words)
  assert files_under(tmp_path) == before


@pytest.mark.parametrize("goal, words", [
    ((2.5, 0.3, 0.0), ["goal_pose", "inside the step"]),
    ((0.5, 0.45, 0.0), ["goal_pose", "step top"]),
    ((9.0, 0.45, 0.0), ["goal_pose", "workspace"]),
])
def test_unplannable_task_exits_2_and_writes_nothing(tmp_path, capsys, goal, words):
  task_file = tmp_path / "task.json"
  task_file.write_text(json.dumps({"goal_pose": list(goal)}))
  before = files_under(tmp_path)
  assert main(["plan", "--no-progress", "--task", str(task_file), "--out", str(tmp_path / "p.npz")]) == 2
  one_line_error(capsys, *words)
  assert files_under(tmp_path) == before


def test_unreadable_task_file_exits_2(tmp_path, capsys):
  assert main(["plan", "--no-progress", "--task", str(tmp_path / "none.json"),
               "--out", str(tmp_path / "p.npz")]) == 2
  one_line_error(capsys, "cannot read")


def test_budget_exhausted_says_how_far_it_got(tmp_path, capsys):
  out = tmp_path / "p.npz"
  rc = main(["plan", "--no-progress", "--max-samples", "2", "--out", str(out)])
  assert rc not in (0, 2)
  err = one_line_error(capsys, "no plan found within 2 samples", "best node", "from the goal")
  assert "m from the goal" in err
  assert files_under(tmp_path) == []
