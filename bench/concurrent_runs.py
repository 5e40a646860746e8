"""Training runs side by side on one accelerator: P `boxstep train` processes at once against one alone.

At the paper's |B| = 1024 one run leaves a GPU mostly idle: its DAgger rollout steps a batch of one, |B| steps one
after another, and its batched steps are small kernels (bench/RESULTS.md: on an H200, 32× the batch cost 2.1× the
epoch). A reproduction trains nine runs; if P processes on one card each kept most of their speed alone, the nine
would take about the time of one. This measures it, in one call, each P after the other on the same card
(measured on an H200, 2026-12-21: they take turns, four processes 1.02× one's throughput; bench/RESULTS.md):

  python bench/concurrent_runs.py --plan plans/box_step.npz --procs 1 3 9 --budget 150 --out /tmp/conc

Each process is `boxstep train --mode guided` at the paper scale's training settings (eval/scales.py) plus any
`--set`, seed i, for `--budget` seconds (time_budget_s: compilation included), without validations or
checkpoints past the first (they would time something else). An epoch's seconds are read from its metrics row
(|B|·N / env_steps_per_s: the epoch alone, no validation). Only the epochs inside the window when all P
processes were training count (the wall_time of each run's second epoch to the earliest last epoch), so no
process is timed while the others compile or have stopped. The epoch time is ε-weighted as in train_bench.py
(the config's dagger_prob, 0.625 at the paper's setting, of the DAgger epoch's median, the rest of the sampled
one's): what a long run averages. The figure is the
aggregate throughput, P·|B|·N / epoch time, and its ratio to P = 1's in the same call.

The processes share a persistent compilation cache (JAX_COMPILATION_CACHE_DIR, default /tmp/jax_cache), so
after P = 1 the compiles are cache hits (the tracing still runs in each). GPU memory is not preallocated
(XLA_PYTHON_CLIENT_PREALLOCATE=false): each process takes what it uses. Appends a row to bench/results.jsonl
(`--results` to write elsewhere).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

def paper_settings(extra: list[str]) -> dict:
  from eval.scales import get_scale
  from train.config import TrainConfig
  settings = dict(get_scale("paper")["train"], validation_every=10**6, checkpoint_every=10**6,
                  validation_rollout_steps=0, validation_size=8)
  return TrainConfig.create(overrides=extra, **settings).model_dump(mode="json")


def launch(plan: str, config_path: Path, out: Path, procs: int, budget: float) -> list[subprocess.Popen]:
  env = dict(os.environ, XLA_PYTHON_CLIENT_PREALLOCATE="false")
  env.setdefault("JAX_COMPILATION_CACHE_DIR", "/tmp/jax_cache")
  running = []
  for i in range(procs):
    run_dir = out / f"p{procs}_{i}"
    log = (out / f"p{procs}_{i}.log").open("w")
    command = [sys.executable, "-m", "boxstep.cli", "train", "--mode", "guided", "--plan", plan, "--out",
               str(run_dir), "--config", str(config_path), "--set", f"seed={i}", "--set", f"time_budget_s={budget}",
               "--no-progress"]
    running.append(subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env))
    log.close()  # the child holds its own copy
  return running


def gpu_memory_sampler(samples: list, stop: threading.Event) -> None:
  """The card's used memory (MiB) every 2 s, where nvidia-smi is."""
  while not stop.wait(2.0):
    try:
      text = subprocess.run(["nvidia-smi", "--query-gpu=memory.used", "--format=csv,noheader,nounits"],
                            capture_output=True, text=True, timeout=10).stdout
      samples.append(float(text.split()[0]))
    except (OSError, ValueError, IndexError, subprocess.SubprocessError):
      return


def epoch_times(rows: list[dict], batch: int, horizon: int, start: float, end: float) -> dict:
  """Median seconds of the DAgger and of the sampled epochs whose end lies in [start, end] (run wall_time)."""
  kinds: dict[str, list] = {"dagger": [], "sampled": []}
  for r in rows:
    if r["epoch"] >= 1 and start <= r["wall_time"] <= end:
      kinds["dagger" if r["dagger"] else "sampled"].append(batch * horizon / r["env_steps_per_s"])
  return {k: (statistics.median(v) if v else None) for k, v in kinds.items()} | {
      "epochs": sum(len(v) for v in kinds.values())}


def common_window(runs: list[list[dict]]) -> tuple[float, float]:
  """(start, end) in wall_time of the span when every run was past its first epoch (the compile) and none had
  stopped: from the latest second epoch's end to the earliest last one's. Every run's wall_time counts from its
  own trainer build, and the processes start together. Empty (start > end) if some run has one epoch."""
  if not all(len(r) > 1 for r in runs):
    return float("inf"), float("-inf")
  return max(r[1]["wall_time"] for r in runs), min(r[-1]["wall_time"] for r in runs)


