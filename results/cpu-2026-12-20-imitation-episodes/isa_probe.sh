#!/usr/bin/env bash
# Session 37: the first DAgger iteration of arm a, seed 0 (its config as run_ab.sh ran it; imitation.jsonl gets
# each iteration's row as it ends), under a given XLA CPU maximum ISA ("" for XLA's default), stopped
# (SIGKILL) once the iteration is logged. From the repository root with the venv active, after run_ab.sh has written
# OUT/config_a_s0.json:
#   bash results/cpu-2026-12-20-imitation-episodes/isa_probe.sh OUT ""        # and again with SSE4_2
out=${1:?usage: isa_probe.sh OUT ISA}
isa=$2
run=$out/isa_${isa:-default}
[ -e "$run" ] && { echo "isa_probe.sh: $run exists; not overwriting it" >&2; exit 1; }
flags=""
[ -n "$isa" ] && flags="--xla_cpu_max_isa=$isa"
XLA_FLAGS="$flags" python -m boxstep.cli train --plan plans/box_step.npz --out "$run" --no-progress \
  --config "$out/config_a_s0.json" > "$run.log" 2>&1 &
pid=$!
while kill -0 $pid 2>/dev/null; do
  [ -s "$run/imitation.jsonl" ] && { kill -KILL $pid; break; }
  sleep 2
done
echo "isa ${isa:-default}: $(cat "$run/imitation.jsonl")"
