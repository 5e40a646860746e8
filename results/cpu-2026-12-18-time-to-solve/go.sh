#!/usr/bin/env bash
# Time to solve of the imitation start: from before `boxstep train` to its `start` checkpoint (the directory
# Orbax renames into place when the checkpoint is complete), then the run stopped and that checkpoint evaluated.
#   bash go.sh CONFIG PLAN OUT_DIR      (e.g. config_overrides.json plans/box_step.npz /tmp/tts64)
config=$1 plan=$2 out=$3
mkdir -p "$out"
start=$(date +%s.%N)
boxstep train --mode guided --plan "$plan" --out "$out/run" --no-progress --config "$config" > "$out/train.log" 2>&1 &
pid=$!
while [ ! -d "$out/run/checkpoints/start/0" ] && kill -0 $pid 2>/dev/null; do sleep 0.5; done
ck=$(stat -c %.Y "$out/run/checkpoints/start/0") || exit
kill -INT $pid; wait $pid
python3 -c "print('to start checkpoint', $ck - $start)" | tee "$out/tts.txt"
boxstep eval --run "$out/run" --checkpoint start --episodes 16 --json "$out/eval_start.json" > "$out/eval.log" 2>&1
