"""What JAX compiles inside a block, for tests that hold the trainer to one compile per function."""

from __future__ import annotations

import contextlib
import logging
import re

import jax


@contextlib.contextmanager
def compiles_logged():
  """Collects the names of the functions JAX compiles inside the block (JAX's `jax_log_compiles` flag)."""
  names = []

  class Record(logging.Handler):
    def emit(self, record):
      found = re.match(r"Compiling (\S+) with global shapes", record.getMessage())
      if found:
        names.append(found.group(1))

  handler, logger = Record(), logging.getLogger("jax")
  logger.addHandler(handler)
  try:
    with jax.log_compiles(True):
      yield names
  finally:
    logger.removeHandler(handler)
