"""A picklable recipe for one training environment, so that each SubprocVecEnv worker builds its own.

A MhhtofEnv holds commonroad-drivability-checker objects (pycrcc) and a Numba planner; neither pickles, so the
environment is never sent to a worker: the worker receives this small frozen recipe and calls it. The env is
wrapped in SB3's ``Monitor`` (episode return and length of the raw reward, before VecNormalize) inside the
worker. The environment's tuning values are the run's ``EnvConfig`` (trainer/env_config.py; frozen, pickles),
which the run folder saves.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

from mhhtof.trainer.env_config import EnvConfig


@dataclass(frozen=True)
class EnvFactory:
    """Builds ``Monitor(MhhtofEnv(files, profile=..., env_config=..., split="all", seed=...))`` when called
    (with the reward baseline's wrapper between the two when ``reward_baseline`` is not "none")."""

    files: tuple[str, ...]
    """Scenario files of this environment (absolute paths)."""
    profile: str
    """vehicle or pedestrian."""
    seed: int | None = None
    """Seed of the environment's first reset (scenario choice)."""
    env_config: EnvConfig | None = None
    """The environment's tuning values (None: EnvConfig.for_profile(profile))."""
    monitor: bool = True
    """Wrap in SB3's Monitor (episode statistics for the logs)."""
    reward_baseline: str = "none"
    """The training reward's per-scenario baseline (trainer/reward_baseline.py): "none" or "fixed" (the reward
    relative to the fixed weights' on the same scenario). Inside the Monitor, which then logs the shifted
    return."""
    reward_baseline_gamma: float = 0.99
    """The discount the baseline's end-of-episode remainder is brought back with (the PPO gamma)."""

    def make_env(self):
        """The bare MhhtofEnv (no Monitor)."""
        from mhhtof.trainer.env import MhhtofEnv

        with warnings.catch_warnings():
            # an unloadable scenario is skipped with a RuntimeWarning; load_errors keeps the reasons
            warnings.simplefilter("ignore", RuntimeWarning)
            return MhhtofEnv([Path(f) for f in self.files], profile=self.profile, env_config=self.env_config,
                             split="all", seed=self.seed)

    def __call__(self):
        from mhhtof.trainer.reward_baseline import wrap_reward

        env = wrap_reward(self.make_env(), self.reward_baseline, self.reward_baseline_gamma)
        if not self.monitor:
            return env
        from stable_baselines3.common.monitor import Monitor
        return Monitor(env)


__all__ = ["EnvFactory"]
