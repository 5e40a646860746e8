#!/usr/bin/env bash
# One device call of a longer GPU experiment: train one mode (continuing a run carried from the last call, if
# there is one), evaluate its best and latest checkpoints, and pack what the next call needs.
#
# Here, first: bash bench/device_wheels.sh (mujoco and our extra dependencies at the venv's versions)
# Then a device call carrying .whl and .gpu_carry (made by unpacking the last call's files, see below):
#   [TRAIN_TIMEOUT_S=480] [PLAN_SEED=S | PLAN=FILE [TASK=FILE]] [INIT_FROM=RUN] [ENV_BENCH_S=SECONDS] \
#   [CHECKPOINTS='start best latest'] \
#   bash bench/gpu_train.sh MODE NAME TIME_BUDGET_S EPISODES [KEY=VALUE ...]
# It trains `boxstep train --mode MODE --out runs/NAME` at the paper scale's settings plus the KEY=VALUE
# overrides, for TIME_BUDGET_S seconds (compilation included), then `boxstep eval` on EPISODES G1 states.
# $OUT receives (at most 8 files come back): gpu.txt, train.log, eval_best.json, eval_latest.json,
# NAME.tgz (the run directory) and jax_cache.tgz (the persistent compilation cache). Put the last two into
# .gpu_carry/ (ignored by git) and the next call with the same NAME resumes the run and skips the compiles
# its cache holds (same card kind and jax version only). PLAN (a carried plan file) replaces planning, and
# TASK (a task spec JSON) is the task that plan was made for if it is not the built-in one (`boxstep train
# --task`); INIT_FROM (a carried run directory) starts a new run from that run's best policy (`boxstep train
# --init-from`). Status: run end to end (and resumed) on CPU with tiny overrides, on H100s (2026-12-15 and
# -16: results/gpu-h100-2026-12-16*, with PLAN and INIT_FROM) and on an H200 with TASK (2026-12-16, cut off
# before its evaluations: results/cpu-2026-12-16-finger-friction); CHECKPOINTS and the start checkpoint's time
# from the train command's start on an H200 (2026-12-20, results/gpu-h200-2026-12-20-time-to-solve, two calls, the
# second resuming the first) and an H100 (2026-12-21, results/gpu-h100-2026-12-21-time-to-solve). Give TRAIN_TIMEOUT_S room below the call's limit (`run` may grant less than asked when little device time
# is left) for packing and evaluating.
set -o pipefail
mode=$1 name=$2 budget=$3 episodes=$4
shift 4
source bench/device_setup.sh
mkdir -p runs
[ -f .gpu_carry/jax_cache.tgz ] && tar xzf .gpu_carry/jax_cache.tgz -C /tmp/jax_cache
resume=()
if [ -f ".gpu_carry/$name.tgz" ]; then
  tar xzf ".gpu_carry/$name.tgz" -C runs && resume=(--resume)
elif [ -n "$INIT_FROM" ]; then
  resume=(--init-from "$INIT_FROM")
fi
plan=${PLAN:-plans/box_step.npz}
# The paper scale's training settings, as eval/scales.py holds them, then the overrides: checkpoints more
# often than the paper scale's every 100 epochs, as one call trains a few hundred.
python3 -c "import json; from eval.scales import get_scale; print(json.dumps(get_scale('paper')['train']))" \
  > /tmp/paper_train.json || exit
read -r scale_seed plan_tries < <(python3 -c "from eval.scales import get_scale; s = get_scale('paper'); \
print(s['plan_seed'], s['plan_tries'])") || exit
plan_seed=${PLAN_SEED:-$scale_seed}
task=()
[ -n "$TASK" ] && task=(--task "$TASK")
sets=(--config /tmp/paper_train.json --set checkpoint_every=25 --set "time_budget_s=$budget")
for kv in "$@"; do sets+=(--set "$kv"); done
[ -f "$plan" ] || python3 -m boxstep.cli plan --seed "$plan_seed" --tries "$plan_tries" --out "$plan" | tail -2
start=$(date +%s)
# grep --line-buffered: a call killed at its limit keeps the log up to the kill (on 2026-12-21 one lost all
# of it in grep's buffer).
timeout -s INT "${TRAIN_TIMEOUT_S:-480}" python3 -m boxstep.cli train --mode "$mode" --plan "$plan" --out "runs/$name" --no-progress \
  "${task[@]}" "${sets[@]}" "${resume[@]}" 2>&1 | grep --line-buffered -v -i -E "warn|warp" | tee "$OUT/train.log"
echo "train rc ${PIPESTATUS[0]}, $(( $(date +%s) - start )) s" | tee -a "$OUT/train.log"
# Packed before the evaluations: a call cut off at its device-time limit still returns what it had under $OUT,
# and the run is what the next call needs (2026-12-16: an H200 call lost its run to evaluations past the limit).
tar czf "$OUT/$name.tgz" -C runs "$name"
tar czf "$OUT/jax_cache.tgz" -C /tmp/jax_cache .
# A run with an imitation start (imitation_iterations > 0): when its start checkpoint was written, from the
# run's creation (time-to-solve, issue 8), and its evaluation too.
cks=(best latest)
if [ -d "runs/$name/checkpoints/start" ]; then
  cks=(start best latest)
  ck_time=$(stat -c %Y "runs/$name/checkpoints/start")
  # Resumed, the run was unpacked from the last call's files: its times are the unpacking's, not the run's.
  [ "${resume[0]}" != --resume ] && echo "start checkpoint $(( ck_time - $(stat -c %Y "runs/$name/config.json") )) s" \
    "after the run began, $(( ck_time - start )) s after the train command began" | tee -a "$OUT/train.log"
fi
[ -n "$CHECKPOINTS" ] && read -r -a cks <<< "$CHECKPOINTS"  # e.g. CHECKPOINTS=start, when device time is short
for ck in "${cks[@]}"; do
  python3 -m boxstep.cli eval --run "runs/$name" --checkpoint $ck --episodes "$episodes" \
    --json "$OUT/eval_$ck.json" 2>&1 | grep -v -i -E "warn|warp" | tail -6 | tee -a "$OUT/train.log"
done
echo "all $(( $(date +%s) - start )) s" | tee -a "$OUT/train.log"
if [ -n "$ENV_BENCH_S" ]; then  # the env throughput benchmark too (issue 8), in what time is left
  (cd bench && timeout "$ENV_BENCH_S" python3 env_bench.py --batch 4096 --steps 50 --solver-iterations 6 \
    && cp results.jsonl "$OUT/bench_results.jsonl") 2>&1 | grep -v -i -E "warn|warp" | tail -8 | tee -a "$OUT/train.log"
fi
ls -la "$OUT"
