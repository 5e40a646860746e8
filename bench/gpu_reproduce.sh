#!/usr/bin/env bash
# The paper-scale reproduction on a GPU host of the workplace's device tool (JAX+CUDA there, no brax/mujoco).
# Here, first: bash bench/device_wheels.sh (mujoco and our extra dependencies at the venv's versions)
# Then one device call, carrying .whl:  bash bench/gpu_reproduce.sh [TIME_BUDGET_S_PER_MODE] [TIMEOUT_S]
# Outputs land in $OUT (table, figures, log). One epoch with its compilation took ~110 s per trainer on an
# H100 (2026-12-15: 227 s for both modes, results/gpu-h100-2026-12-15/reproduce.log),
# so a time budget of less than ~150 s per mode trains next to nothing.
set -o pipefail
budget=${1:-200}
limit=${2:-540}
source bench/device_setup.sh
start=$(date +%s)
# grep --line-buffered: a call killed at its limit keeps the log up to the kill (on 2026-12-21 one lost all
# of it in grep's buffer).
timeout -s INT "$limit" python3 -m boxstep.cli reproduce --scale paper --seeds 1 --set "time_budget_s=$budget" \
  --no-progress --out "$OUT/paper_gpu" 2>&1 | grep --line-buffered -v -i -E "warn|warp" | tee "$OUT/reproduce.log"
echo "reproduce rc ${PIPESTATUS[0]}, $(( $(date +%s) - start )) s" | tee -a "$OUT/reproduce.log"
# Fewer files come back than a run writes: the table and the JSON summaries first.
cp "$OUT"/paper_gpu/{table3.md,table3.json,reproduce.json} "$OUT"/ 2>/dev/null
tar czf "$OUT/paper_gpu_eval.tgz" -C "$OUT/paper_gpu" eval 2>/dev/null
rm -rf "$OUT/paper_gpu/runs" "$OUT/paper_gpu/eval"
