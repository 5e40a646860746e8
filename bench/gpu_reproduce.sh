#!/usr/bin/env bash
# The paper-scale reproduction on a GPU host of the workplace's device tool (JAX+CUDA there, no brax/mujoco), over
# as many calls as it takes: each call trains every run for TIME_BUDGET_S more seconds, evaluates, writes Table 3
# and packs the whole results directory for the next call.
# Here, first: bash bench/device_wheels.sh (mujoco and our extra dependencies at the venv's versions)
# Then a device call, carrying .whl (and .gpu_carry, made by unpacking the last call's paper_gpu.tgz there, when the
# machine is a fresh one):  [SCALE=paper] [SEEDS=3] [JOBS=1] bash bench/gpu_reproduce.sh [TIME_BUDGET_S] [TIMEOUT_S]
# Each column's seeds train as one program (`boxstep reproduce --seeds-together`, its default on a GPU). JOBS > 1
# puts that many training processes on the card (`--jobs`); they take turns on it and gain nothing
# (bench/concurrent_runs.py, 2026-12-21: 1.02× on an H200 with four). A warm machine keeps
# runs/paper_gpu and the compilation cache between calls; a fresh one starts from .gpu_carry/paper_gpu.tgz (and
# .gpu_carry/jax_cache.tgz) if they are there, else from the plan. TIME_BUDGET_S
# counts from a run's first epoch (after its imitation start, for that column) and includes the compiles, so give
# TIMEOUT_S room for the imitation and the evaluations. One epoch with its compilation took ~110 s per trainer on
# an H100 (2026-12-15: 227 s for both modes, results/gpu-h100-2026-12-15/reproduce.log).
set -o pipefail
budget=${1:-200}
limit=${2:-540}
source bench/device_setup.sh
mkdir -p runs
[ -f .gpu_carry/jax_cache.tgz ] && [ -z "$(ls -A /tmp/jax_cache)" ] && tar xzf .gpu_carry/jax_cache.tgz -C /tmp/jax_cache
[ ! -f runs/paper_gpu/plan.npz ] && [ -f .gpu_carry/paper_gpu.tgz ] && tar xzf .gpu_carry/paper_gpu.tgz -C runs
resume=()
[ -f runs/paper_gpu/plan.npz ] && resume=(--resume)
start=$(date +%s)
# grep --line-buffered: a call killed at its limit keeps the log up to the kill (on 2026-12-21 one lost all
# of it in grep's buffer).
timeout -s INT "$limit" python3 -m boxstep.cli reproduce --scale "${SCALE:-paper}" --seeds "${SEEDS:-3}" --jobs "${JOBS:-1}" \
  --set "time_budget_s=$budget" --no-progress --out runs/paper_gpu "${resume[@]}" 2>&1 \
  | grep --line-buffered -v -i -E "warn|warp" | tee "$OUT/reproduce.log"
echo "reproduce rc ${PIPESTATUS[0]}, $(( $(date +%s) - start )) s" | tee -a "$OUT/reproduce.log"
cp runs/paper_gpu/{table3.md,table3.json,reproduce.json} "$OUT"/ 2>/dev/null
# The whole directory (the runs' checkpoints are a few hundred kB each): what the next call, or a fresh machine,
# resumes from.
tar czf "$OUT/paper_gpu.tgz" -C runs paper_gpu
# The compilation cache only when asked (PACK_CACHE=1): it can be larger than what a call brings back.
[ -n "$PACK_CACHE" ] && tar czf "$OUT/jax_cache.tgz" -C /tmp/jax_cache .
ls -la "$OUT"
