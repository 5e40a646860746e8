#!/usr/bin/env bash
# The A/B of this directory: the quick scale's imitation start (Table 3's fifth column, eval/scales.py) with
# arm a: 32 DAgger episodes an iteration and 64 validation states (the quick scale's own), and
# arm b: 128 and 256; seeds 0-2, one epoch of guided APG after the start (the start is what is evaluated),
# each start evaluated on 256 G1 episodes of 750 control steps (seed 0: the same states for every run).
# Run from the repository root with the venv active:  bash results/cpu-2026-12-20-imitation-episodes/run_ab.sh OUT
# (it was run as two invocations, seed 0 of both arms and then seeds 1-2, into /tmp/ab).
out=${1:?usage: run_ab.sh OUT_DIR}
mkdir -p "$out"
python -c "import json; from eval.scales import get_scale; s = get_scale('quick'); print(json.dumps({**s['train'], **s['imitation']}))" \
  > "$out/quick_imitation.json" || exit
for arm in "a 32 64 0" "b 128 256 0" "a 32 64 1" "a 32 64 2" "b 128 256 1" "b 128 256 2"; do
  read -r name eps val seed <<< "$arm"
  tag=${name}_s$seed
  [ -e "$out/run_$tag" ] && { echo "run_ab.sh: $out/run_$tag exists; not overwriting it" >&2; exit 1; }
  s=$(date +%s)
  python -m boxstep.cli train --mode guided --plan plans/box_step.npz --out "$out/run_$tag" --no-progress \
    --config "$out/quick_imitation.json" --set epochs=1 --set imitation_episodes=$eps --set validation_size=$val \
    --set seed=$seed > "$out/train_$tag.log" 2>&1
  echo "train $tag rc $? $(( $(date +%s) - s )) s" >> "$out/times.log"
  python -m boxstep.cli eval --run "$out/run_$tag" --checkpoint start --episodes 256 --json "$out/eval_$tag.json" \
    > "$out/eval_$tag.log" 2>&1
  echo "eval $tag rc $?" >> "$out/times.log"
done
