"""eval.figures: Fig. 2's view keeps every box its legend names, in view or counted at its edge."""

import numpy as np
import pytest

from boxstep_brax.task import TaskSpec
from eval import figures


@pytest.fixture
def saved_views(monkeypatch):
  """Each figure's x-limits and texts, read where figures._save would write it; the figure is closed, not written."""
  views = []

  def keep(fig, path):
    views.append((fig.axes[0].get_xlim(), [t.get_text() for t in fig.axes[0].texts]))
    figures._pyplot().close(fig)
    return path

  monkeypatch.setattr(figures, "_save", keep)
  return views


@pytest.mark.parametrize("which", ["tracking", "tracking_no_relocation", "imitation"])
def test_fig2_widens_its_view_to_a_box_outside_the_workspace(tmp_path, saved_views, which):
  task = TaskSpec()
  x0, x1, _ = task.workspace
  inside = np.array([[task.start_pose[0], task.box_half, 0.0]])
  outside = np.array([x1 + 1.0, task.box_half, 0.0])
  figures.figure2(tmp_path / "fig2.png", task, guided=inside, unguided=inside, **{which: outside})
  left, right = saved_views[-1][0]
  assert left <= x0 and right >= outside[0] + task.box_half
  assert saved_views[-1][1] == []


def test_fig2_counts_a_box_far_outside_at_the_edge_it_left_by(tmp_path, saved_views):
  """A box metres away would squeeze the step to a sliver: the view stays near the workspace and names it."""
  task = TaskSpec()
  x0, x1, _ = task.workspace
  span = x1 - x0
  inside = np.array([[task.start_pose[0], task.box_half, 0.0]])
  far_left = np.array([[x0 - 3 * span, task.box_half, 0.0], [x0 - 2 * span, task.box_half, 0.0]])
  figures.figure2(tmp_path / "fig2.png", task, guided=np.concatenate([inside, far_left]), unguided=inside,
                  tracking=np.array([x1 + 2 * span, task.box_half, 0.0]))
  (left, right), texts = saved_views[-1]
  assert left == pytest.approx(x0) and right == pytest.approx(x1)
  assert sorted(texts) == sorted([f"← 2 boxes out of view, farthest at x = {x0 - 3 * span:.1f} m",
                                  f"→ 1 box out of view, farthest at x = {x1 + 2 * span:.1f} m"])


def test_fig2_keeps_the_workspace_when_every_box_is_inside_it(tmp_path, saved_views):
  task = TaskSpec()
  inside = np.array([[task.start_pose[0], task.box_half, 0.0]])
  figures.figure2(tmp_path / "fig2.png", task, guided=inside, unguided=inside, tracking=inside[0],
                  tracking_no_relocation=inside[0])
  assert saved_views[-1][0] == pytest.approx(task.workspace[:2])
