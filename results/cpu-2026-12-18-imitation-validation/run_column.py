"""The quick scale's fifth column (guided from the imitation start) over seeds 0-2 with another validation set
size, trained as `boxstep reproduce --set validation_size=N` trains it: the same configs (eval.reproduce.apply_sets
and run_configs), one compiled trainer for the three seeds (eval.train_runs.train_group).

  JAX_ENABLE_X64=1 python run_column.py VALIDATION_SIZE PLAN OUT_DIR
"""
import sys
import time
from pathlib import Path

from boxstep_brax.plan import load_plan
from eval.reproduce import apply_sets, run_configs
from eval.scales import get_scale
from eval.train_runs import train_group

validation_size, plan_path, out = int(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
scale = apply_sets(get_scale("quick", seeds=3), [f"validation_size={validation_size}"])
group = [(kind, config, out / f"{kind}_s{seed}") for (kind, seed), config in run_configs(scale).items()
         if kind == "guided_imitation"]
start = time.perf_counter()
train_group(load_plan(plan_path), group, no_progress=True)
print(f"train wall {time.perf_counter() - start:.1f} s", flush=True)
