#!/usr/bin/env bash
# bench/concurrent_runs.py on a GPU host of the workplace's device tool: P paper-scale training processes side by
# side on one card against one alone, in one call.
# Here, first: bash bench/device_wheels.sh, and plans/box_step.npz (`boxstep plan --seed 0 --tries 4 --out ...`).
# Then one device call, carrying .whl and plans/box_step.npz:
#   [PROCS='1 4 9'] [FIRST_BUDGET=160] [BUDGET=120] bash bench/gpu_concurrent.sh [--set KEY=VALUE ...]
# $OUT receives gpu.txt, concurrent.log (the table), results.jsonl (the row to append to bench/results.jsonl)
# and concurrent_runs.tgz (every process's log and metrics.jsonl).
set -o pipefail
source bench/device_setup.sh
rm -rf /tmp/concurrent
read -r -a procs <<< "${PROCS:-1 4 9}"
python3 bench/concurrent_runs.py --plan plans/box_step.npz --procs "${procs[@]}" --first-budget "${FIRST_BUDGET:-160}" \
  --budget "${BUDGET:-120}" --out /tmp/concurrent --results "$OUT/results.jsonl" "$@" 2>&1 \
  | grep --line-buffered -v -i -E "warn|warp" | tee "$OUT/concurrent.log"
echo "concurrent_runs rc ${PIPESTATUS[0]}" | tee -a "$OUT/concurrent.log"
tar czf "$OUT/concurrent_runs.tgz" -C /tmp --exclude=checkpoints concurrent
