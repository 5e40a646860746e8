"""Plan files: a saved plan loads back identically; broken files are refused with one clear line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from boxstep.cli import main
from boxstep_brax.errors import PlanFileError
from boxstep_brax.plan import load_plan, save_plan
from boxstep_brax.task import DEFAULT_TASK
from planners.cmgmp import plan_motion
from planners.params import PlannerParams

ARRAYS = ("t", "box", "finger", "contact_body", "mode", "relocation")


@pytest.fixture(scope="module")
def plan():
  outcome = plan_motion(DEFAULT_TASK, PlannerParams(), seed=3)
  assert outcome.found
  return outcome.plan


@pytest.fixture
def saved(plan, tmp_path):
  return save_plan(plan, tmp_path / "plan.npz")


def contents(path):
  with np.load(path, allow_pickle=False) as z:
    return {k: z[k] for k in z.files}


def rewrite(path, **changes):
  data = contents(path)
  data.update(changes)
  with open(path, "wb") as f:
    np.savez(f, **data)


def refused(path, match):
  with pytest.raises(PlanFileError, match=match) as info:
    load_plan(path)
  message = str(info.value)
  assert "\n" not in message and str(path) in message
  return message


def test_saved_plan_loads_back_identically(plan, saved):
  loaded = load_plan(saved)
  assert loaded.equals(plan)
  assert loaded.planner == plan.planner and loaded.seed == 3
  assert loaded.task == DEFAULT_TASK


def test_a_saved_plan_is_readable_as_any_new_file_is(saved, tmp_path):
  other = tmp_path / "other"
  other.write_text("")
  assert saved.stat().st_mode & 0o777 == other.stat().st_mode & 0o777  # the umask's mode, not mkstemp's 0600
  assert not list(tmp_path.glob(".*tmp"))  # no temporary file left beside it


def test_an_npy_array_a_json_file_or_a_folder_is_refused(tmp_path):
  array = tmp_path / "states.npy"
  np.save(array, np.zeros((4, 12)))
  refused(array, "not a plan file \\(not an .npz archive\\)")
  # np.load reads a file that is neither zip nor .npy as a pickle: its refusal spoke of pickled data.
  record = tmp_path / "reproduce.json"
  record.write_text('{"scale": "quick"}')
  assert "pickle" not in refused(record, "not an .npz archive")
  refused(tmp_path, "is a directory")


def test_truncated_file_is_refused(saved):
  data = saved.read_bytes()
  saved.write_bytes(data[: len(data) // 2])
  refused(saved, "not a readable plan file")


def test_garbled_file_is_refused(saved):
  saved.write_bytes(np.random.default_rng(0).bytes(4096))
  refused(saved, "not an .npz archive")


def test_a_zip_entry_of_an_unknown_version_is_refused(saved):
  # zipfile raises NotImplementedError (not BadZipFile) for a "version needed to extract" it does not know;
  # the fuzz test found it.
  data = bytearray(saved.read_bytes())
  entry = data.find(b"PK\x01\x02")
  data[entry + 6:entry + 8] = (109).to_bytes(2, "little")  # version 10.9
  saved.write_bytes(bytes(data))
  refused(saved, "not a readable plan file")


def test_nan_states_are_refused(saved):
  box = contents(saved)["box"].copy()
  box[5, 1] = np.nan
  rewrite(saved, box=box)
  refused(saved, "non-finite")


def test_wrong_schema_is_refused(saved):
  header = json.loads(str(contents(saved)["header"]))
  header["schema_version"] = 99
  rewrite(saved, header=np.array(json.dumps(header)))
  refused(saved, "schema version 99")


@pytest.mark.parametrize("change, match", [
    ({"header": np.array("{not json")}, "not valid JSON"),
    ({"box": np.zeros((3, 3))}, "shape"),
    ({"mode": np.zeros(1)}, "shape|strings"),
    ({"relocation": None}, "must be boolean|shape"),
])
def test_malformed_contents_are_refused(saved, change, match):
  data = contents(saved)
  n = len(data["t"])
  if "mode" in change:
    change = {"mode": np.zeros(n)}
  if "relocation" in change:
    change = {"relocation": np.zeros(n, dtype=int)}
  rewrite(saved, **change)
  refused(saved, match)


def test_missing_array_is_refused(saved):
  data = contents(saved)
  del data["finger"]
  with open(saved, "wb") as f:
    np.savez(f, **data)
  refused(saved, "missing finger")


def test_cli_check_accepts_a_good_file_and_refuses_a_broken_one(saved, capsys):
  assert main(["plan", "--check", str(saved)]) == 0
  assert "ok" in capsys.readouterr().out
  saved.write_bytes(b"garbage")
  assert main(["plan", "--check", str(saved)]) == 2
  err = capsys.readouterr().err.strip()
  assert len(err.splitlines()) == 1 and "not a plan file" in err
