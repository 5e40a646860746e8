"""jax.checkpoint on each control step of the training rollout (TrainConfig.remat_steps). In a file of its own so
that pytest-xdist's per-file split runs its two compiles beside test_train.py's, not after them."""

import jax
import numpy as np

from plans import step_plan
from train import checkpoints
from train.config import TrainConfig
from train.trainer import Trainer

REMAT_RUN = dict(batch_size=4, horizon=3, epochs=5, validation_size=4, solver_iterations=1)


def test_remat_steps_gives_the_same_gradient_from_less_stored_memory(tmp_path):
  plan = step_plan()
  # One solver iteration and three steps keep the two compiles short; the rematerialisation does not depend
  # on what the step computes.
  results = {}
  with jax.enable_x64(True):
    for remat in (False, True):
      trainer = Trainer(plan, TrainConfig(**dict(REMAT_RUN, remat_steps=remat)))
      state = trainer.init_state()
      grad = jax.jit(jax.vmap(jax.value_and_grad(trainer._episode_loss, has_aux=True), in_axes=(None, None, 0)))
      compiled = grad.lower(state.params, state.normalizer, trainer.validation_states).compile()
      (losses, _), grads = compiled(state.params, state.normalizer, trainer.validation_states)
      results[remat] = (np.asarray(losses), jax.tree_util.tree_map(np.asarray, grads),
                        compiled.memory_analysis().temp_size_in_bytes)
  (loss, grads, temp), (loss_r, grads_r, temp_r) = results[False], results[True]
  # The same operations, fused differently by XLA: equal to rounding.
  np.testing.assert_allclose(loss_r, loss, rtol=1e-12)
  jax.tree_util.tree_map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-12), grads_r, grads)
  assert max(np.abs(g).max() for g in jax.tree_util.tree_leaves(grads)) > 0
  assert temp_r < temp, (temp_r, temp)
  # How the gradient is computed is no part of what a run computes: a resume may switch it.
  config = TrainConfig(**REMAT_RUN)
  checkpoints.RunDirectory(tmp_path / "r", config, plan)
  switched = config.model_copy(update={"remat_steps": not config.remat_steps})
  checkpoints.RunDirectory(tmp_path / "r", switched, plan, resume=True)
  assert "remat_steps" in config.epoch_settings()  # but it is another compiled epoch
  # On by default; a run saved before the setting existed stored its forward pass, and reads as such.
  saved = config.model_dump()
  del saved["remat_steps"]
  assert config.remat_steps and TrainConfig.saved(saved).remat_steps is False
