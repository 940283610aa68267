"""SB3 callbacks of ``mhhtof train``: periodic evaluation, best model, early stop, checkpoints, progress bar.

``RunCallback`` owns the run's bookkeeping (``RunState``): every ``eval_every_steps`` it runs the validation
episodes (trainer/validation.py), appends the series and rewrites eval.csv/eval.json, keeps the best model
(highest mean validation reward; the first evaluation is the first best), counts evaluations without a new best
for early stopping, and every ``checkpoint_every_steps`` writes a resumable checkpoint (model, VecNormalize
statistics, RunState). Step counts are SB3's ``num_timesteps`` (all environments together), so they continue
across a resume.
"""

from __future__ import annotations

import math
import shutil
import sys
from dataclasses import asdict, dataclass, field
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from mhhtof.trainer.run_folder import RunPaths, save_model, write_json, write_series
from mhhtof.trainer.train_config import TrainConfig
from mhhtof.trainer.validation import ValidationResult, Validator


@dataclass
class RunState:
    """What a resumed run needs besides the model: the series and the early-stop bookkeeping."""

    evaluations: list[dict[str, Any]] = field(default_factory=list)
    best_mean_reward: float | None = None
    best_step: int | None = None
    evals_without_improvement: int = 0
    next_eval_step: int = 0
    next_checkpoint_step: int = 0
    stopped_early: bool = False
    stop_reason: str = ""

    @classmethod
    def from_record(cls, data: dict[str, Any]) -> "RunState":
        return cls(**data)

    @property
    def last_eval_step(self) -> int | None:
        return self.evaluations[-1]["step"] if self.evaluations else None


class RunCallback(BaseCallback):
    """Evaluation, best model, early stop and checkpoints (module docstring)."""

    def __init__(self, config: TrainConfig, paths: RunPaths, validator: Validator, state: RunState,
                 progress: "ProgressCallback | None" = None) -> None:
        super().__init__(verbose=0)
        self.config = config
        self.paths = paths
        self.validator = validator
        self.state = state
        self.progress = progress

    # -------------------------------------------------------------------------------------------- SB3 hooks
    def _on_training_start(self) -> None:
        st = self.state
        if st.next_eval_step <= self.num_timesteps:
            st.next_eval_step = _next_multiple(self.num_timesteps, self.config.eval_every_steps)
        if st.next_checkpoint_step <= self.num_timesteps:
            st.next_checkpoint_step = _next_multiple(self.num_timesteps, self.config.checkpoint_every_steps)

    def _on_step(self) -> bool:
        keep_going = True
        if self.num_timesteps >= self.state.next_eval_step:
            keep_going = self.evaluate()
            self.state.next_eval_step = _next_multiple(self.num_timesteps, self.config.eval_every_steps)
        if self.num_timesteps >= self.state.next_checkpoint_step or not keep_going:
            self.checkpoint()
            self.state.next_checkpoint_step = _next_multiple(self.num_timesteps,
                                                             self.config.checkpoint_every_steps)
        return keep_going

    # -------------------------------------------------------------------------------------------- actions
    def vec_normalize(self):
        return self.model.get_vec_normalize_env()

    def evaluate(self) -> bool:
        """One evaluation; False when early stopping says stop."""
        vn = self.vec_normalize()
        result = self.validator.run(self.model, None if vn is None else vn.normalize_obs, self.model.num_timesteps)
        self.record(result)
        return not self.state.stopped_early

    def record(self, result: ValidationResult) -> None:
        cfg, st = self.config, self.state
        st.evaluations.append(result.record())
        write_series(self.paths, st.evaluations)
        reward = result.mean_reward
        if st.best_mean_reward is None or reward > st.best_mean_reward + cfg.early_stop_min_delta:
            st.best_mean_reward, st.best_step = reward, result.step
            st.evals_without_improvement = 0
            save_model(self.paths.best, self.model, self.vec_normalize())
            write_json(self.paths.best / "eval.json", result.record())
        else:
            st.evals_without_improvement += 1
        if (cfg.early_stop_patience_evals > 0 and st.evals_without_improvement >= cfg.early_stop_patience_evals
                and result.step >= cfg.early_stop_min_steps):
            st.stopped_early = True
            st.stop_reason = (f"no new best mean validation reward (> {st.best_mean_reward:.1f} + "
                              f"{cfg.early_stop_min_delta}) in {st.evals_without_improvement} evaluations")
        for key, value in result.row().items():
            if key != "step" and isinstance(value, (int, float)) and math.isfinite(value):
                self.logger.record(f"eval/{key}", value)
        if self.progress is not None:
            self.progress.show_eval(result, best=st.best_step == result.step)

    def checkpoint(self) -> None:
        step = self.model.num_timesteps
        folder = self.paths.checkpoint(step)
        save_model(folder, self.model, self.vec_normalize())
        write_json(folder / "state.json", {"step": step, "run_state": asdict(self.state)})
        for _, old in self.paths.list_checkpoints()[:-self.config.keep_checkpoints]:
            shutil.rmtree(old, ignore_errors=True)


class ProgressCallback(BaseCallback):
    """A tqdm bar over the run's steps: steps/s, and the latest evaluation in the postfix."""

    def __init__(self, total_steps: int, enabled: bool = True) -> None:
        super().__init__(verbose=0)
        self.total_steps = total_steps
        self.enabled = enabled
        self._bar = None
        self._postfix = ""

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=self.total_steps, initial=self.num_timesteps, unit="step", unit_scale=True,
                         desc="train", file=sys.stderr, dynamic_ncols=True, smoothing=0.05,
                         disable=not self.enabled or None)
        self._seen = self.num_timesteps
        if self._postfix:
            self._bar.set_postfix_str(self._postfix)

    def _on_step(self) -> bool:
        if self._bar is not None:
            self._bar.update(self.num_timesteps - self._seen)
            self._seen = self.num_timesteps
        return True

    def show_eval(self, result: ValidationResult, best: bool) -> None:
        self._postfix = (f"eval@{result.step}: R {result.mean_reward:.0f}, goal {100 * result.goal_rate:.0f} %, "
                         f"coll {100 * result.collision_rate:.0f} %{' *best' if best else ''}")
        if self._bar is not None:
            self._bar.set_postfix_str(self._postfix)
        if self.enabled:
            _write_line(f"[eval] step {result.step}: mean reward {result.mean_reward:.1f} ± "
                        f"{result.std_reward:.1f}, length {result.mean_length:.1f}, goals "
                        f"{100 * result.goal_rate:.0f} %, collisions {100 * result.collision_rate:.0f} %, "
                        f"cost@λ0 {result.mean_cost_default:.4g} ({result.wall_s:.1f} s)"
                        f"{'  [new best]' if best else ''}")

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _write_line(text: str) -> None:
    from tqdm import tqdm
    tqdm.write(text, file=sys.stderr)


def _next_multiple(step: int, every: int) -> int:
    """The first multiple of ``every`` above ``step``."""
    return (step // every + 1) * every


__all__ = ["RunCallback", "ProgressCallback", "RunState"]
