"""`boxstep info`: the task spec and a summary of the MuJoCo model built from it."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from boxstep_brax.task import DEFAULT_TASK


def add_arguments(p: argparse.ArgumentParser) -> None:
  p.add_argument("--json", action="store_true", help="print the task spec as JSON only")
  p.add_argument("--write-xml", metavar="PATH", help="also write the model as a plain MJCF file")
  p.add_argument("--picture", metavar="PNG", help="also save a picture of the task at its start and goal (the "
                 "suffix names the format: .png, .pdf, .svg, ...)")
  p.add_argument("--force", action="store_true", help="overwrite existing --write-xml and --picture files")


def model_summary(task=DEFAULT_TASK) -> str:
  import mujoco

  from boxstep_brax.model import mj_model
  from boxstep_brax.physics import DEFAULT_SOLVER_ITERATIONS

  m = mj_model(task)
  name = lambda obj, i: mujoco.mj_id2name(m, obj, i)
  joints = ", ".join(name(mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt))
  motors = ", ".join(f"{name(mujoco.mjtObj.mjOBJ_ACTUATOR, i)} [{m.actuator_ctrlrange[i, 0]:g}, "
                     f"{m.actuator_ctrlrange[i, 1]:g}]" for i in range(m.nu))
  pairs = ", ".join(f"{name(mujoco.mjtObj.mjOBJ_GEOM, m.pair_geom1[i])}-"
                    f"{name(mujoco.mjtObj.mjOBJ_GEOM, m.pair_geom2[i])} (mu={m.pair_friction[i, 0]:g})"
                    for i in range(m.npair))
  return "\n".join([
      f"model: nq={m.nq} nv={m.nv} nu={m.nu} bodies={m.nbody - 1} geoms={m.ngeom}",
      f"joints: {joints}",
      f"motors: {motors}",
      f"contact pairs: {pairs}",
      f"timestep {m.opt.timestep:g} s, {task.control_substeps} steps per control step "
      f"({1 / task.control_dt:g} Hz), Newton solver unrolled {DEFAULT_SOLVER_ITERATIONS} iterations",
  ])


def picture_formats() -> set[str]:
  """The file suffixes matplotlib can save a figure as (without the dot)."""
  from matplotlib.backend_bases import FigureCanvasBase
  return set(FigureCanvasBase.get_supported_filetypes())


def check_outputs(args) -> None:
  """Refuses the files `info` would write before it prints or renders anything: one that exists (without
  --force), a folder, a picture whose suffix names no format matplotlib writes (it would add .png itself, or fail
  after the render)."""
  from boxstep_brax.errors import BoxstepError
  from boxstep_brax.paths import check_output_file

  if args.json and (args.write_xml or args.picture):
    raise BoxstepError("--json prints the task spec alone; run --write-xml and --picture without it")
  if args.write_xml:
    check_output_file(args.write_xml, "--write-xml", overwrite=args.force)
  if args.picture:
    check_output_file(args.picture, "--picture", overwrite=args.force)
    formats = picture_formats()
    if Path(args.picture).suffix.lstrip(".").lower() not in formats:
      raise BoxstepError(f"--picture {args.picture}: the suffix must name an image format "
                         f"({', '.join('.' + f for f in sorted(formats))})")


def run(args) -> int:
  check_outputs(args)
  task = DEFAULT_TASK
  if args.json:
    print(json.dumps(task.to_dict(), indent=2))
    return 0
  print("task spec (boxstep_brax.task.TaskSpec):")
  width = max(len(k) for k in task.to_dict())
  for k, v in task.to_dict().items():
    print(f"  {k:<{width}}  {v}")
  print(model_summary(task))
  if args.write_xml:
    from boxstep_brax.model import write_xml
    from boxstep_brax.errors import BoxstepError
    try:
      path = write_xml(args.write_xml, task)
    except OSError as e:
      raise BoxstepError(f"cannot write {args.write_xml}: {e.strerror}") from None
    print(f"wrote {path} (open it with: python -m mujoco.viewer --mjcf {path})")
  if args.picture:
    from boxstep_brax.errors import BoxstepError
    from boxstep_brax.render import save_model_picture
    try:
      how = save_model_picture(task, args.picture)
    except OSError as e:
      raise BoxstepError(f"cannot write {args.picture}: {e.strerror}") from None
    print(f"wrote {args.picture} (rendered with {how})")
  return 0
