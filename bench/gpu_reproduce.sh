#!/usr/bin/env bash
# The paper-scale reproduction on a GPU host of the workplace's device tool (JAX+CUDA there, no brax/mujoco), over
# as many calls as it takes: each call trains for STOP_AFTER_S seconds (`boxstep reproduce --stop-after`: the runs in
# order, each until it finishes or the time is up, so a call spends one start, a restore and a compile, rather than
# one per column), and packs the whole results directory for the next call; the call that finishes the last run
# evaluates every run and writes Table 3 and the figures.
# Here, first: bash bench/device_wheels.sh (mujoco and our extra dependencies at the venv's versions), and the last
# call's paper_gpu.tgz in .gpu_carry/ when the machine is a fresh one (one committed under results/, e.g. the
# finished run's, from which a call only evaluates and draws again:
#   mkdir -p .gpu_carry && cp results/gpu-h100-2026-12-25-paper/paper_gpu.tgz .gpu_carry/
# then move results/ out of the tree for the call: the working tree travels, up to 64 MiB). Then a device call,
# carrying .whl and .gpu_carry, with its timeout ~70 s over TIMEOUT_S (the wheels' install before, the packing after):
#   [SCALE=paper] [SEEDS=3] [JOBS=2] bash bench/gpu_reproduce.sh [STOP_AFTER_S] [TIMEOUT_S]
# TIMEOUT_S sends the reproduce a Ctrl-C (each run saves its last epoch) if it is still going, as it can be after
# STOP_AFTER_S: the deadline bounds the epochs, not an imitation start begun before it (one begins only with 90 s
# more left than another seed's start took, the first with 90 s), nor the evaluations. On
# 2026-12-22 a Ctrl-C that came just after an imitation start had not landed 40 s later (a compile does not stop
# for it, presumably), when the call's limit killed the packing: leave TIMEOUT_S that margin.
# Each column's seeds train as one program (`--seeds-together`, its default on a GPU), the batch drawn on the host's
# CPU (`batch_draw_device=auto`): 1.73 s a three-seed epoch, ~1.9 s more at each validation, on an H100
# (2026-12-22, results/gpu-h100-2026-12-22-paper-partial). JOBS puts that many training processes on the card
# (`--jobs`): with two (the default), guided and unguided trained at once at 2.76 s an epoch each, 1.26x the epochs
# an hour of one process (ibid., session 50); with the draw on the GPU, four took turns on it and gained nothing
# (bench/concurrent_runs.py, 2026-12-21: 1.02x on an H200). A warm machine keeps runs/paper_gpu
# and the compilation cache between calls; a fresh one starts from .gpu_carry/paper_gpu.tgz (and
# .gpu_carry/jax_cache.tgz) if they are there, else from the plan.
set -o pipefail
stop_after=${1:-440}
limit=${2:-520}
source bench/device_setup.sh
mkdir -p runs
[ -f .gpu_carry/jax_cache.tgz ] && [ -z "$(ls -A /tmp/jax_cache)" ] && tar xzf .gpu_carry/jax_cache.tgz -C /tmp/jax_cache
[ ! -f runs/paper_gpu/plan.npz ] && [ -f .gpu_carry/paper_gpu.tgz ] && tar xzf .gpu_carry/paper_gpu.tgz -C runs
resume=()
[ -f runs/paper_gpu/plan.npz ] && resume=(--resume)
start=$(date +%s)
# grep --line-buffered: a call killed at its limit keeps the log up to the kill (on 2026-12-21 one lost all
# of it in grep's buffer).
timeout -s INT "$limit" python3 -m boxstep.cli reproduce --scale "${SCALE:-paper}" --seeds "${SEEDS:-3}" --jobs "${JOBS:-2}" \
  --stop-after "$stop_after" --no-progress --out runs/paper_gpu "${resume[@]}" 2>&1 \
  | grep --line-buffered -v -i -E "warn|warp" | tee "$OUT/reproduce.log"
echo "reproduce rc ${PIPESTATUS[0]}, $(( $(date +%s) - start )) s" | tee -a "$OUT/reproduce.log"
cp runs/paper_gpu/{table3.md,table3.json,reproduce.json} "$OUT"/ 2>/dev/null
# The whole directory (the runs' checkpoints are a few hundred kB each): what the next call, or a fresh machine,
# resumes from.
tar czf "$OUT/paper_gpu.tgz" -C runs paper_gpu
# The compilation cache only when asked (PACK_CACHE=1): it can be larger than what a call brings back.
[ -n "$PACK_CACHE" ] && tar czf "$OUT/jax_cache.tgz" -C /tmp/jax_cache .
ls -la "$OUT"
