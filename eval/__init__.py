"""Evaluation: policy rollouts from checkpoints, the plan-tracking baselines, Table 3, figures and video.

`eval.rollout` and `eval.baselines` are pure JAX (a scan over control steps, vmapped over episodes);
`eval.evaluate` restores a run's policy and measures it; `eval.cli` is `boxstep eval`; `eval.reproduce`
is `boxstep reproduce` (plan → train → baselines → evaluate → Table 3, figures, video).
"""
