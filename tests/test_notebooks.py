"""The walk-through notebooks (notebooks/*.ipynb) run top to bottom without an error, at tiny size.

Each notebook has one cell tagged `parameters` (papermill's convention) holding every size it uses; the test
replaces that cell's source with tiny values and executes the notebook in a fresh IPython kernel with
nbclient, from the notebooks folder as a user would. The notebooks run in order and share a temporary plan
file and run directory, as they do for a user: 02 trains into the run directory that 03 then evaluates.
Each kernel loads from the test run's persistent compilation cache what another process compiled already
(see conftest.py) and compiles the rest.

Executed copies are written next to the temporary files (printed on failure) for a look at their outputs.

Measured on 2 shared CPU cores at load ~4-5: 7.0 min with an empty compilation cache (02's two trainer
compiles are most of it), when a persistent cache still shared compiles between kernels; without it 03 compiles
its own. The budgets below are hang guards with room for that.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"

# name -> (tiny parameters, wall-clock budget in seconds). Budgets are for 2 shared CPU cores; a notebook
# that needs more is too slow for CI.
TINY = {
    "01_plan": ({"ANIMATION_FRAMES": 4}, 90),
    # The trainer settings of `boxstep reproduce --scale test` (|B| = 4, N = 4, one Newton iteration, its guided
    # transits), with the same plan (CMGMP seed 0): both trainers load reproduce's compiles from the cache. The
    # notebook clears JAX's tracing caches before each mode; without that the unguided trainer, lowered after
    # the guided one's validation functions, lowers another program (tests/processes.py) and compiled its own
    # (~150 s of CI). Measured 2026-12-17: test_reproduce.py and this file in one session wrote reproduce's two
    # epoch entries and no other.
    "02_train": ({"BATCH_SIZE": 4, "HORIZON": 4, "EPOCHS": 3, "VALIDATION_SIZE": 4, "VALIDATION_EVERY": 2,
                  "CHECKPOINT_EVERY": 2, "SOLVER_ITERATIONS": 1, "PLOT_EVERY": 1, "ROLLOUT_STEPS": 20,
                  "GUIDED_TRANSIT_SPEED": 0.5, "GUIDED_EPISODE_TRANSITS": True,
                  # The test scale's imitation column (one iteration of 2 episodes of 10 steps, 5 fit steps, 20-step
                  # validation rollouts) at the guided run's learning rate and validation size, which an epoch
                  # compiles: the imitation run shares the guided run's compiled trainer.
                  "IMITATION_ITERATIONS": 1, "IMITATION_EPISODES": 2, "IMITATION_STEPS": 10, "IMITATION_FIT_STEPS": 5,
                  "IMITATION_VALIDATION_SIZE": 4, "VALIDATION_ROLLOUT_STEPS": 20, "IMITATION_EPOCHS": 3,
                  "IMITATION_LEARNING_RATE": 1e-3}, 900),
    # The evaluation settings of the test scale (2 episodes of 20 steps), as tests/test_eval.py uses them. The
    # reproductions committed under results/ stay out of it: 03 evaluates what 02 trained, or trains its own.
    "03_evaluate": ({"LOOK_IN_RESULTS": False, "FALLBACK_SCALE": "test", "EPISODES": 2, "HORIZON": 20,
                     "SETTLE_STEPS": 10, "VIDEO_EVERY": 2, "VIDEO_SIZE": (320, 180), "VIDEO_FPS": 25}, 600),
}


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
  return tmp_path_factory.mktemp("notebooks")


def shared_paths(workdir: Path) -> dict:
  return {"PLAN_PATH": str(workdir / "plan.npz"), "RUN_DIR": str(workdir / "runs")}


def parameters_cell(nb) -> int:
  tagged = [i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", [])]
  assert len(tagged) == 1, f"expected one cell tagged 'parameters', found {len(tagged)}"
  return tagged[0]


def defined_names(source: str) -> set[str]:
  import ast
  return {t.id for node in ast.parse(source).body if isinstance(node, ast.Assign) for t in node.targets
          if isinstance(t, ast.Name)}


def inject(nb, values: dict) -> None:
  """Sets `values` in the parameters cell, refusing names the notebook does not define there."""
  i = parameters_cell(nb)
  known = defined_names(nb.cells[i].source)
  unknown = sorted(set(values) - known)
  assert not unknown, f"not parameters of this notebook: {unknown} (it has {sorted(known)})"
  # The notebook's own values stay for what is not injected; the injected ones come after and win.
  nb.cells[i].source += "\n# injected by tests/test_notebooks.py\n" + "".join(
      f"{k} = {v!r}\n" for k, v in values.items())


def kernel_env() -> dict:
  env = dict(os.environ)
  env.pop("MPLBACKEND", None)  # conftest's Agg would hide every plot; the kernel uses the inline backend
  env["JAX_ENABLE_X64"] = "1"  # the trainer's float64 default, as the notebooks' setup cell sets it
  env["PYDEVD_DISABLE_FILE_VALIDATION"] = "1"  # quiets a debugpy warning on frozen modules
  return env


def run_notebook(name: str, workdir: Path, label: str | None = None) -> tuple[object, float]:
  values, budget = TINY[name]
  nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
  paths = {k: v for k, v in shared_paths(workdir).items() if k in defined_names(nb.cells[parameters_cell(nb)].source)}
  inject(nb, {**paths, **values})
  label = label or name
  client = nbclient.NotebookClient(nb, timeout=budget, kernel_name="python3",
                                   resources={"metadata": {"path": str(NOTEBOOKS)}})
  executed = workdir / f"{label}.executed.ipynb"
  t0 = time.perf_counter()
  try:
    client.execute(env=kernel_env())
  finally:
    nbformat.write(nb, executed)
  seconds = time.perf_counter() - t0
  errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
  assert not errors, f"{name}: {errors[0].ename}: {errors[0].evalue} (executed copy: {executed})"
  assert seconds <= budget, f"{name} took {seconds:.0f} s, over its {budget} s budget (executed copy: {executed})"
  print(f"{label}: {seconds:.0f} s")
  return nb, seconds


def outputs_of(nb, kind: str) -> list:
  return [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if kind in o.get("data", {})]


def test_committed_notebooks_are_stripped_and_parametrised():
  """Outputs stay out of git (small diffs); every notebook starts with the setup cell and has one
  parameters cell."""
  names = sorted(p.stem for p in NOTEBOOKS.glob("*.ipynb"))
  assert set(TINY) <= set(names)
  for name in names:
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(not c.outputs and c.execution_count is None for c in code), f"{name}: outputs are committed"
    assert "find_checkout" in code[0].source and "jax.devices()" in code[0].source, f"{name}: no setup cell first"
    parameters_cell(nb)


def test_01_plan(workdir):
  nb, seconds = run_notebook("01_plan", workdir)
  assert (workdir / "plan.npz").is_file() and (workdir / "plan.png").is_file()
  assert len(outputs_of(nb, "image/png")) >= 3  # task picture, plan picture, mode timeline
  assert any("<script" in o["data"]["text/html"] for o in outputs_of(nb, "text/html"))  # the animation


def test_02_train(workdir):
  nb, seconds = run_notebook("02_train", workdir)
  for mode in ("guided", "unguided"):
    run_dir = workdir / "runs" / mode
    assert (run_dir / "config.json").is_file() and (run_dir / "checkpoints" / "latest").is_dir(), mode
    assert len((run_dir / "metrics.jsonl").read_text().splitlines()) == TINY["02_train"][0]["EPOCHS"], mode
  # The imitation start's run: its iteration logged, its start checkpoint, then its epochs of guided APG.
  tiny, run_dir = TINY["02_train"][0], workdir / "runs" / "imitation"
  assert len((run_dir / "imitation.jsonl").read_text().splitlines()) == tiny["IMITATION_ITERATIONS"]
  assert (run_dir / "checkpoints" / "start").is_dir()
  assert len((run_dir / "metrics.jsonl").read_text().splitlines()) == tiny["IMITATION_EPOCHS"]
  # samples, losses (the live plot, last drawn), terms, trimming, the imitation's iterations
  assert len(outputs_of(nb, "image/png")) >= 5


def test_03_evaluate(workdir):
  """Evaluates the runs notebook 02 trained (or, run alone, trains a pair at the test scale first)."""
  nb, seconds = run_notebook("03_evaluate", workdir)
  text = "".join(o["data"]["text/markdown"] for o in outputs_of(nb, "text/markdown"))
  assert "Table 3" in text and "0.0305" in text  # the paper's guided number beside ours
  assert "Guided, imitation start" in text  # 02's imitation run, the fifth column
  figures = workdir / "runs" / "figures"
  for name in ("fig2_final_positions.png", "fig3_losses.png", "fig4_timelapse.png"):
    assert (figures / name).is_file(), name
  assert len(outputs_of(nb, "image/png")) >= 3
  assert outputs_of(nb, "image/gif") or outputs_of(nb, "text/html")  # the video, GIF or <video>


def test_03_evaluate_runs_alone(tmp_path):
  """Without a plan or runs, notebook 03 plans, trains a pair at the test scale and evaluates it. The test
  scale's trainer settings are those of 02's tiny run above, so its compiles come from the cache."""
  nb, seconds = run_notebook("03_evaluate", tmp_path, label="03_evaluate_alone")
  assert "no trained runs found" in "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                                             for o in c.get("outputs", []) if o.output_type == "stream")
  assert (tmp_path / "plan.npz").is_file()
  text = "".join(o["data"]["text/markdown"] for o in outputs_of(nb, "text/markdown"))
  assert "Table 3" in text and "Guided, imitation start" not in text  # the fallback trains no imitation run
  for mode in ("guided", "unguided"):
    assert (tmp_path / "runs" / mode / "checkpoints" / "latest").is_dir(), mode
  assert (tmp_path / "runs" / "figures" / "fig4_timelapse.png").is_file()
