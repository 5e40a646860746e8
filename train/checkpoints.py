"""A run directory: resolved config, the plan, metrics (JSON lines + TensorBoard), Orbax checkpoints.

  RUN/config.json          the resolved TrainConfig
  RUN/plan.npz             the plan trained against (evaluation reads the task and regions from it)
  RUN/metrics.jsonl        one JSON object per epoch
  RUN/tb/                  TensorBoard events
  RUN/checkpoints/latest/  every `checkpoint_every` epochs and at the end; the last `keep_checkpoints`
  RUN/checkpoints/best/    the best by validation loss, or by final error (TrainConfig.best_metric)
  RUN/init_from.json       only in a run started from another run's parameters: which run and checkpoint
  RUN/versions.json        the package versions it trained with: one entry from epoch 0, and one more from the
                           epoch where a --resume ran on other versions (boxstep_brax/provenance.py)

A checkpoint holds the policy parameters, the optimizer state, the observation normalizer, the non-finite
counter, the epoch and the seed's keys. Orbax writes each checkpoint to a temporary folder and renames it
when complete, so a crash mid-save leaves the previous checkpoints readable.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from boxstep_brax.errors import BoxstepError
from boxstep_brax.paths import write_atomic, write_json_atomic
from boxstep_brax.plan import Plan, load_plan, save_plan
from boxstep_brax.provenance import stack_versions
from train.config import TrainConfig

LATEST, BEST = "latest", "best"
# The parameters a run started from, where they were made for it (the imitation start, train/imitation.py):
# one checkpoint at step 0, its epoch recorded as -1 (before epoch 0).
START = "start"
START_EPOCH = -1
INIT_FROM = "init_from.json"
VERSIONS = "versions.json"
_ABSENT = object()  # a setting one of two configs leaves out


def _manager(path: Path, keep: int, best_metric: str | None = None) -> ocp.CheckpointManager:
  options = ocp.CheckpointManagerOptions(
      max_to_keep=keep, create=True, enable_async_checkpointing=False,
      best_fn=(lambda m: m[best_metric]) if best_metric else None, best_mode="min")
  return ocp.CheckpointManager(path.absolute(), options=options)


def _tree(state, epoch: int) -> dict[str, Any]:
  return {"state": state, "epoch": np.asarray(epoch, dtype=np.int64)}


def quiet_orbax() -> None:
  """Orbax logs a warning through absl at every read-only restore (an evaluation, a warm start's source): the
  command's own lines are the output."""
  import logging
  logging.getLogger("absl").setLevel(logging.ERROR)


def append_jsonl(path: Path, row: dict) -> None:
  """One row onto a JSON-lines log (metrics.jsonl, imitation.jsonl), on disk when this returns."""
  with path.open("a") as f:
    f.write(json.dumps(row) + "\n")


def read_metrics(run_dir: str | os.PathLike) -> list[dict]:
  """The rows of a run's metrics.jsonl (none if it has none yet); see `read_jsonl`."""
  return read_jsonl(Path(run_dir) / "metrics.jsonl")


def read_jsonl(path: str | os.PathLike) -> list[dict]:
  """The rows of a JSON-lines log (none if there is no file yet). A last line cut short by a kill mid-write
  is dropped; a broken line before it is an error."""
  path = Path(path)
  if not path.is_file():
    return []
  rows = []
  lines = [line for line in path.read_text().splitlines() if line.strip()]
  for i, line in enumerate(lines):
    try:
      rows.append(json.loads(line))
    except json.JSONDecodeError:
      if i == len(lines) - 1:
        break
      raise BoxstepError(f"{path}: line {i + 1} is not valid JSON") from None
  return rows


def check_run_target(path: str | os.PathLike, config: TrainConfig, plan: Plan, resume: bool) -> None:
  """Refuses, writing nothing, what `RunDirectory(path, config, plan, resume)` would refuse: a run to resume
  that is not there or was started with other settings or another plan, a new run where one already is. A
  command calls it before it prints or compiles anything."""
  path = Path(path)
  if resume:
    if not (path / "config.json").is_file():
      raise BoxstepError(f"{path}: nothing to resume (no run there)")
    saved = TrainConfig.saved(json.loads((path / "config.json").read_text()))
    before, now = saved.resume_settings(), config.resume_settings()
    changed = sorted(k for k in before.keys() | now.keys() if before.get(k, _ABSENT) != now.get(k, _ABSENT))
    if changed:
      raise BoxstepError(f"{path}: --resume with a different config ({', '.join(changed)})")
    if not load_plan(path / "plan.npz").equals(plan):
      raise BoxstepError(f"{path}: --resume with a different plan than the run was started with")
  elif path.exists() and any(path.iterdir()):
    raise BoxstepError(f"{path}: already exists; pass --resume to continue it, or choose another --out")


class RunDirectory:
  def __init__(self, path: str | os.PathLike, config: TrainConfig, plan: Plan, resume: bool = False,
               init_from: dict | None = None):
    self.path = Path(path)
    self.config = config
    check_run_target(self.path, config, plan, resume)
    if resume:
      # epochs may grow on resume; record the config now in force (atomically: a kill here must leave a run
      # that the next --resume can still read).
      write_atomic(self.path / "config.json", config.to_json())
    else:
      try:
        self.path.mkdir(parents=True, exist_ok=True)
      except OSError as e:
        raise BoxstepError(f"{self.path}: cannot create the run directory ({e.strerror})") from None
      write_atomic(self.path / "config.json", config.to_json())
      save_plan(plan, self.path / "plan.npz")
      if init_from is not None:
        write_atomic(self.path / INIT_FROM, json.dumps(init_from, indent=2, sort_keys=True))
    ckpt = self.path / "checkpoints"
    self.latest = _manager(ckpt / LATEST, config.keep_checkpoints)
    self.best = _manager(ckpt / BEST, 1, best_metric=config.best_metric)
    self._writer = None
    self._record_versions()

  def _record_versions(self) -> None:
    """Adds this process's versions to versions.json if they differ from the last entry's (a resume on
    another install), from the epoch after the latest checkpoint, where training goes on."""
    log, now = run_versions(self.path) or [], stack_versions()
    if log and log[-1]["versions"] == now:
      return
    step = self.latest.latest_step()
    log.append({"from_epoch": 0 if step is None else int(step) + 1, "versions": now})
    write_json_atomic(self.path / VERSIONS, log)

  @property
  def init_from(self) -> dict | None:
    """Where a run started from another run's parameters took them (None for a run from scratch)."""
    path = self.path / INIT_FROM
    return json.loads(path.read_text()) if path.is_file() else None

  # -- checkpoints ----------------------------------------------------------------------------------

  # A step that is already saved is kept as it is: a resumed run replays the epochs after its checkpoint
  # deterministically, so a step saved before the interruption holds the same state.
  def save_latest(self, epoch: int, state) -> None:
    if epoch not in self.latest.all_steps():
      self.latest.save(epoch, args=ocp.args.StandardSave(_tree(state, epoch)), force=True)

  def save_best(self, epoch: int, state, value: float) -> None:
    """Saves `state` as the best, whose `config.best_metric` is `value`."""
    if epoch not in self.best.all_steps():
      self.best.save(epoch, args=ocp.args.StandardSave(_tree(state, epoch)),
                     metrics={self.config.best_metric: float(value)}, force=True)

  def save_start(self, state, value: float) -> None:
    """Saves `state` as the parameters the run starts from (made before epoch 0), whose `config.best_metric`
    is `value`: the run's best until an epoch beats it (`find_checkpoint`)."""
    manager = self._start_manager()
    if 0 not in manager.all_steps():
      manager.save(0, args=ocp.args.StandardSave(_tree(state, START_EPOCH)),
                   metrics={self.config.best_metric: float(value)}, force=True)
    manager.close()

  def _start_manager(self) -> ocp.CheckpointManager:
    return _manager(self.path / "checkpoints" / START, 1, best_metric=self.config.best_metric)

  def best_value(self) -> float:
    """The best checkpoint's `config.best_metric` (inf while there is none), as saved with it; a start
    checkpoint counts (an epoch is saved as the best only if it beats the start)."""
    values = []
    step = self.best.best_step()
    if step is not None:
      values.append(float(self.best.metrics(step)[self.config.best_metric]))
    if (self.path / "checkpoints" / START).is_dir():
      manager = self._start_manager()
      if 0 in manager.all_steps():
        values.append(float(manager.metrics(0)[self.config.best_metric]))
      manager.close()
    return min(values, default=float("inf"))

  def restore_latest(self, template):
    """(state, epoch) of the latest checkpoint, or (template, -1) if the run died before its first one;
    the metrics log is cut back to that epoch. A step folder that a kill cut short (no Orbax metadata, see
    `checkpoint_steps`) is no checkpoint: it is removed, so that the replayed epoch saves there again."""
    finished = set(checkpoint_steps(self.path)[LATEST])
    unfinished = [s for s in self.latest.all_steps() if s not in finished]
    for s in unfinished:
      shutil.rmtree(self.path / "checkpoints" / LATEST / str(s))
    if unfinished:
      self.latest.reload()
    step = max(finished, default=None)
    if step is None:
      state, epoch = template, -1
    else:
      state, epoch = restore(self.latest, step, template)
    self._truncate_metrics(epoch)
    return state, epoch

  # -- metrics --------------------------------------------------------------------------------------

  def log(self, row: dict) -> None:
    append_jsonl(self.path / "metrics.jsonl", row)
    self._log_tb(row)

  def read_metrics(self) -> list[dict]:
    return read_metrics(self.path)

  def _truncate_metrics(self, epoch: int) -> None:
    rows = [r for r in self.read_metrics() if r["epoch"] <= epoch]
    write_atomic(self.path / "metrics.jsonl", "".join(json.dumps(r) + "\n" for r in rows))
    shutil.rmtree(self.path / "tb", ignore_errors=True)  # rewritten from the kept rows
    for r in rows:
      self._log_tb(r)

  def _log_tb(self, row: dict) -> None:
    if self._writer is None:
      from tensorboardX import SummaryWriter
      self._writer = SummaryWriter(str(self.path / "tb"))
    for k, v in row.items():
      if k != "epoch" and isinstance(v, (int, float)) and not isinstance(v, bool):
        self._writer.add_scalar(k, v, row["epoch"])

  def close(self) -> None:
    self.latest.wait_until_finished()
    self.best.wait_until_finished()
    if self._writer is not None:
      self._writer.close()
      self._writer = None


def restore(manager: ocp.CheckpointManager, step: int, template):
  abstract = jax.tree_util.tree_map(ocp.utils.to_shape_dtype_struct, _tree(template, 0))
  tree = manager.restore(step, args=ocp.args.StandardRestore(abstract))
  return tree["state"], int(tree["epoch"])


def run_versions(run_dir: str | os.PathLike) -> list[dict] | None:
  """The entries of a run's versions.json (`RunDirectory`), None for a run from before it was written."""
  path = Path(run_dir) / VERSIONS
  if not path.is_file():
    return None
  try:
    return json.loads(path.read_text())
  except json.JSONDecodeError:
    raise BoxstepError(f"{path}: not valid JSON") from None


def versions_at(run_dir: str | os.PathLike, epoch: int | None = None) -> dict | None:
  """The package versions a run trained `epoch` with (the start checkpoint's, -1, as epoch 0's; None: its last
  epochs'), from versions.json; None for a run from before it was written."""
  log = run_versions(run_dir) or []
  if epoch is not None:
    log = [e for e in log if e["from_epoch"] <= max(int(epoch), 0)]
  return log[-1]["versions"] if log else None


def checkpoint_steps(run_dir: str | os.PathLike) -> dict[str, list[int]]:
  """The saved steps under latest/, best/ and start/ (epochs; start/ holds step 0 only): the step folders Orbax
  finished (it writes _CHECKPOINT_METADATA last; a process killed mid-save can leave a step folder without
  it, which is no checkpoint)."""
  out = {}
  for kind in (LATEST, BEST, START):
    d = Path(run_dir) / "checkpoints" / kind
    out[kind] = sorted(int(p.name) for p in d.iterdir() if p.is_dir() and p.name.isdigit()
                       and (p / "_CHECKPOINT_METADATA").is_file()) if d.is_dir() else []
  return out


def check_checkpoint_name(which: str | int, flag: str = "--checkpoint") -> None:
  """Refuses a checkpoint name that is none of best, latest, start or an epoch number, naming the flag it came
  from (eval's --checkpoint, train's --init-checkpoint)."""
  if which in (BEST, LATEST, START):
    return
  try:
    int(which)
  except ValueError:
    raise BoxstepError(f"{flag} {which!r}: expected best, latest, start or an epoch number") from None


def find_checkpoint(run_dir: str | os.PathLike, which: str | int = BEST) -> tuple[str, int]:
  """(kind, step) of a run's checkpoint `which` ('best', 'latest', 'start' or an epoch number), without reading
  it; one clear error for a folder that is not a run, a run without checkpoints, or an epoch not saved."""
  run_dir = Path(run_dir)
  if not (run_dir / "config.json").is_file():
    raise BoxstepError(f"{run_dir}: not a run directory (no config.json)")
  steps = checkpoint_steps(run_dir)
  if which == BEST:
    kind, step = BEST, (steps[BEST][-1] if steps[BEST] else None)
    if step is None and steps[START]:  # no epoch beat the start (a saved best always beats it)
      kind, step = START, 0
    if step is None:  # a run too short to validate: fall back to its latest
      kind, step = LATEST, (steps[LATEST][-1] if steps[LATEST] else None)
  elif which == LATEST:
    kind, step = LATEST, (steps[LATEST][-1] if steps[LATEST] else None)
  elif which == START:
    if not steps[START]:
      raise BoxstepError(f"{run_dir}: no start checkpoint (only a run with imitation_iterations > 0 saves one)")
    kind, step = START, 0
  else:
    check_checkpoint_name(which)
    step = int(which)
    kind = LATEST if step in steps[LATEST] else BEST if step in steps[BEST] else None
    if kind is None:
      saved = sorted(set(steps[LATEST] + steps[BEST]))
      raise BoxstepError(f"{run_dir}: no checkpoint at epoch {step} (saved: {saved})")
  if step is None:
    raise BoxstepError(f"{run_dir}: the run has no checkpoints yet")
  return kind, step


def load_policy(run_dir: str | os.PathLike, which: str | int = "best"):
  """(policy params, normalizer or None, TrainConfig, Plan, epoch) of a run's checkpoint.

  `which`: 'best', 'latest', or an epoch number. Only the saved config, the plan and the network
  definition are needed; the trainer is not built.
  """
  from train import networks

  run_dir = Path(run_dir)
  kind, step = find_checkpoint(run_dir, which)
  try:
    config = TrainConfig.saved(json.loads((run_dir / "config.json").read_text()))
  except json.JSONDecodeError as e:
    raise BoxstepError(f"{run_dir}/config.json: not valid JSON ({e})") from None
  plan = load_plan(run_dir / "plan.npz")
  manager = ocp.CheckpointManager((run_dir / "checkpoints" / kind).absolute(),
                                  options=ocp.CheckpointManagerOptions(read_only=True))
  try:
    tree = manager.restore(step, args=ocp.args.StandardRestore())
  except Exception as e:  # orbax raises many kinds for unreadable checkpoints
    raise BoxstepError(f"{run_dir}: checkpoint {kind}/{step} cannot be read ({type(e).__name__})") from None
  params = jax.tree_util.tree_map(np.asarray, tree["state"]["params"])
  template = networks.init_policy_params(jax.random.PRNGKey(0), hidden_sizes=config.hidden_sizes)
  if jax.tree_util.tree_structure(params) != jax.tree_util.tree_structure(template) or any(
      a.shape != b.shape for a, b in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(template))):
    raise BoxstepError(f"{run_dir}: checkpoint {kind}/{step} holds another network than its config's policy "
                       f"(hidden sizes {list(config.hidden_sizes)})")
  normalizer = None
  if config.normalize_observations:
    try:
      normalizer = _restored_normalizer(tree["state"]["normalizer"])
    except (KeyError, TypeError, ValueError):
      raise BoxstepError(f"{run_dir}: checkpoint {kind}/{step} holds no observation normalizer that Brax's "
                         "running statistics can take, though its config normalizes observations") from None
  return params, normalizer, config, plan, int(tree["epoch"])


def _restored_normalizer(saved: dict):
  """Brax's observation normalizer from its restored dict: onto Brax's own initial state, so that its
  structure (a count held as a two-part UInt64, std_eps) is Brax's whatever its version, and only the values
  are the checkpoint's."""
  import flax.serialization
  from brax.training.acme import running_statistics, specs

  from boxstep_brax.env import STATE_SIZE
  template = running_statistics.init_state(specs.Array((STATE_SIZE,), np.dtype(saved["mean"].dtype)))
  return flax.serialization.from_state_dict(template, jax.tree_util.tree_map(np.asarray, saved))


def initial_parameters(run_dir: str | os.PathLike, which: str | int = BEST):
  """(policy params, normalizer or None, record) of another run's checkpoint, for a new run to start from.
  The record (run, checkpoint kind, epoch) goes to the new run's init_from.json; its epoch names the
  checkpoint exactly, so a resume before the new run's first checkpoint starts from the same parameters."""
  params, normalizer, config, _, epoch = load_policy(run_dir, which)
  record = {"run": str(Path(run_dir).resolve()), "checkpoint": str(which), "epoch": epoch,
            "normalize_observations": config.normalize_observations}
  return params, normalizer, record