def measure(plan: str, config: dict, config_path: Path, out: Path, procs: int, budget: float) -> dict:
  t0 = time.time()
  samples: list = []
  stop = threading.Event()
  sampler = threading.Thread(target=gpu_memory_sampler, args=(samples, stop), daemon=True)
  sampler.start()
  running = launch(plan, config_path, out, procs, budget)
  codes = [p.wait() for p in running]
  stop.set()
  wall = time.time() - t0
  if any(codes):
    bad = codes.index(next(c for c in codes if c))
    tail = (out / f"p{procs}_{bad}.log").read_text().splitlines()[-5:]
    raise SystemExit(f"process {bad} of {procs} exited {codes[bad]}: " + " | ".join(tail))
  rows = [[json.loads(line) for line in (out / f"p{procs}_{i}" / "metrics.jsonl").read_text().splitlines()]
          for i in range(procs)]
  start, end = common_window(rows)
  b, n = config["batch_size"], config["horizon"]
  per_run = [epoch_times(r, b, n, start, end) for r in rows]
  dagger = [t["dagger"] for t in per_run if t["dagger"] is not None]
  sampled = [t["sampled"] for t in per_run if t["sampled"] is not None]
  result = {"procs": procs, "wall_s": round(wall, 1), "window_s": round(max(0.0, end - start), 1),
            "epochs_in_window": sum(t["epochs"] for t in per_run),
            "first_epoch_end_s": [r[0]["wall_time"] for r in rows],
            "peak_gpu_memory_mib": max(samples) if samples else None}
  if dagger and sampled:
    d, s = statistics.median(dagger), statistics.median(sampled)
    epoch = config["dagger_prob"] * d + (1 - config["dagger_prob"]) * s
    result.update(dagger_epoch_s=round(d, 4), sampled_epoch_s=round(s, 4), epoch_s=round(epoch, 4),
                  aggregate_env_steps_per_s=round(procs * b * n / epoch))
  return result


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  p.add_argument("--plan", required=True)
  p.add_argument("--procs", type=int, nargs="+", default=[1, 3, 9])
  p.add_argument("--budget", type=float, default=150.0, help="each process's time_budget_s (compilation included)")
  p.add_argument("--first-budget", type=float, default=None,
                 help="the first --procs entry's budget instead (its compiles fill the cache; default --budget)")
  p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a training config override")
  p.add_argument("--out", required=True, help="a directory for the runs and their logs (must not exist)")
  p.add_argument("--results", default=None, help="the results file to append to (default bench/results.jsonl)")
  args = p.parse_args(argv)
  if min(args.procs) < 1:
    p.error(f"--procs: each must be >= 1, got {args.procs}")
  out = Path(args.out)
  if out.exists():
    p.error(f"--out {out}: already exists; it names a new directory for the runs")
  out.mkdir(parents=True)
  os.environ["XLA_PYTHON_CLIENT_PREALLOCATE"] = "false"  # this process's JAX, if anything starts it
  config = paper_settings(args.set)
  config_path = out / "config.json"
  config_path.write_text(json.dumps(config))
  rows = []
  for i, procs in enumerate(args.procs):
    budget = args.first_budget if i == 0 and args.first_budget else args.budget
    rows.append(measure(args.plan, config, config_path, out, procs, budget) | {"budget_s": budget})
    print(json.dumps(rows[-1]), flush=True)
  base = rows[0].get("aggregate_env_steps_per_s")
  for r in rows:
    if base and r.get("aggregate_env_steps_per_s"):
      r["ratio_to_first"] = round(r["aggregate_env_steps_per_s"] / base, 3)
  print("| processes | DAgger epoch | sampled epoch | epoch (ε-weighted) | aggregate env-steps/s | ratio | peak GPU MiB |")
  print("|---|---|---|---|---|---|---|")
  for r in rows:
    print(f"| {r['procs']} | {r.get('dagger_epoch_s')} s | {r.get('sampled_epoch_s')} s | {r.get('epoch_s')} s | "
          f"{r.get('aggregate_env_steps_per_s')} | {r.get('ratio_to_first')} | {r['peak_gpu_memory_mib']} |")
  sys.path.insert(0, str(Path(__file__).parent))
  import bench_common
  if args.results:
    bench_common.RESULTS = Path(args.results)
  bench_common.append_result("python bench/concurrent_runs.py " + shlex.join(argv if argv is not None else sys.argv[1:]),
                             {"batch_size": config["batch_size"], "horizon": config["horizon"],
                              "dagger_rollouts": config["dagger_rollouts"], "rows": rows})
  return 0


if __name__ == "__main__":
  sys.exit(main())
