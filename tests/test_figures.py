"""eval.figures: Fig. 2's view keeps every box its legend names."""

import numpy as np
import pytest

from boxstep_brax.task import TaskSpec
from eval import figures


@pytest.fixture
def saved_xlims(monkeypatch):
  """Each figure's x-limits, read where figures._save would write it; the figure is closed, not written."""
  xlims = []

  def keep(fig, path):
    xlims.append(fig.axes[0].get_xlim())
    figures._pyplot().close(fig)
    return path

  monkeypatch.setattr(figures, "_save", keep)
  return xlims


@pytest.mark.parametrize("which", ["tracking", "tracking_no_relocation", "imitation"])
def test_fig2_widens_its_view_to_a_box_outside_the_workspace(tmp_path, saved_xlims, which):
  task = TaskSpec()
  x0, x1, _ = task.workspace
  inside = np.array([[task.start_pose[0], task.box_half, 0.0]])
  outside = np.array([x1 + 3.0, task.box_half, 0.0])
  figures.figure2(tmp_path / "fig2.png", task, guided=inside, unguided=inside, **{which: outside})
  left, right = saved_xlims[-1]
  assert left <= x0 and right >= outside[0] + task.box_half


def test_fig2_keeps_the_workspace_when_every_box_is_inside_it(tmp_path, saved_xlims):
  task = TaskSpec()
  inside = np.array([[task.start_pose[0], task.box_half, 0.0]])
  figures.figure2(tmp_path / "fig2.png", task, guided=inside, unguided=inside, tracking=inside[0],
                  tracking_no_relocation=inside[0])
  assert saved_xlims[-1] == pytest.approx(task.workspace[:2])
