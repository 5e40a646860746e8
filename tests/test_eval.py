"""`boxstep eval`: a checkpoint of a tiny CPU run, its JSON against a direct rollout, and bad input.

The run is trained once per module with the `test` scale's settings (one Newton iteration, |B| = N = 4), in a
process of its own, so the trainer's compile is shared with the reproduce test when both run in one session.
"""

import json
import shutil

import jax
import jax.numpy as jp
import numpy as np
import pytest

from boxstep.cli import main
from boxstep_brax.env import BoxStepEnv
from boxstep_brax.sampler import sample_states, sampling_regions
from eval.rollout import end_places, final_metrics, finger_places, settling_metrics
from eval.scales import SCALES

from cli_output import one_line_error
from processes import boxstep_in_a_new_process, set_args

EPISODES, HORIZON = SCALES["test"]["eval"]["episodes"], SCALES["test"]["eval"]["horizon"]


@pytest.fixture(scope="module")
def plan():
  from planners.cmgmp import default_plan
  return default_plan().plan


@pytest.fixture(scope="module")
def run_dir(plan, tmp_path_factory):
  # `boxstep train` in a process of its own, so that it finds `boxstep reproduce --scale test`'s guided trainer
  # in the compilation cache (tests/processes.py says why).
  from boxstep_brax import save_plan
  work = tmp_path_factory.mktemp("eval")
  plan_file = save_plan(plan, work / "plan.npz")
  boxstep_in_a_new_process("train", "--mode", "guided", "--plan", str(plan_file), "--out", str(work / "run"),
                           "--no-progress", *set_args(dict(SCALES["test"]["train"], epochs=3, seed=0)))
  return work / "run"


def direct_final_errors(run_dir, which, episodes, horizon, seed=0, plan=None):
  """The same evaluation written out by hand: a Python loop of jitted env steps (on `plan`'s task and regions
  if given, else the run's own)."""
  from train.checkpoints import load_policy
  from train.networks import make_policy
  params, normalizer, config, own_plan, _ = load_policy(run_dir, which)
  plan = own_plan if plan is None else plan
  with jax.enable_x64(config.float64):
    env = BoxStepEnv(plan.task, solver_iterations=config.solver_iterations, float64=config.float64)
    x0 = sample_states(jax.random.PRNGKey(seed), sampling_regions(plan), plan.task, "G1", episodes)
    policy = make_policy(params, normalizer)
    step = jax.jit(jax.vmap(lambda s: env.step(s, policy(s.obs))))
    state = jax.jit(jax.vmap(env.reset_to))(x0)
    for _ in range(horizon):
      state = step(state)
    final = np.asarray(state.obs)
  return np.linalg.norm(final[:, :2] - np.asarray(plan.task.goal_pose[:2]), axis=1), final


