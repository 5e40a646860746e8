"""Experiment: the quick scale's imitation column over 3 seeds with a larger validation set (model selection)."""
import sys, time
from pathlib import Path
from boxstep_brax.plan import load_plan
from eval.scales import get_scale
from eval.train_runs import train_group
from train.config import TrainConfig
vsize = int(sys.argv[1]); out = Path(sys.argv[2])
scale = get_scale("quick")
plan = load_plan(Path("/tmp/quick3b/plan.npz"))
group = []
for seed in range(3):
  cfg = TrainConfig.create(**{**scale["train"], **scale["imitation"], "validation_size": vsize}, mode="guided", seed=seed)
  group.append(("guided_imitation", cfg, out / f"guided_imitation_s{seed}"))
t = time.time()
train_group(plan, group, no_progress=True)
print("train wall", time.time() - t, flush=True)
