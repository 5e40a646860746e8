"""CMGMP planning time on this machine: success rate and median / max planning time over seeds.

Plans the default task for seeds 0..N-1 (one process, one after the other), checks every plan, and
appends one JSON line to bench/results.jsonl and a section to bench/RESULTS.md.

  python bench/plan_bench.py [--seeds 20] [--max-samples 2000] [--no-write]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent


def hardware() -> str:
  from boxstep_brax.provenance import cpu_description
  return f"{cpu_description()}, python {platform.python_version()}"


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--seeds", type=int, default=20)
  parser.add_argument("--max-samples", type=int, default=None)
  parser.add_argument("--no-write", action="store_true", help="print only; do not append results")
  args = parser.parse_args(argv)


  from boxstep_brax.task import DEFAULT_TASK
  from planners.check import check_plan
  from planners.cmgmp import plan_motion
  from planners.params import PlannerParams

  params = PlannerParams() if args.max_samples is None else PlannerParams(max_samples=args.max_samples)
  plan_motion(DEFAULT_TASK, PlannerParams(max_samples=1), 0)  # warm imports and caches out of the timing
  load_before = os.getloadavg()[0]
  rows = []
  for seed in range(args.seeds):
    outcome = plan_motion(DEFAULT_TASK, params, seed)
    t0 = time.perf_counter()
    problems = check_plan(outcome.plan) if outcome.found else ["not found"]
    check_s = time.perf_counter() - t0
    rows.append({"seed": seed, "found": outcome.found, "passed": not problems, "seconds": outcome.seconds,
                 "samples": outcome.search.samples, "nodes": len(outcome.search.nodes),
                 "states": len(outcome.plan) if outcome.found else 0,
                 "relocations": int(outcome.plan.relocation.sum()) if outcome.found else 0,
                 "check_s": check_s, "best_distance": outcome.search.best_distance(DEFAULT_TASK)})
    r = rows[-1]
    print(f"seed {seed:2d}: {'found' if r['found'] else 'FAILED'} in {r['seconds']:.2f} s, "
          f"{r['samples']} samples, {r['nodes']} nodes, {r['states']} states, {r['relocations']} relocations, "
          f"check {'passed' if r['passed'] else 'FAILED'} ({check_s:.2f} s)", flush=True)

  times = [r["seconds"] for r in rows]
  figures = {
      "seeds": args.seeds,
      "max_samples": params.max_samples,
      "success_rate": sum(r["found"] and r["passed"] for r in rows) / len(rows),
      "found_rate": sum(r["found"] for r in rows) / len(rows),
      "median_plan_s": round(statistics.median(times), 3),
      "max_plan_s": round(max(times), 3),
      "mean_plan_s": round(statistics.fmean(times), 3),
      "median_samples": statistics.median(r["samples"] for r in rows),
      "max_samples_used": max(r["samples"] for r in rows),
      "median_check_s": round(statistics.median(r["check_s"] for r in rows), 3),
      "median_states": statistics.median(r["states"] for r in rows),
      "failed_seeds": [r["seed"] for r in rows if not (r["found"] and r["passed"])],
      "load_avg_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
      "note": "planning time = search + resampling, one process, seeds run one after the other; "
              "load_avg_1min = machine load before/after (the cores are shared)",
  }
  print(json.dumps(figures))
  if args.no_write:
    return 0
  command = "python bench/plan_bench.py " + " ".join(argv if argv is not None else sys.argv[1:])
  from boxstep_brax.provenance import stack_versions
  row = {"date": datetime.date.today().isoformat(), "command": command.strip(), "hardware": hardware(),
         "versions": stack_versions(), "figures": figures}
  with (HERE / "results.jsonl").open("a") as f:
    f.write(json.dumps(row) + "\n")
  results_md = HERE / "RESULTS.md"
  new = not results_md.exists()
  with results_md.open("a") as f:
    if new:
      f.write("# Benchmark results\n\n")
    f.write(f"\n## CMGMP planning time ({row['date']})\n\n"
            f"`{row['command']}` on {row['hardware']}.\n\n"
            f"| seeds | success (found and checked) | median plan time | max plan time | median samples | "
            f"median check time |\n|---|---|---|---|---|---|\n"
            f"| {args.seeds} | {figures['success_rate']:.0%} | {figures['median_plan_s']:.2f} s | "
            f"{figures['max_plan_s']:.2f} s | {figures['median_samples']:g} | {figures['median_check_s']:.2f} s |\n"
            + f"\nMachine load (1-min average) {figures['load_avg_1min'][0]} before, "
              f"{figures['load_avg_1min'][1]} after: the cores were shared with other work.\n"
            + (f"\nFailed seeds: {figures['failed_seeds']}.\n" if figures["failed_seeds"] else ""))
  print(f"appended to {HERE / 'results.jsonl'} and {results_md}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