def test_eval_writes_every_field_and_matches_a_direct_rollout(run_dir, plan, tmp_path, capsys):
  out = tmp_path / "eval.json"
  rc = main(["eval", "--run", str(run_dir), "--checkpoint", "latest", "--episodes", str(EPISODES),
             "--horizon", str(HORIZON), "--json", str(out)])
  assert rc == 0
  printed = capsys.readouterr().out
  assert "final box position error" in printed and "success rate" in printed and str(out) in printed
  r = json.loads(out.read_text())
  for key in ("run", "checkpoint", "checkpoint_epoch", "mode", "hardware", "episodes", "horizon_steps",
              "horizon_s", "seed", "position_error_mean", "position_error_std", "position_error_median",
              "position_error", "success_rate", "success_threshold", "final_theta", "final_theta_off_resting",
              "final_box_pose", "initial_states"):
    assert key in r, key
  assert r["episodes"] == EPISODES == len(r["position_error"]) == len(r["final_theta"])
  assert r["checkpoint_epoch"] == 2 and r["mode"] == "guided"
  # Trained and evaluated in this venv: the same versions, no warning.
  from boxstep_brax.provenance import stack_versions
  assert r["versions"] == stack_versions() == r["trained_with_versions"]
  assert r["versions"]["mujoco-mjx"] and r["physics_version_changes"] == [] and "other versions" not in printed
  errors, final = direct_final_errors(run_dir, "latest", EPISODES, HORIZON)
  np.testing.assert_allclose(r["position_error"], errors, rtol=1e-9, atol=1e-9)
  np.testing.assert_allclose(r["final_box_pose"], final[:, :3], rtol=1e-9, atol=1e-9)
  assert r["position_error_mean"] == pytest.approx(errors.mean(), abs=1e-9)
  assert r["position_error_std"] == pytest.approx(errors.std(), abs=1e-9)
  assert r["position_error_median"] == pytest.approx(np.median(errors), abs=1e-9)
  assert r["success_rate"] == pytest.approx(np.mean(errors < 0.05))
  np.testing.assert_allclose(r["final_theta"], final[:, 2], atol=1e-9)
  # A few steps from G1: every box is still on the floor, and the report says so.
  assert r["end_place"] == ["floor"] * EPISODES and r["end_place_counts"]["floor"] == EPISODES
  assert f"boxes ended: {EPISODES} on the floor" in printed
  assert r["finger_place"] == finger_places(final, plan.task) and sum(r["finger_place_counts"].values()) == EPISODES
  assert "fingers ended: " in printed
  # Shorter than the settle window: the travel is over the whole episode, from its initial state.
  assert HORIZON < round(1.0 / plan.task.control_dt) and r["settle_window_s"] == pytest.approx(HORIZON * plan.task.control_dt)
  travel = np.linalg.norm(final[:, :2] - np.asarray(r["initial_states"])[:, :2], axis=1)
  np.testing.assert_allclose(r["box_travel_in_window"], travel, atol=1e-9)
  assert r["moving_at_end"] == int(np.sum(travel >= 0.01)) and r["success_at_rest_rate"] == 0.0
  assert f"boxes still moving at the end (more than 1 cm in the last {r['settle_window_s']:g} s): " in printed


def test_a_box_pushed_through_the_goal_is_a_success_but_not_at_rest(task):
  steps = round(1.0 / task.control_dt) + 10
  goal = np.asarray(task.goal_pose[:2])
  states = np.zeros((3, steps + 1, 12))
  states[:, :, :2] = goal
  states[1, :, 0] = goal[0] + np.linspace(-0.3, 0.0, steps + 1)  # reaches the goal at 0.3 m/s on the last step
  states[2, -1, 0] = np.nan
  m = settling_metrics(states, task)
  assert m["settle_window_s"] == pytest.approx(1.0)
  np.testing.assert_allclose(m["box_travel_in_window"][:2], [0.0, 0.3 * 50 / steps], atol=1e-12)
  assert m["moving_at_end"] == 2  # the pushed box and the non-finite one
  assert m["success_at_rest_rate"] == pytest.approx(1 / 3)
  assert final_metrics(states[:, -1], task)["success_rate"] == pytest.approx(2 / 3)  # what the horizon alone says


def test_end_places_in_the_order_of_the_task(task):
  half, up = task.box_half, task.step_height + task.box_half
  gx, gz = task.goal_pose[:2]
  rows = [(0.3, half), (task.step_x - 0.05, 0.3),  # on the floor; leaning on the riser, not up on the step
          (task.step_x + 0.05, up), (gx - 0.2, up),  # up on the step, short of the goal
          (gx + 0.03, gz), (gx + 0.5, up), (task.step_end + 0.5, half)]  # at the goal; past it, on and off
  states = np.zeros((len(rows), 12))
  states[:, :2] = rows
  assert end_places(states, task) == ["floor", "floor", "short", "short", "goal", "past", "past"]


