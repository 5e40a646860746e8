"""bench/ppo_baseline.py, the PPO baseline: its JAX compatibility shim and its refusals of bad input (the
training itself is a benchmark, run by hand; see bench/RESULTS.md)."""

import os
import sys

import jax
import jax.numpy as jp
import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), os.pardir, "bench"))
import ppo_baseline  # noqa: E402


@pytest.fixture
def no_device_put_replicated(monkeypatch):
  monkeypatch.delattr(jax, "device_put_replicated", raising=False)
  yield
  monkeypatch.delattr(jax, "device_put_replicated", raising=False)


def test_the_shim_replicates_a_tree_over_the_devices_as_jax_did(no_device_put_replicated):
  assert ppo_baseline.install_device_put_replicated()
  assert not ppo_baseline.install_device_put_replicated()  # present now: left as it is
  devices = jax.local_devices()
  tree = {"w": jp.arange(6.0).reshape(2, 3), "step": jp.asarray(7)}
  out = jax.device_put_replicated(tree, devices)
  assert out["w"].shape == (len(devices), 2, 3) and out["step"].shape == (len(devices),)
  for copy in out["w"]:
    np.testing.assert_array_equal(np.asarray(copy), np.asarray(tree["w"]))
  assert set(out["w"].sharding.device_set) == set(devices)


@pytest.mark.parametrize("args, words", [
    (["--num-envs", "0"], "--num-envs must be > 0"),
    (["--budget-s", "-1"], "--budget-s must be > 0"),
    (["--plan", "/nonexistent/plan.npz"], "plan.npz"),
])
def test_bad_input_is_one_line_and_exit_2(args, words, capsys, tmp_path):
  argv = ["--plan", str(tmp_path / "plan.npz"), *args] if "--plan" not in args else args
  assert ppo_baseline.main(argv) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and words in err[0], err


def test_an_existing_record_is_not_overwritten(capsys, tmp_path):
  record = tmp_path / "ppo.json"
  record.write_text("kept")
  assert ppo_baseline.main(["--plan", str(tmp_path / "plan.npz"), "--json", str(record)]) == 2
  assert record.read_text() == "kept" and "not overwritten" in capsys.readouterr().err
