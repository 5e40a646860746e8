"""Where a process's compile time goes, from JAX's own log: `JAX_LOG_COMPILES=1 COMMAND 2> LOG`, then
`python bench/probes/compile_log.py LOG [--top 20]`.

JAX logs one line per stage of each program it builds ("Finished tracing F for jit ...", "Finished jaxpr
to MLIR module conversion jit(F) ...", "Finished XLA compilation of jit(F) ..."), each with its seconds. This sums
them by stage and by function name, over every process that wrote to the log (`boxstep reproduce`'s workers write
to the main process's stderr, so their lines interleave and are not told apart; a name compiled by two processes
counts twice, its count says how many). A persistent-cache hit still logs its tracing and lowering, not a compile.

Used for bench/RESULTS.md's "what the quick job compiles" (2026-12-21, session 43).
"""

from __future__ import annotations

import argparse
import collections
import re

# The three stages, as JAX's dispatch logs them (0.10 writes "tracing F", older ones "tracing + transforming
# F"); group 1 the function's name, group 2 the seconds.
STAGES = {
    "tracing": re.compile(r"Finished tracing (?:\+ transforming )?(\S+) for \S+ in ([0-9.eE+-]+) s"),
    "lowering": re.compile(r"Finished jaxpr to MLIR module conversion jit\((\S+?)\) in ([0-9.eE+-]+) s"),
    "xla_compile": re.compile(r"Finished XLA compilation of jit\((\S+?)\) in ([0-9.eE+-]+) s"),
}


def summarise(lines) -> dict:
  """{stage: {name: [count, seconds]}} over the log's lines."""
  out = {stage: collections.defaultdict(lambda: [0, 0.0]) for stage in STAGES}
  for line in lines:
    for stage, pattern in STAGES.items():
      m = pattern.search(line)
      if m:
        entry = out[stage][m.group(1)]
        entry[0] += 1
        entry[1] += float(m.group(2))
  return out


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("log")
  p.add_argument("--top", type=int, default=20, help="names shown per stage, by seconds")
  args = p.parse_args(argv)
  with open(args.log, errors="replace") as f:
    stages = summarise(f)
  for stage, names in stages.items():
    total = sum(s for _, s in names.values())
    print(f"{stage}: {total:.1f} s over {sum(n for n, _ in names.values())} programs")
    for name, (n, s) in sorted(names.items(), key=lambda kv: -kv[1][1])[:args.top]:
      print(f"  {s:8.1f} s  x{n:<3d} {name}")
  return 0


if __name__ == "__main__":
  raise SystemExit(main())
