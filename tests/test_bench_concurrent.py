"""bench/concurrent_runs.py's timing of processes side by side: only the epochs when all of them trained count."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "bench"))

from concurrent_runs import common_window, epoch_times  # noqa: E402


def _row(epoch, wall_time, dagger, seconds, steps=1024 * 64):
  return {"epoch": epoch, "wall_time": wall_time, "dagger": dagger, "env_steps_per_s": steps / seconds}


def test_the_window_is_when_every_run_had_compiled_and_none_had_stopped():
  a = [_row(0, 100, False, 100), _row(1, 103, True, 3), _row(2, 104, False, 1), _row(3, 140, True, 3)]
  b = [_row(0, 108, True, 108), _row(1, 111, True, 3), _row(2, 130, False, 1)]
  assert common_window([a, b]) == (111, 130)
  start, end = common_window([a, [_row(0, 50, True, 50)]])  # a run that never got past its compile
  assert start > end


def test_epoch_times_are_each_kinds_median_inside_the_window_without_the_compile():
  rows = [_row(0, 100, False, 100), _row(1, 103, True, 3.0), _row(2, 104, False, 1.0), _row(3, 107, True, 3.2),
          _row(4, 108, False, 1.4), _row(5, 109, False, 1.2), _row(6, 120, True, 9.0)]
  times = epoch_times(rows, 1024, 64, 103, 110)
  assert times == {"dagger": 3.1, "sampled": 1.2, "epochs": 5}
  assert epoch_times(rows, 1024, 64, 0, 200)["dagger"] == 3.2  # epoch 6 in, epoch 0 (the compile) never
  assert epoch_times(rows, 1024, 64, 111, 110) == {"dagger": None, "sampled": None, "epochs": 0}
