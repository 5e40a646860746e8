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


def write_atomic(path: str | os.PathLike, data: str | bytes) -> None:
  """Writes `data` to `path` through a temporary file beside it and a rename: a reader, or the next `--resume`
  after a kill, sees the old file or the new one, never a half-written one.

  Text is written as UTF-8 whatever the locale, as JSON readers expect. The temporary file is opened as any file
  is (the umask's mode; mkstemp's would be 0600), and its name holds the pid, which keeps two processes writing
  one file apart."""
  path = Path(path)
  tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
  try:
    tmp.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8"))
    os.replace(tmp, path)
  except BaseException:
    tmp.unlink(missing_ok=True)
    raise


def write_json_atomic(path: str | os.PathLike, data, default=None) -> None:
  """`data` as indented JSON (`default` as json.dumps takes it), written by `write_atomic`."""
  import json
  write_atomic(path, json.dumps(data, indent=2, default=default) + "\n")
