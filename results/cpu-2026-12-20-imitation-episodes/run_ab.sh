#!/usr/bin/env bash
# The A/B of this directory: the quick scale's imitation start (Table 3's fifth column, eval/scales.py) with
# arm a: 32 DAgger episodes an iteration and 64 validation states (the quick scale's own), and
# arm b: 128 and 256, and (session 36) the two crossed arms that separate them, c: 128 and 64, d: 32 and 256;
# seeds 0-2, one epoch of guided APG after the start (the start is what is evaluated),
# each start evaluated on 256 G1 episodes of 750 control steps (seed 0: the same states for every run).
# Each run's config is the one `boxstep reproduce --scale quick --seeds 3 --set epochs=1 --set imitation_episodes=E
# --set validation_size=V` gives its imitation column (eval.reproduce.apply_sets and run_configs; the committed runs'
# config.json files were checked equal to these).
# Run from the repository root with the venv active:
#   bash results/cpu-2026-12-20-imitation-episodes/run_ab.sh OUT [TAG ...]   (TAG: ARM_sSEED; default a and b's six runs)
# (session 36, on another machine: run_ab.sh /tmp/ab2 d_s0 c_s0 d_s1 d_s2 c_s1 c_s2, then a and b again:
# run_ab.sh /tmp/ab3 a_s0 and run_ab.sh /tmp/ab3 b_s0 a_s1 b_s1 a_s2 b_s2)
# (it was run as two invocations, seed 0 of both arms and then seeds 1-2, into /tmp/ab, from a version of this
# script that merged the scale's settings itself and set the seed with --set: the same configs).
out=${1:?usage: run_ab.sh OUT_DIR [TAG ...]}
shift
tags=("$@")
[ ${#tags[@]} -eq 0 ] && tags=(a_s0 b_s0 a_s1 a_s2 b_s1 b_s2)
mkdir -p "$out"
for arm in "a 32 64" "b 128 256" "c 128 64" "d 32 256"; do
  read -r name eps val <<< "$arm"
  python - "$out" "$name" "$eps" "$val" <<'PY' || exit
import sys
from pathlib import Path
from eval.reproduce import apply_sets, run_configs
from eval.scales import get_scale
out, name, eps, val = sys.argv[1:]
scale = apply_sets(get_scale("quick", seeds=3), ["epochs=1", f"imitation_episodes={eps}", f"validation_size={val}"])
for (kind, seed), config in run_configs(scale).items():
  if kind == "guided_imitation":
    Path(out, f"config_{name}_s{seed}.json").write_text(config.model_dump_json(indent=2))
PY
done
for tag in "${tags[@]}"; do
  [ -f "$out/config_$tag.json" ] || { echo "run_ab.sh: no arm and seed $tag (arms a-d, seeds 0-2)" >&2; exit 1; }
  [ -e "$out/run_$tag" ] && { echo "run_ab.sh: $out/run_$tag exists; not overwriting it" >&2; exit 1; }
  s=$(date +%s)
  python -m boxstep.cli train --plan plans/box_step.npz --out "$out/run_$tag" --no-progress \
    --config "$out/config_$tag.json" > "$out/train_$tag.log" 2>&1
  echo "train $tag rc $? $(( $(date +%s) - s )) s" >> "$out/times.log"
  s=$(date +%s)
  python -m boxstep.cli eval --run "$out/run_$tag" --checkpoint start --episodes 256 --json "$out/eval_$tag.json" \
    > "$out/eval_$tag.log" 2>&1
  echo "eval $tag rc $? $(( $(date +%s) - s )) s" >> "$out/times.log"
done