def test_finger_places_relative_to_the_box(task):
  half, r = task.box_half, task.finger_radius
  box = (1.5, task.step_height + half)
  fingers = [(-half - r, 0.0), (-half - r - 0.05, -0.1),  # against the rear face, and just off it
             (0.1, half + r), (-half, half + r + 0.05),  # on the top face, and over its rear edge
             (half + r, 0.0), (-half - r, half + 0.5), (-1.5, 0.0)]  # ahead; high above; far behind
  states = np.zeros((len(fingers), 12))
  states[:, :2] = box
  states[:, 3:5] = np.asarray(box) + np.asarray(fingers)
  assert finger_places(states, task) == ["behind", "behind", "on_top", "on_top", "elsewhere", "elsewhere",
                                         "elsewhere"]


def test_eval_from_g2_starts_on_the_step_and_says_so(run_dir, plan, tmp_path, capsys):
  out = tmp_path / "eval_g2.json"
  assert main(["eval", "--run", str(run_dir), "--checkpoint", "latest", "--episodes", str(EPISODES),
               "--horizon", str(HORIZON), "--region", "g2", "--json", str(out)]) == 0  # any case
  assert f"{EPISODES} episodes from G2" in capsys.readouterr().out
  r = json.loads(out.read_text())
  assert r["region"] == "G2"
  lo, hi = sampling_regions(plan).interval("G2")
  starts = np.asarray(r["initial_states"])[:, 0]
  assert np.all((starts >= lo - 1e-9) & (starts <= hi + 1e-9)) and np.all(starts > plan.task.step_x)
  assert main(["eval", "--run", str(run_dir), "--region", "g3"]) == 2
  one_line_error(capsys, "--region", "'g3'")  # as the user wrote it


def test_eval_on_another_plans_task_simulates_that_task_and_says_so(run_dir, plan, tmp_path, capsys):
  import dataclasses
  from boxstep_brax.plan import save_plan
  # A weaker gravity: the G1 states (the same plan arrays, so the same regions) start up to a gap above the
  # floor, so every episode's fall differs from the run's own task.
  other = dataclasses.replace(plan, task=dataclasses.replace(plan.task, gravity=6.0))
  other_file = save_plan(other, tmp_path / "other.npz")
  out = tmp_path / "eval_other.json"
  assert main(["eval", "--run", str(run_dir), "--checkpoint", "latest", "--episodes", str(EPISODES),
               "--horizon", str(HORIZON), "--plan", str(other_file), "--json", str(out)]) == 0
  assert f"on the task of {other_file}, not the run's: gravity 9.81 -> 6.0" in capsys.readouterr().out
  r = json.loads(out.read_text())
  assert r["plan"] == str(other_file) and r["task_changes"] == {"gravity": [9.81, 6.0]}
  errors, final = direct_final_errors(run_dir, "latest", EPISODES, HORIZON, plan=other)
  np.testing.assert_allclose(r["final_box_pose"], final[:, :3], rtol=1e-9, atol=1e-9)
  np.testing.assert_allclose(r["position_error"], errors, rtol=1e-9, atol=1e-9)
  _, own_final = direct_final_errors(run_dir, "latest", EPISODES, HORIZON)
  assert np.abs(final[:, 1] - own_final[:, 1]).max() > 1e-4
  assert main(["eval", "--run", str(run_dir), "--plan", str(tmp_path / "nope.npz")]) == 2
  one_line_error(capsys, "--plan", "nope.npz")
  (tmp_path / "bad.npz").write_text("not a plan")
  assert main(["eval", "--run", str(run_dir), "--plan", str(tmp_path / "bad.npz"), "--json", str(out),
               "--force"]) == 2
  one_line_error(capsys, "bad.npz")
  assert json.loads(out.read_text())["plan"] == str(other_file)  # the refused call left the JSON alone, --force or not


def test_eval_refuses_a_missing_run(tmp_path, capsys):
  assert main(["eval", "--run", str(tmp_path / "nope")]) == 2
  one_line_error(capsys, "nope")


def test_eval_refuses_zero_episodes(run_dir, capsys):
  assert main(["eval", "--run", str(run_dir), "--episodes", "0"]) == 2
  one_line_error(capsys, "--episodes")


