"""What every benchmark records: the date, the command, the hardware, the package versions."""

from __future__ import annotations

import datetime
import json
from pathlib import Path

RESULTS = Path(__file__).parent / "results.jsonl"


def hardware() -> str:
  import jax

  dev = jax.devices()[0]
  if dev.platform == "cpu":
    from boxstep_brax.provenance import cpu_description
    return f"{cpu_description()}, jax {jax.__version__}"
  return f"{dev.device_kind} x{jax.device_count()}, jax {jax.__version__}"


def append_result(command: str, figures: dict) -> None:
  from boxstep_brax.provenance import stack_versions

  row = {"date": datetime.date.today().isoformat(), "command": command, "hardware": hardware(),
         "versions": stack_versions(), "figures": figures}
  with RESULTS.open("a") as f:
    f.write(json.dumps(row) + "\n")
