"""How far apart the guided and unguided epoch programs are: could one compiled epoch serve both modes?

Lowers `Trainer.epoch_fn` for the guided and unguided runs of `boxstep reproduce --scale test` (seed 0, the
configs `eval.reproduce.run_configs` gives: |B| = 4, N = 4, K = 1, float64; the guided run with the test scale's
relocation transits) on plans/box_step.npz, then compares the two StableHLO modules: op counts, and the share of
lines that match once constants and value names are stripped.

  JAX_ENABLE_X64=1 python bench/probes/mode_programs.py

Measured (2026-12-21, session 42, 2 AMD EPYC cores, the trainer's code of d1c7ec1): guided lowered in 59.0 s to
42882 lines (37045 ops), unguided in 36.3 s to 41322 lines (35704 ops): the guided program 1341 ops (3.8 %) larger,
no kind of op apart by more than 398 (broadcast_in_dim), and 89.7 % of the stripped lines matching in order. (A
first version of this file built the guided config by hand without the transits: 35807 against 35799 ops, 90.7 %.)
Our reading, not traced op by op: the physics, most of each program, is the same in both, and what the guided one
adds is its target's logic, the transits most of it. One program serving both modes would carry the guided
target's work on unguided steps too (~4 % more ops) and save a trace and compile of each epoch and validation
loss: in a test-scale reproduce, by the compile log of bench/RESULTS.md (session 42), one epoch's trace (33.6 s)
and XLA compile (84.8 s) plus one validation loss's (10.4 + 18.0 s), about 150 of its 483 CPU-s; not built.
"""

import collections
import difflib
import os
import re
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

from boxstep_brax import load_plan  # noqa: E402
from eval.reproduce import run_configs  # noqa: E402
from eval.scales import get_scale  # noqa: E402
from train.trainer import Trainer  # noqa: E402

PLAN = os.path.join(os.path.dirname(__file__), "..", "..", "plans", "box_step.npz")


def lowered_text(plan, config) -> str:
  """The epoch program's StableHLO, as `boxstep reproduce` would compile it for that run."""
  mode = config.mode
  trainer = Trainer(plan, config)
  t0 = time.perf_counter()
  text = trainer.epoch_fn.lower(trainer.init_state(), trainer.epoch_key, 0).as_text()
  print(f"{mode}: lowered in {time.perf_counter() - t0:.1f} s, {len(text.splitlines())} lines")
  return text


def op_counts(text: str) -> collections.Counter:
  return collections.Counter(re.findall(r"= \"?([a-z_]+\.[a-z_]+)", text))


def stripped_lines(text: str) -> list[str]:
  text = re.sub(r"dense<[^>]*>", "dense<C>", text)
  text = re.sub(r"%[\w#.]+", "%v", text)
  return re.sub(r"loc\([^)]*\)", "", text).splitlines()


def main():
  plan = load_plan(PLAN)
  configs = run_configs(get_scale("test"))
  guided, unguided = lowered_text(plan, configs["guided", 0]), lowered_text(plan, configs["unguided", 0])
  og, ou = op_counts(guided), op_counts(unguided)
  print(f"ops: guided {sum(og.values())}, unguided {sum(ou.values())}")
  differ = sorted(((k, og[k], ou[k]) for k in og.keys() | ou.keys() if og[k] != ou[k]),
                  key=lambda row: -abs(row[1] - row[2]))
  print("op counts that differ (op, guided, unguided):", differ[:15])
  matcher = difflib.SequenceMatcher(None, stripped_lines(guided), stripped_lines(unguided), autojunk=False)
  print(f"stripped lines matching in order: {matcher.ratio():.3f}")


if __name__ == "__main__":
  main()
