"""boxstep_brax.paths: the output-path checks and the atomic writer every result file goes through; and text that a
plain-ASCII locale cannot encode, in those files and on the CLI's stdout."""

import json
import os

import numpy as np
import pytest

from boxstep_brax.errors import BoxstepError
from boxstep_brax.paths import check_output_file, write_atomic, write_json_atomic


def test_an_atomic_write_replaces_the_file_and_leaves_no_temporary(tmp_path):
  path = tmp_path / "r.json"
  path.write_text("old")
  write_json_atomic(path, {"x": np.float32(1.5)}, default=lambda o: o.item())
  assert json.loads(path.read_text()) == {"x": 1.5}
  assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


@pytest.mark.parametrize("new", ['{"epochs": 30}', b"PK\x03\x04 a plan's bytes"])
def test_a_write_that_fails_before_the_rename_keeps_the_old_file(tmp_path, monkeypatch, new):
  path = tmp_path / "config.json"
  path.write_text('{"epochs": 3}')

  def killed(*_):
    raise KeyboardInterrupt  # as a Ctrl-C between the write and the rename would

  monkeypatch.setattr(os, "replace", killed)
  with pytest.raises(KeyboardInterrupt):
    write_atomic(path, new)
  assert path.read_text() == '{"epochs": 3}'
  assert sorted(p.name for p in tmp_path.iterdir()) == ["config.json"]


def test_a_json_value_it_cannot_write_leaves_the_old_file(tmp_path):
  path = tmp_path / "r.json"
  path.write_text("old")
  with pytest.raises(TypeError):
    write_json_atomic(path, {"x": object()})
  assert path.read_text() == "old"


def test_output_checks_refuse_a_directory_an_existing_file_and_a_missing_parent(tmp_path):
  with pytest.raises(BoxstepError, match="is a directory"):
    check_output_file(tmp_path, "--json")
  (tmp_path / "a.json").write_text("{}")
  with pytest.raises(BoxstepError, match="already exists"):
    check_output_file(tmp_path / "a.json", "--out", overwrite=False)
  with pytest.raises(BoxstepError, match="no such directory"):
    check_output_file(tmp_path / "missing" / "a.json", "--json", parent_must_exist=True)
  assert check_output_file(tmp_path / "new" / "a.json", "--json") == tmp_path / "new" / "a.json"
  assert not (tmp_path / "new").exists()  # a check writes nothing


def python_under_an_ascii_locale(code: str, *argv: str):
  """`code` run by a Python whose locale encoding is ASCII (no C.UTF-8 coercion, no UTF-8 mode)."""
  import subprocess
  import sys
  env = {**os.environ, "LC_ALL": "POSIX", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0"}
  done = subprocess.run([sys.executable, "-c", code, *argv], env=env, capture_output=True)
  assert done.returncode == 0, done.stderr.decode(errors="replace")
  return done


def test_text_is_written_as_utf8_under_an_ascii_locale(tmp_path):
  # table3.md holds "±" and "—": the main job's last write must not fail on a machine whose locale is plain
  # ASCII (or Latin-1, which has no "—"), after all its training.
  path = tmp_path / "table3.md"
  python_under_an_ascii_locale("import sys; from boxstep_brax.paths import write_atomic; "
                               "write_atomic(sys.argv[1], '| 0.0305 \\u00b1 0.0020 | \\u2014 |')", str(path))
  assert path.read_bytes() == "| 0.0305 \u00b1 0.0020 | \u2014 |".encode("utf-8")


def test_the_cli_prints_what_an_ascii_locale_cannot_encode_escaped():
  done = python_under_an_ascii_locale("from boxstep import cli; cli._escape_unencodable_stdout(); "
                                      "print('0.0305 \\u00b1 0.0020')")
  assert done.stdout == b"0.0305 \\xb1 0.0020\n"
