"""Figures 2-4 and the video, from final states, loss histories and one trajectory (matplotlib Agg).

Colours follow the paper: start red wireframe, goal green wireframe, guided orange, unguided blue, CMGMP
position control cyan. The finger is left out of Figs. 2 and 4, as in the paper ("removed for clarity").
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from boxstep_brax.render import RenderUnavailable, draw_start_goal, draw_task, render_frames, square_outline
from boxstep_brax.task import TaskSpec

GUIDED, UNGUIDED, TRACKING = "tab:orange", "tab:blue", "cyan"
IMITATION = "tab:purple"  # guided from the imitation start (train/imitation.py): not in the paper's figures
COLORS = {"guided": GUIDED, "unguided": UNGUIDED, "guided_imitation": IMITATION}
PAPER_WINDOW = 25  # Fig. 3's averaging window


def _pyplot():
  import matplotlib
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt
  return plt


def _zoom(ax, task: TaskSpec, poses: np.ndarray) -> None:
  """Keep the task's workspace, widened to the boxes that ended outside it, but by at most half its span a side:
  one box pushed metres away would squeeze the step to a sliver. A box beyond that is not hidden: an arrow at the
  edge it left by counts it and gives the farthest x (a legend names every box drawn)."""
  x0, x1, _ = task.workspace
  xs = np.asarray(poses).reshape(-1, 3)
  xs = xs[np.all(np.isfinite(xs), axis=1), 0]
  lo, hi = x0 - 0.5 * (x1 - x0), x1 + 0.5 * (x1 - x0)
  near = xs[(xs >= lo) & (xs <= hi)]
  if len(near):
    x0, x1 = min(x0, near.min() - 2 * task.box_half), max(x1, near.max() + 2 * task.box_half)
  ax.set_xlim(x0, x1)
  sides = ((xs[xs < lo], np.min, "←", 0.0, "left"), (xs[xs > hi], np.max, "→", 1.0, "right"))
  for beyond, far, arrow, edge, ha in sides:
    if len(beyond):
      boxes = f"{len(beyond)} box{'es' if len(beyond) > 1 else ''}"
      ax.annotate(f"{arrow} {boxes} out of view, farthest at x = {far(beyond):.1f} m", xy=(edge, 0.5),
                  xycoords="axes fraction", ha=ha, va="center", fontsize=8,
                  bbox=dict(boxstyle="round", fc="white", ec="0.5"))


def figure2(path: str | Path, task: TaskSpec, guided: np.ndarray, unguided: np.ndarray,
            tracking: np.ndarray | None = None, tracking_no_relocation: np.ndarray | None = None,
            imitation: np.ndarray | None = None) -> Path:
  """Final box poses (x, z, θ) of guided (orange) and unguided (blue) episodes over the step; the tracking
  baseline's box as a cyan outline (solid with relocation, dotted without); guided from the imitation start in
  purple, where given."""
  from matplotlib.lines import Line2D
  from matplotlib.patches import Patch

  plt = _pyplot()
  fig, ax = plt.subplots(figsize=(10, 3.4))
  guided, unguided = np.atleast_2d(guided), np.atleast_2d(unguided)
  draw_task(ax, task, [p for p in unguided if np.all(np.isfinite(p))], box_color=UNGUIDED, alpha=0.35,
            start_goal=False)
  draw_task(ax, task, [p for p in guided if np.all(np.isfinite(p))], box_color=GUIDED, alpha=0.35,
            start_goal=False)
  handles = [Line2D([], [], color="red", ls="--", label="start"), Line2D([], [], color="green", ls="--",
             label="goal"), Patch(color=GUIDED, alpha=0.6, label=f"guided ({len(guided)} episodes)"),
             Patch(color=UNGUIDED, alpha=0.6, label=f"unguided ({len(unguided)} episodes)")]
  shown = [guided[:, :3], unguided[:, :3]]
  if imitation is not None:
    imitation = np.atleast_2d(imitation)
    draw_task(ax, task, [p for p in imitation if np.all(np.isfinite(p))], box_color=IMITATION, alpha=0.35,
              start_goal=False)
    handles.append(Patch(color=IMITATION, alpha=0.6, label=f"guided, imitation start ({len(imitation)} episodes)"))
    shown.append(imitation[:, :3])
  # Outlines, not fills: the boxes that ended where a baseline's did (the imitation column's at the goal) show.
  baselines = ((tracking, dict(lw=2.5), "EE relocation"), (tracking_no_relocation, dict(lw=2, ls=":"), "no relocation"))
  for pose, line, label in baselines:
    if pose is not None:
      o = square_outline(pose, task.box_half)
      ax.plot(o[:, 0], o[:, 1], color=TRACKING, zorder=4, **line)
      handles.append(Line2D([], [], color=TRACKING, label=f"CMGMP tracking, {label}", **line))
      shown.append(np.atleast_2d(pose)[:, :3])
  draw_start_goal(ax, task, zorder=5)
  _zoom(ax, task, np.concatenate(shown))
  ax.legend(handles=handles, loc="upper left", fontsize=8, ncol=2)
  ax.set_title("Fig. 2: final box positions")
  return _save(fig, path)


def smoothing_window(n_points: int, window: int = PAPER_WINDOW) -> int:
  """The paper's window of 25, shrunk for short curves so a few points still leave a curve (≤ n/4)."""
  return max(1, min(window, n_points // 4))


def smooth(values: Sequence[float], window: int) -> np.ndarray:
  """Trailing moving average (the first points average what there is so far)."""
  v = np.asarray(values, dtype=float)
  c = np.cumsum(np.insert(v, 0, 0.0))
  idx = np.arange(1, len(v) + 1)
  lo = np.maximum(0, idx - window)
  return (c[idx] - c[lo]) / (idx - lo)


def figure3(path: str | Path, histories: dict[str, list[list[dict]]]) -> Path:
  """Training and validation loss per epoch, guided and unguided (one panel each: the two losses weigh
  different terms of eq. (1), so their scales differ), every seed, smoothed."""
  plt = _pyplot()
  modes = [m for m in COLORS if histories.get(m)]
  fig, axes = plt.subplots(1, len(modes), figsize=(6 * len(modes), 3.6), squeeze=False)
  for ax, mode in zip(axes[0], modes):
    color = COLORS[mode]
    windows, val_windows = set(), set()
    for i, hist in enumerate(histories[mode]):
      ep = np.array([r["epoch"] for r in hist])
      loss = np.array([r["loss"] for r in hist], dtype=float)
      ok = np.isfinite(loss)
      w = smoothing_window(int(ok.sum()))
      windows.add(w)
      ax.plot(ep[ok], smooth(loss[ok], w), color=color, lw=1.2, label="training" if i == 0 else None)
      val = [(r["epoch"], r["validation_loss"]) for r in hist if "validation_loss" in r]
      if val:
        ve, vl = np.array(val, dtype=float).T
        ok = np.isfinite(vl)
        wv = smoothing_window(int(ok.sum()))
        val_windows.add(wv)
        ax.plot(ve[ok], smooth(vl[ok], wv), color="k", ls="--", lw=1.2, label="validation" if i == 0 else None)
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss (−mean reward, eq. 1)")
    ax.set_title(f"{mode.replace('_', ', ')}, {len(histories[mode])} seed(s)\nmoving average over "
                 f"{'/'.join(str(w) for w in sorted(windows))} epochs (training), "
                 f"{'/'.join(str(w) for w in sorted(val_windows)) or '-'} points (validation)", fontsize=10)
    ax.legend(fontsize=8)
  fig.suptitle("Fig. 3: training and validation losses")
  return _save(fig, path)


def figure4(path: str | Path, task: TaskSpec, trajectory: np.ndarray, snapshots: int = 10,
            policy: str = "guided") -> Path:
  """Box outlines at evenly spaced times of one rollout (T, 12) of the `policy` named, darker = later."""
  plt = _pyplot()
  fig, ax = plt.subplots(figsize=(10, 3.4))
  draw_task(ax, task)
  idx = np.unique(np.linspace(0, len(trajectory) - 1, snapshots).round().astype(int))
  cmap = plt.get_cmap("Oranges")
  for j, k in enumerate(idx):
    o = square_outline(trajectory[k, :3], task.box_half)
    ax.plot(o[:, 0], o[:, 1], color=cmap(0.35 + 0.65 * j / max(1, len(idx) - 1)), lw=1.5)
  _zoom(ax, task, trajectory[idx, :3])
  ax.set_title(f"Fig. 4: one {policy} rollout, {len(idx)} states over {len(trajectory) - 1} control steps "
               "(darker = later)")
  return _save(fig, path)


def _save(fig, path) -> Path:
  path = Path(path)
  fig.tight_layout()
  fig.savefig(path, dpi=110)
  import matplotlib.pyplot as plt
  plt.close(fig)
  return path


def video_frames(task: TaskSpec, states: np.ndarray, width: int, height: int) -> tuple[list[np.ndarray], str]:
  """RGB frames of 12-dim states: MuJoCo's renderer, or matplotlib drawings where no OpenGL works."""
  try:
    return render_frames(task, states, width=width, height=height), "mujoco"
  except RenderUnavailable:
    pass
  plt = _pyplot()
  frames = []
  for s in states:
    fig, ax = plt.subplots(figsize=(width / 100, height / 100), dpi=100)
    draw_task(ax, task, [s[:3]], [s[3:6]])
    fig.tight_layout()
    fig.canvas.draw()
    frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
  return frames, "matplotlib"


def write_video(stem: str | Path, frames: list[np.ndarray], fps: int) -> Path:
  """MP4 through imageio's ffmpeg where installed, else an animated GIF through Pillow."""
  stem = Path(stem)
  path = stem.with_suffix(".mp4")
  try:
    import imageio.v2 as imageio
    imageio.mimwrite(path, frames, fps=fps, macro_block_size=1)
    return path
  except Exception:  # no imageio, or no ffmpeg behind it: a GIF needs only Pillow
    path.unlink(missing_ok=True)
  from PIL import Image
  path = stem.with_suffix(".gif")
  images = [Image.fromarray(f) for f in frames]
  images[0].save(path, save_all=True, append_images=images[1:], duration=max(1, round(1000 / fps)), loop=0)
  return path
