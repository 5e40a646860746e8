"""Checks of output paths, made before any slow work so that a bad path fails at once, writing nothing."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from boxstep_brax.errors import BoxstepError


def check_output_file(path: str | os.PathLike, flag: str, overwrite: bool = True,
                      parent_must_exist: bool = False) -> Path:
  """Refuses a file path that is a directory, exists (unless `overwrite`), or cannot be written.

  Missing parent folders are fine (the writer creates them) unless `parent_must_exist`.

  The nearest existing ancestor must take a new file: permission bits say little (root ignores them,
  /proc rejects files anyway), so a file that vanishes on close is tried there.
  """
  path = Path(path)
  if path.is_dir():
    raise BoxstepError(f"{flag} {path}: is a directory")
  if path.exists() and not overwrite:
    raise BoxstepError(f"{flag} {path}: already exists (use --force to overwrite)")
  if parent_must_exist and not path.parent.is_dir():
    raise BoxstepError(f"{flag} {path}: no such directory {path.parent}")
  ancestor = path.parent
  while not ancestor.exists():
    ancestor = ancestor.parent
  if not ancestor.is_dir():
    raise BoxstepError(f"{flag} {path}: {ancestor} is not a directory")
  try:
    with tempfile.TemporaryFile(dir=ancestor, prefix=".boxstep-probe-"):
      pass
  except OSError as e:
    raise BoxstepError(f"{flag} {path}: cannot write in {ancestor} ({e.strerror})") from None
  if path.exists() and not os.access(path, os.W_OK):
    raise BoxstepError(f"{flag} {path}: file is not writable")
  return path
