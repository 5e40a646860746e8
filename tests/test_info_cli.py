"""`boxstep info` in-process: the files it writes, and what it refuses (one line, exit 2, nothing written)."""

from __future__ import annotations

import json

import pytest

from boxstep.cli import main
from boxstep_brax.task import DEFAULT_TASK, TaskSpec

from cli_output import one_line_error


def test_info_json_is_the_task_spec(capsys):
  assert main(["info", "--json"]) == 0
  assert TaskSpec.from_dict(json.loads(capsys.readouterr().out)) == DEFAULT_TASK


def test_info_writes_the_model_and_the_picture_where_it_says(tmp_path, capsys):
  xml, picture = tmp_path / "task.xml", tmp_path / "task.svg"
  assert main(["info", "--write-xml", str(xml), "--picture", str(picture)]) == 0
  out = capsys.readouterr().out
  assert f"wrote {xml}" in out and f"wrote {picture}" in out
  assert xml.read_text().lstrip().startswith("<mujoco")
  assert b"<svg" in picture.read_bytes()[:2000]  # the format its suffix names
  assert sorted(p.name for p in tmp_path.iterdir()) == ["task.svg", "task.xml"]


@pytest.mark.parametrize("flag", ["--write-xml", "--picture"])
def test_info_keeps_an_existing_file_unless_forced(tmp_path, capsys, flag):
  earlier = tmp_path / ("plan.npz" if flag == "--write-xml" else "earlier.png")
  earlier.write_bytes(b"someone's file")
  assert main(["info", flag, str(earlier)]) == 2
  one_line_error(capsys, flag, "already exists", "--force")
  assert earlier.read_bytes() == b"someone's file"
  if flag == "--write-xml":  # the cheap one to write: --force does
    assert main(["info", flag, str(earlier), "--force"]) == 0
    assert earlier.read_text().lstrip().startswith("<mujoco")


@pytest.mark.parametrize("name,words", [("", ("is a directory",)), ("task", ("suffix", ".png")),
                                        ("task.txt", ("suffix", ".png"))])
def test_info_refuses_a_picture_path_it_would_not_write_as_given(tmp_path, capsys, name, words):
  # matplotlib would write "task" as task.png, and fail on .txt after the render.
  path = tmp_path / name if name else tmp_path
  assert main(["info", "--picture", str(path)]) == 2
  one_line_error(capsys, "--picture", *words, printed_nothing=True)  # refused before the spec is printed
  assert list(tmp_path.iterdir()) == []


def test_info_json_with_files_to_write_is_refused(tmp_path, capsys):
  assert main(["info", "--json", "--write-xml", str(tmp_path / "m.xml")]) == 2
  one_line_error(capsys, "--json", "--write-xml")
  assert list(tmp_path.iterdir()) == []
