"""What every benchmark records: the date, the command, the hardware."""

from __future__ import annotations

import datetime
import json
import os
import platform
from pathlib import Path

RESULTS = Path(__file__).parent / "results.jsonl"


def hardware() -> str:
  import jax

  dev = jax.devices()[0]
  if dev.platform == "cpu":
    return f"CPU ({os.cpu_count()} cores, {platform.processor() or platform.machine()}), jax {jax.__version__}"
  return f"{dev.device_kind} x{jax.device_count()}, jax {jax.__version__}"


def append_result(command: str, figures: dict) -> None:
  row = {"date": datetime.date.today().isoformat(), "command": command, "hardware": hardware(),
         "figures": figures}
  with RESULTS.open("a") as f:
    f.write(json.dumps(row) + "\n")
