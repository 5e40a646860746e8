"""Pictures of the task: MuJoCo's offscreen renderer (EGL headless), or matplotlib where no GL works."""

from __future__ import annotations


from pathlib import Path
from typing import Sequence

import numpy as np

from boxstep_brax.task import TaskSpec



class RenderUnavailable(RuntimeError):
  """No OpenGL context could be made on this machine."""


def render_frames(task: TaskSpec, states: np.ndarray, width: int = 640, height: int = 360,
                  camera: str = "side") -> list[np.ndarray]:
  """RGB frames (H, W, 3) of 12-dim states, rendered with MuJoCo from the task's model."""
  import mujoco

  from boxstep_brax.model import mj_model

  m = mj_model(task)
  d = mujoco.MjData(m)
  try:
    renderer = mujoco.Renderer(m, height, width)
  except Exception as e:  # mujoco raises assorted errors when no GL backend loads
    raise RenderUnavailable(f"MuJoCo cannot render here ({type(e).__name__}: {e})") from None
  frames = []
  with renderer:
    for s in np.atleast_2d(states):
      d.qpos[:], d.qvel[:] = s[:6], s[6:]
      mujoco.mj_forward(m, d)
      renderer.update_scene(d, camera=camera)
      frames.append(renderer.render().copy())
  return frames


def square_outline(pose, half) -> np.ndarray:
  """The 5 corner points (closed) of a square at pose (x, z, θ) in the world x-z plane."""
  x, z, th = pose
  c, s = np.cos(th), np.sin(th)
  corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * half
  return np.stack([x + c * corners[:, 0] + s * corners[:, 1], z - s * corners[:, 0] + c * corners[:, 1]], 1)


def draw_start_goal(ax, task: TaskSpec, zorder: float | None = None) -> None:
  """The start (red) and goal (green) wireframes; a zorder over the boxes' keeps them visible under many boxes."""
  for pose, color in ((task.start_pose, "red"), (task.goal_pose, "green")):
    o = square_outline(pose, task.box_half)
    ax.plot(o[:, 0], o[:, 1], color=color, lw=1.2, ls="--", zorder=zorder)


def draw_task(ax, task: TaskSpec, box_poses: Sequence = (), fingers: Sequence = (), box_color="C1",
              alpha: float = 1.0, start_goal: bool = True):
  """Draws floor, step, start and goal wireframes, and boxes/fingers, on a matplotlib axis."""
  import matplotlib.patches as patches

  x0, x1, z1 = task.workspace
  ax.plot([x0, x1], [0, 0], color="0.3", lw=1)
  ax.add_patch(patches.Rectangle((task.step_x, 0), task.step_length, task.step_height, color="0.6"))
  if start_goal:
    draw_start_goal(ax, task)
  for pose in box_poses:
    o = square_outline(pose, task.box_half)
    ax.fill(o[:, 0], o[:, 1], color=box_color, alpha=alpha, lw=0)
    ax.plot(o[:, 0], o[:, 1], color="0.2", lw=0.5, alpha=alpha)
  for f in fingers:
    ax.add_patch(patches.Circle((f[0], f[1]), task.finger_radius, color="C0", alpha=alpha))
  ax.set_aspect("equal")
  ax.set_xlim(x0, x1)
  ax.set_ylim(-0.1, min(z1, 1.5))
  ax.set_xlabel("x [m]")
  ax.set_ylabel("z [m]")


def save_model_picture(task: TaskSpec, path: str | Path) -> str:
  """A picture of the task at its start (MuJoCo render if possible); returns which renderer made it."""
  import matplotlib
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt

  path = Path(path)
  start = np.array(task.start_pose + task.start_finger + (0.0,) * 6)
  goal = np.array(task.goal_pose + (task.goal_pose[0] - task.box_half - task.finger_radius,
                                    task.goal_pose[1], 0.0) + (0.0,) * 6)
  try:
    frames = render_frames(task, np.stack([start, goal]), width=960, height=400)
    fig, axes = plt.subplots(1, 2, figsize=(12, 2.8))
    for ax, fr, title in zip(axes, frames, ("start", "goal")):
      ax.imshow(fr)
      ax.set_title(title)
      ax.axis("off")
    how = "mujoco"
  except RenderUnavailable:
    fig, ax = plt.subplots(figsize=(10, 3))
    draw_task(ax, task, [task.start_pose], [task.start_finger])
    how = "matplotlib"
  fig.tight_layout()
  fig.savefig(path, dpi=100)
  plt.close(fig)
  return how
