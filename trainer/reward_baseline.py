"""A per-scenario baseline for the training reward: the reward relative to the fixed weights' on the same scenario.

Why. On the vehicle scenarios the return of an episode is decided mostly by what the weights do not decide:
whether the goal window is reachable, whether the traffic leaves room, how long the episode is. The fixed
weights' returns on the 50 training files span -41,500 .. +1,300 (standard deviation 6,900), and uniformly
random weight actions move an episode's return by -14 .. +290 on the first four of them (one weight at a time
to its bound changes the outcome of 3 of 49 files). With one critic for all scenarios and observations that do not name the scenario, the advantage of
an action is mostly the scenario's luck, and the policy gradient is noise: 150,000 steps of LSTM-ResB left
``rollout/ep_rew_mean`` flat and the validation reward where the untrained policy started (README, "What the
training runs showed").

What. ``FixedWeightsBaseline`` wraps one ``MhhtofEnv``. The first time an episode starts on a scenario, it runs
one episode of the fixed weights on it (the zero action: the weights stay at their defaults, exactly
``FixedWeightPolicy``) and keeps that episode's rewards b_0 .. b_{m-1}. Every training episode on the scenario
is then paid

    r'_k = r_k - b_k                       (b_k = 0 for k >= m)
    and, on the step n - 1 that ends it, also - gamma * sum_{k >= n} gamma^(k - n) b_k

so that its discounted return is G - G_fixed (gamma: the PPO discount): zero for a policy that does what the
fixed weights do, positive exactly when it does better on this scenario. What is subtracted in all, discounted,
is G_fixed whatever the policy does and whenever its episode ends, a constant of the scenario: the objective
changes by a constant per scenario and the expected policy gradient not at all (a baseline in the REINFORCE
sense, folded into the reward so that the critic and GAE see it); what changes is the variance the critic
has to explain. (Without the remainder an episode that ends before the fixed one would skip the rest of the
baseline, and ending early would pay or cost by itself.) The undiscounted sum, which the Monitor logs, is
R - R_fixed up to that discounting of the remainder. The environment is deterministic for a given scenario
(the scenario, the planner and the ego model have no noise), so one fixed-weights episode per scenario is its
baseline.

Cost: one extra episode per training scenario, once per environment process (the vehicle's 50 files: 13 s
in all; the pedestrian's 450 generated scenes: about one extra episode in eight of a 150,000-step run).

What it does not change: the environment, its reward definition (trainer/reward.py), the evaluation and the
model selection, which use the raw reward on the validation scenarios (trainer/validation.py); the step info
gains ``reward_raw`` (r_k) and ``reward_baseline`` (what was subtracted). The Monitor outside this wrapper logs
the shifted return, so ``rollout/ep_rew_mean`` reads directly as "better than the fixed weights" (> 0) or worse.

Measured (README, "What the training runs showed"): on the vehicle, with and without more gradient steps, less
exploration noise and a zero start, the baseline does not make LSTM-ResB beat the fixed weights on the
validation files in 150,000 steps; what the policy learns is the dense part of the reward (a lower cost at the
default weights on 40 of its 49 training files), while a few terminal flips decide the return. Off by default.

Selected by ``TrainConfig.reward_baseline`` ("none" or "fixed"; ``mhhtof train --reward-baseline fixed``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from mhhtof.trainer.train_config import REWARD_BASELINES


class FixedWeightsBaseline(gym.Wrapper):
    """Pays ``r - b``: the reward less the fixed weights' reward at the same step of the same scenario
    (module docstring). ``baselines`` (per scenario name, the fixed episode's rewards) fills on first use."""

    def __init__(self, env: gym.Env, gamma: float = 0.99) -> None:
        super().__init__(env)
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {gamma!r}")
        self.gamma = float(gamma)
        self.baselines: dict[str, np.ndarray] = {}
        self._current: np.ndarray = np.zeros(0)
        self._k = 0

    def _fixed_rewards(self, name: str) -> np.ndarray:
        """The rewards of one fixed-weights episode on scenario ``name`` (run on the wrapped env)."""
        env = self.env
        env.reset(options={"scenario": name})
        zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
        rewards = []
        while True:
            _, reward, terminated, truncated, _ = env.step(zero)
            rewards.append(float(reward))
            if terminated or truncated:
                return np.asarray(rewards, dtype=np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        name = info["scenario"]
        if name not in self.baselines:
            self.baselines[name] = self._fixed_rewards(name)
            # the same scenario again, afresh: the scenario's start does not depend on what ran before
            obs, info = self.env.reset(options={"scenario": name})
        self._current = self.baselines[name]
        self._k = 0
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        fixed, k = self._current, self._k
        baseline = float(fixed[k]) if k < fixed.shape[0] else 0.0
        if (terminated or truncated) and k + 1 < fixed.shape[0]:
            rest = fixed[k + 1:]
            baseline += self.gamma * float(np.dot(rest, self.gamma ** np.arange(rest.shape[0])))
        self._k = k + 1
        info["reward_raw"] = float(reward)
        info["reward_baseline"] = baseline
        return obs, float(reward) - baseline, terminated, truncated, info


def wrap_reward(env: gym.Env, baseline: str, gamma: float = 0.99) -> gym.Env:
    """``env`` with the training reward's baseline ``baseline`` (one of REWARD_BASELINES; gamma: the PPO
    discount)."""
    if baseline == "none":
        return env
    if baseline == "fixed":
        return FixedWeightsBaseline(env, gamma)
    raise ValueError(f"reward baseline must be one of {REWARD_BASELINES}, got {baseline!r}")


__all__ = ["FixedWeightsBaseline", "REWARD_BASELINES", "wrap_reward"]
