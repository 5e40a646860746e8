#!/usr/bin/env bash
# Where the epoch's batch is drawn (TrainConfig.batch_draw_device), on a GPU host of the workplace's device tool,
# in one call: the DAgger rollout alone on the host's CPU (bench/probes/dagger_rollout_flags.py), one paper-scale
# `boxstep train` process with the batch drawn on the CPU ("cpu") and one with it drawn on the GPU ("training"),
# each by bench/concurrent_runs.py --procs $PROCS (default 1; its epoch times per kind; PROCS='1 2' adds two
# processes at once, whose host draws and GPU updates may overlap), and last, if PROBE_GPU_S > 0 seconds are left
# to it, the rollout alone on the GPU.
# Here, first: bash bench/device_wheels.sh, and plans/box_step.npz. Then one device call, carrying .whl and
# plans/box_step.npz:  [BUDGET=140] [PROBE_CPU=1] [DRAW='cpu training'] [PROCS=1] [PROBE_GPU_S=90] bash bench/gpu_draw_device.sh
# Measured on 2026-12-22 (one H100, the defaults): results/gpu-h100-2026-12-22-draw-device.
# $OUT receives gpu.txt, draw_device.log, results.jsonl (rows to append to bench/results.jsonl) and draw_device.tgz.
set -o pipefail
source bench/device_setup.sh
export JAX_ENABLE_X64=1
rm -rf /tmp/draw_device && mkdir -p /tmp/draw_device
{
  if [ "${PROBE_CPU:-1}" = 1 ]; then
    echo "## the DAgger rollout on the host's CPU ($(nproc) cores)"
    JAX_PLATFORMS=cpu python3 bench/probes/dagger_rollout_flags.py --seeds 1 3 --results "$OUT/results.jsonl"
  fi
  for where in ${DRAW:-cpu training}; do
    echo "## one training process, batch_draw_device=$where"
    python3 bench/concurrent_runs.py --plan plans/box_step.npz --procs ${PROCS:-1} --first-budget "${BUDGET:-140}" \
      --set "batch_draw_device=$where" --out "/tmp/draw_device/$where" --results "$OUT/results.jsonl"
    tar czf "$OUT/draw_device.tgz" -C /tmp --exclude=checkpoints draw_device
  done
  if [ "${PROBE_GPU_S:-90}" -gt 0 ]; then
    echo "## the DAgger rollout on the GPU"
    timeout "${PROBE_GPU_S:-90}" python3 bench/probes/dagger_rollout_flags.py --seeds 1 3 --results "$OUT/results.jsonl"
  fi
} 2>&1 | grep --line-buffered -v -i -E "warn|warp" | tee "$OUT/draw_device.log"
