"""How far apart the guided and unguided epoch programs are: could one compiled epoch serve both modes?

Lowers `Trainer.epoch_fn` for each mode at the test scale's trainer settings (|B| = 4, N = 4, K = 1, float64)
on plans/box_step.npz, then compares the two StableHLO modules: op counts, and the share of lines that match
once constants and value names are stripped.

  JAX_ENABLE_X64=1 python bench/probes/mode_programs.py

Measured (2026-12-21, session 42, 2 AMD EPYC cores, the trainer's code of 4bf0a58): guided lowered in 55.2 s to
41431 lines (35807 ops), unguided in 46.4 s to 41437 lines (35799 ops) (40.8 and 33.3 s by a draft of this file
minutes before, the same counts); the op counts differ by at most 17 of a kind (compare, slice,
constant, multiply, ...), and 90.7 % of the stripped lines match in order. Our reading: the physics, which is
most of each program, is the same in both; what differs is the reward's target and weights, a few dozen ops.
So one program taking the mode and eq. (1)'s weights as runtime values would cost little extra work per step
and save a compile of each epoch and validation loss (bench/RESULTS.md, session 42: ~150 of a test-scale
reproduce's 483 CPU-s); not built.
"""

import collections
import difflib
import os
import re
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

from boxstep_brax import load_plan  # noqa: E402
from train.config import TrainConfig  # noqa: E402
from train.trainer import Trainer  # noqa: E402

PLAN = os.path.join(os.path.dirname(__file__), "..", "..", "plans", "box_step.npz")


def lowered_text(plan, mode: str) -> str:
  config = TrainConfig(mode=mode, batch_size=4, horizon=4, epochs=4, validation_size=4, validation_every=2,
                       checkpoint_every=2, solver_iterations=1)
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
  guided, unguided = lowered_text(plan, "guided"), lowered_text(plan, "unguided")
  og, ou = op_counts(guided), op_counts(unguided)
  print(f"ops: guided {sum(og.values())}, unguided {sum(ou.values())}")
  differ = sorted(((k, og[k], ou[k]) for k in og.keys() | ou.keys() if og[k] != ou[k]),
                  key=lambda row: -abs(row[1] - row[2]))
  print("op counts that differ (op, guided, unguided):", differ[:15])
  matcher = difflib.SequenceMatcher(None, stripped_lines(guided), stripped_lines(unguided), autojunk=False)
  print(f"stripped lines matching in order: {matcher.ratio():.3f}")


if __name__ == "__main__":
  main()