def test_eval_refuses_an_unwritable_json(run_dir, tmp_path, capsys):
  assert main(["eval", "--run", str(run_dir), "--json", str(tmp_path / "no" / "such" / "dir.json")]) == 2
  one_line_error(capsys, "--json")
  assert main(["eval", "--run", str(run_dir), "--json", str(tmp_path)]) == 2
  one_line_error(capsys, "--json", "directory")


def test_eval_refuses_to_overwrite_a_json_unless_forced(run_dir, tmp_path, capsys):
  from eval.cli import check_json_target
  earlier = tmp_path / "earlier.json"  # another evaluation, or a file of the run's own such as its config.json
  earlier.write_text('{"kept": true}\n')
  assert main(["eval", "--run", str(run_dir), "--json", str(earlier)]) == 2
  one_line_error(capsys, "--json", "already exists", "--force")
  assert earlier.read_text() == '{"kept": true}\n'
  assert check_json_target(earlier, force=True) == earlier  # --force lets the rollout go on and write it


def test_eval_refuses_no_checkpoints_a_missing_epoch_and_a_bad_name_before_it_prints(run_dir, tmp_path, capsys):
  empty = tmp_path / "empty_run"
  empty.mkdir()
  for name in ("config.json", "plan.npz"):
    shutil.copy(run_dir / name, empty / name)
  for run, which, words in ((empty, "best", ("no checkpoints",)), (run_dir, "999", ("999", "saved")),
                            (run_dir, "last", ("--checkpoint", "'last'"))):
    assert main(["eval", "--run", str(run), "--checkpoint", which]) == 2
    one_line_error(capsys, *words, printed_nothing=True)


def test_eval_says_when_the_checkpoint_trained_on_another_simulator(run_dir, tmp_path, capsys):
  """A run whose versions.json names another mujoco-mjx from the checkpoint's epoch on: the report says so."""
  from boxstep_brax.provenance import stack_versions
  copy = tmp_path / "old_stack"
  shutil.copytree(run_dir, copy)
  log = json.loads((copy / "versions.json").read_text())
  assert [e["from_epoch"] for e in log] == [0]
  later = dict(log[0]["versions"], **{"mujoco-mjx": "0.0.1"})
  (copy / "versions.json").write_text(json.dumps(log + [{"from_epoch": 2, "versions": later}]))
  out = tmp_path / "eval.json"
  assert main(["eval", "--run", str(copy), "--checkpoint", "latest", "--episodes", str(EPISODES),
               "--horizon", str(HORIZON), "--json", str(out)]) == 0
  change = f"mujoco-mjx 0.0.1 -> {stack_versions()['mujoco-mjx']}"
  assert f"trained on other versions than this evaluation's ({change})" in capsys.readouterr().out
  r = json.loads(out.read_text())
  assert r["physics_version_changes"] == [change] and r["trained_with_versions"] == later
  # Epoch 1 precedes the entry of epoch 2: it trained with the first entry's versions.
  from eval.evaluate import run_report
  from train.config import TrainConfig
  config = TrainConfig.validated(json.loads((copy / "config.json").read_text()))
  assert run_report(copy, "1", 1, config, {}, np.zeros((0, 12)))["physics_version_changes"] == []


def test_a_resume_on_other_versions_is_recorded_from_the_epoch_it_trains(plan, tmp_path):
  from boxstep_brax.provenance import stack_versions
  from train.checkpoints import RunDirectory, run_versions
  from train.config import TrainConfig
  config = TrainConfig.create()
  run = RunDirectory(tmp_path / "r", config, plan)
  run.save_latest(4, {"x": np.zeros(2)})
  run.close()
  assert run_versions(tmp_path / "r") == [{"from_epoch": 0, "versions": stack_versions()}]
  RunDirectory(tmp_path / "r", config, plan, resume=True).close()  # the same install: nothing added
  assert len(run_versions(tmp_path / "r")) == 1
  older = dict(stack_versions(), jax="0.4.0")
  (tmp_path / "r" / "versions.json").write_text(json.dumps([{"from_epoch": 0, "versions": older}]))
  RunDirectory(tmp_path / "r", config, plan, resume=True).close()
  assert run_versions(tmp_path / "r") == [{"from_epoch": 0, "versions": older},
                                          {"from_epoch": 5, "versions": stack_versions()}]


