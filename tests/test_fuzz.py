"""Fuzzing the two parsers of user files: the plan loader and the training config."""

import io
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from boxstep_brax import BoxstepError, PlanFileError, load_plan, save_plan
from train.config import TrainConfig

from plans import step_plan

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def plan_bytes(tmp_path_factory):
  path = save_plan(step_plan(), tmp_path_factory.mktemp("fuzz") / "plan.npz")
  return path.read_bytes()


@FUZZ
@given(data=st.data())
def test_plan_loader_refuses_damaged_files_with_one_error(plan_bytes, tmp_path, data):
  raw = bytearray(plan_bytes)
  how = data.draw(st.sampled_from(["truncate", "flip", "garbage"]))
  if how == "truncate":
    raw = raw[: data.draw(st.integers(0, len(raw) - 1))]
  elif how == "flip":
    for i in data.draw(st.lists(st.integers(0, len(raw) - 1), min_size=1, max_size=8)):
      raw[i] ^= data.draw(st.integers(1, 255))
  else:
    raw = bytearray(data.draw(st.binary(max_size=2000)))
  path = tmp_path / "damaged.npz"
  path.write_bytes(bytes(raw))
  try:
    plan = load_plan(path)
  except PlanFileError as e:
    assert "\n" not in str(e) and str(path) in str(e)
    return
  # A flip that survives (e.g. inside a float) must still give a valid, finite plan.
  assert np.all(np.isfinite(plan.box)) and len(plan) >= 2


def _rewrite(plan_bytes, tmp_path, **replace):
  """The plan file with some arrays replaced."""
  with np.load(io.BytesIO(plan_bytes), allow_pickle=False) as z:
    arrays = {k: z[k] for k in z.files}
  arrays.update(replace)
  path = tmp_path / "edited.npz"
  with zipfile.ZipFile(path, "w"):
    pass
  np.savez(path, **arrays)
  return path


@FUZZ
@given(value=st.sampled_from([np.nan, np.inf, -np.inf]), row=st.integers(0, 50), col=st.integers(0, 2))
def test_plan_loader_refuses_non_finite_values(plan_bytes, tmp_path, value, row, col):
  with np.load(io.BytesIO(plan_bytes), allow_pickle=False) as z:
    box = z["box"].copy()
  box[row % len(box), col] = value
  with pytest.raises(PlanFileError, match="non-finite"):
    load_plan(_rewrite(plan_bytes, tmp_path, box=box))


@FUZZ
@given(n=st.integers(0, 5))
def test_plan_loader_refuses_wrong_shapes(plan_bytes, tmp_path, n):
  with pytest.raises(PlanFileError, match="shape|at least 2"):
    load_plan(_rewrite(plan_bytes, tmp_path, finger=np.zeros((n, 2))))


KEYS = list(TrainConfig.model_fields)
VALUES = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                   st.text(max_size=12), st.lists(st.integers(), max_size=3))


@FUZZ
@given(key=st.one_of(st.sampled_from(KEYS), st.text(min_size=1, max_size=12)), value=VALUES)
def test_config_parser_accepts_valid_or_names_the_key(key, value):
  try:
    config = TrainConfig.create(None, [f"{key}={value}"] if "=" not in key else [])
  except BoxstepError as e:
    message = str(e)
    assert "\n" not in message
    assert key in message or repr(key) in message or "key=value" in message
    return
  # Accepted: the value is one the schema allows, and the config round-trips.
  assert TrainConfig.validated(config.model_dump()) == config
