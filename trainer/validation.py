"""Periodic deterministic evaluation of a model during training: one episode per validation scenario.

The learner's process keeps one plain MhhtofEnv over the validation files (never a training file) and runs
scenario 0, 1, ... in order (``reset(options={"scenario": i})``), the policy's mean action
(``deterministic=True``), the recurrent state reset at each episode start, the observation normalised with the
training VecNormalize statistics as they are at that moment (``normalize_obs``; no update from validation
data). Rewards are the environment's raw rewards (no VecNormalize scaling), so the series is comparable across
runs and with the fixed-weight planner.

Per episode: return, length, goal reached, collision, end reason, cycles without a feasible trajectory
(NO_FEASIBLE), and the mean over the other cycles of the chosen trajectory's stage-2 cost at the DEFAULT
weights, lambda_0 . phi (issue 9: the cost under the current weights is no comparable figure, since a policy
could lower it by shrinking lambda).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from mhhtof.trainer.env_factory import EnvFactory


@dataclass(frozen=True)
class EpisodeResult:
    scenario: str
    reward: float
    """Return of the raw reward [reward]."""
    length: int
    """Cycles [-]."""
    goal_reached: bool
    collision: bool
    reason: str
    no_feasible_cycles: int
    """Cycles whose plan status was NO_FEASIBLE or an error [-]."""
    mean_cost_default: float
    """Mean lambda_0 . phi over the cycles with a trajectory (NaN when none) [cost]."""


@dataclass(frozen=True)
class ValidationResult:
    """One evaluation of the series."""

    step: int
    """Training steps when it ran [env steps]."""
    episodes: tuple[EpisodeResult, ...]
    wall_s: float = 0.0
    """Seconds the evaluation took."""
    extra: dict[str, Any] = field(default_factory=dict)

    def _values(self, name: str) -> np.ndarray:
        return np.array([getattr(e, name) for e in self.episodes], dtype=np.float64)

    @property
    def mean_reward(self) -> float:
        return float(self._values("reward").mean())

    @property
    def std_reward(self) -> float:
        return float(self._values("reward").std())

    @property
    def mean_length(self) -> float:
        return float(self._values("length").mean())

    @property
    def goal_rate(self) -> float:
        return float(self._values("goal_reached").mean())

    @property
    def collision_rate(self) -> float:
        return float(self._values("collision").mean())

    @property
    def mean_cost_default(self) -> float:
        costs = self._values("mean_cost_default")
        costs = costs[np.isfinite(costs)]
        return float(costs.mean()) if costs.size else math.nan

    def row(self) -> dict[str, Any]:
        """The flat record of the evaluation series (eval.csv)."""
        return {"step": self.step, "mean_reward": self.mean_reward, "std_reward": self.std_reward,
                "mean_length": self.mean_length, "goal_rate": self.goal_rate,
                "collision_rate": self.collision_rate, "mean_cost_default": self.mean_cost_default,
                "episodes": len(self.episodes), "wall_s": self.wall_s}

    def record(self) -> dict[str, Any]:
        """The row plus the episodes (eval.json)."""
        return {**self.row(), "per_scenario": [asdict(e) for e in self.episodes]}


class Validator:
    """Runs the deterministic validation episodes (module docstring)."""

    def __init__(self, factory: EnvFactory, max_scenarios: int | None = None) -> None:
        self._factory = factory
        self._max_scenarios = max_scenarios
        self._env = None

    @property
    def env(self):
        if self._env is None:
            self._env = self._factory.make_env()
        return self._env

    @property
    def scenario_names(self) -> list[str]:
        names = self.env.scenario_names
        return names[:self._max_scenarios] if self._max_scenarios else names

    def run(self, model: Any, normalize_obs: Callable[[np.ndarray], np.ndarray] | None, step: int) -> ValidationResult:
        t0 = time.perf_counter()
        episodes = tuple(self.episode(model, normalize_obs, i) for i in range(len(self.scenario_names)))
        return ValidationResult(step=int(step), episodes=episodes, wall_s=time.perf_counter() - t0)

    def episode(self, model: Any, normalize_obs: Callable[[np.ndarray], np.ndarray] | None,
                index: int) -> EpisodeResult:
        env = self.env
        lambda0 = env.config.lambda_default_array()
        obs, info = env.reset(options={"scenario": index})
        state = None
        start = np.ones(1, dtype=bool)
        total, length, no_feasible = 0.0, 0, 0
        costs: list[float] = []
        while True:
            x = obs[None, :] if normalize_obs is None else normalize_obs(obs[None, :])
            action, state = model.predict(x, state=state, episode_start=start, deterministic=True)
            start[:] = False
            obs, reward, terminated, truncated, info = env.step(action[0])
            total += float(reward)
            length += 1
            status = info["status"]
            if status is None or status < 0:
                no_feasible += 1
            else:
                cost = float(np.dot(lambda0, info["phi"]))
                if math.isfinite(cost):
                    costs.append(cost)
            if terminated or truncated:
                break
        return EpisodeResult(scenario=info["scenario"], reward=total, length=length,
                             goal_reached=bool(info["goal_reached"]), collision=bool(info["collision"]),
                             reason=str(info["reason"]), no_feasible_cycles=no_feasible,
                             mean_cost_default=float(np.mean(costs)) if costs else math.nan)

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None


__all__ = ["EpisodeResult", "ValidationResult", "Validator"]