def test_eval_refuses_a_checkpoint_of_another_network(run_dir, plan, tmp_path, capsys):
  from train.checkpoints import RunDirectory
  from train.config import TrainConfig
  config = TrainConfig.validated(json.loads((run_dir / "config.json").read_text()))
  other = tmp_path / "other_net"
  run = RunDirectory(other, config, plan)
  wide = {"params": {"hidden_0": {"kernel": jp.zeros((12, 64)), "bias": jp.zeros(64)},
                     "output": {"kernel": jp.zeros((64, 3)), "bias": jp.zeros(3)}}}
  run.save_latest(0, {"params": wide})
  run.close()
  assert main(["eval", "--run", str(other), "--checkpoint", "latest"]) == 2
  one_line_error(capsys, "another network")


def test_a_wider_network_is_restored_from_its_config(plan, tmp_path):
  """hidden_sizes (a deviation from Table 2) travels in config.json: the checkpoint alone rebuilds the policy."""
  from train import networks
  from train.checkpoints import RunDirectory, load_policy
  from train.config import TrainConfig
  config = TrainConfig.create(hidden_sizes=[24, 6])
  params = networks.init_policy_params(jax.random.PRNGKey(3), 2.0, config.hidden_sizes)
  assert networks.parameter_count(params) == 12 * 24 + 24 + 24 * 6 + 6 + 6 * 3 + 3
  run = RunDirectory(tmp_path / "wide", config, plan)
  run.save_latest(0, {"params": params})
  run.close()
  restored, _, saved, _, _ = load_policy(tmp_path / "wide", "latest")
  assert saved.hidden_sizes == (24, 6) and networks.hidden_sizes_of(restored) == (24, 6)
  obs = jax.random.normal(jax.random.PRNGKey(4), (5, 12))
  expected = networks.PolicyMLP(hidden_sizes=(24, 6)).apply(params, obs)
  np.testing.assert_allclose(networks.apply_policy(restored, obs), expected, rtol=1e-6)


def test_a_run_with_normalised_observations_is_restored_with_its_normalizer(plan, tmp_path):
  """normalize_observations (off by default) saves Brax's running statistics beside the parameters; the
  restored policy applies them under jit, as `boxstep eval`'s rollout does, and acts as the saved one."""
  from brax.training.acme import running_statistics, specs

  from boxstep_brax.errors import BoxstepError
  from train import networks
  from train.checkpoints import RunDirectory, load_policy
  from train.config import TrainConfig
  config = TrainConfig.create(normalize_observations=True)
  params = networks.init_policy_params(jax.random.PRNGKey(5))
  seen = 3.0 + 2.0 * jax.random.normal(jax.random.PRNGKey(6), (40, 12))
  normalizer = running_statistics.update(running_statistics.init_state(specs.Array((12,), jp.float32)), seen)
  run = RunDirectory(tmp_path / "normalised", config, plan)
  run.save_latest(0, {"params": params, "normalizer": normalizer})
  run.close()
  restored, restored_normalizer, _, _, _ = load_policy(tmp_path / "normalised", "latest")
  assert int(restored_normalizer.count) == 40
  obs = jax.random.normal(jax.random.PRNGKey(7), (5, 12))
  act = jax.jit(lambda p, n, o: networks.make_policy(p, n)(o))
  np.testing.assert_allclose(act(restored, restored_normalizer, obs), act(params, normalizer, obs), rtol=1e-6)
  # A checkpoint without one (its config edited to normalize afterwards) is refused in one line.
  plain = RunDirectory(tmp_path / "plain", config, plan)
  plain.save_latest(0, {"params": params})
  plain.close()
  with pytest.raises(BoxstepError, match="no observation normalizer"):
    load_policy(tmp_path / "plain", "latest")
