"""Typed, frozen configuration of a training run: the PPO settings (paper Table 5) and the run's own settings.

Table 5 gives the learning rate, clip range, gamma, GAE lambda, "batch size" B = 2352, 5 epochs and the entropy
coefficient. It gives no rollout length. 2352 = 16 x 147: Frenetix-RL, which the paper builds on, trains with
``n_steps: 147, batch_size: 2352`` (its ``hyperparams/ppo2.yml``), 147 being the T-junction episode length of the
paper's Table 7, so with 16 parallel environments one rollout is 2352 steps and one minibatch is the whole
rollout. We keep that meaning whatever the number of environments: ``rollout_steps`` = 2352 environment steps
per update (``n_steps = ceil(rollout_steps / n_envs)`` per environment) and ``batch_size`` = 2352, one full-batch
gradient step per epoch. The settings Table 5 leaves out are SB3's defaults (value coefficient 0.5, gradient
norm 0.5, advantage normalisation, orthogonal initialisation, state-independent log std starting at 0).

Rewards. VecNormalize scales the rewards by a running std of the discounted return (``normalize_reward``): the
task rewards reach -10000 (SPEC §9) and ``max_grad_norm`` clips the global norm of actor and critic gradients
together, so unscaled value-loss gradients would shrink the actor's step to nothing. The clip on the normalised
reward is set so high (``reward_clip``) that a collision stays worse than a failure, which is worse than a late
arrival. Evaluation always reports the environment's raw reward.
"""

from __future__ import annotations

import math
import types
import typing
from dataclasses import dataclass, fields, replace
from typing import Any

#: TrainConfig.reward_baseline values (trainer/reward_baseline.py).
REWARD_BASELINES = ("none", "fixed")

PROFILES: tuple[str, ...] = ("vehicle", "pedestrian")
VEC_ENV_KINDS: tuple[str, ...] = ("local-first", "subproc", "dummy")


@dataclass(frozen=True)
class PPOConfig:
    """PPO settings; the defaults are the paper's Table 5 (module docstring for what it leaves out)."""

    learning_rate: float = 3e-4
    """l, Adam learning rate (constant) [-]."""
    clip_range: float = 0.1
    """epsilon, PPO clipping parameter [-]."""
    gamma: float = 0.80
    """Discount factor [-]."""
    gae_lambda: float = 0.97
    """GAE lambda [-]."""
    batch_size: int = 2352
    """B, minibatch size of the gradient steps [env steps] (capped at the rollout)."""
    rollout_steps: int = 2352
    """Environment steps collected per update, all environments together [env steps]."""
    n_epochs: int = 5
    """N^E, passes over each rollout [-]."""
    ent_coef: float = 0.01
    """c_2, entropy coefficient [-]."""
    vf_coef: float = 0.5
    """c_1, value-loss coefficient (SB3 default; not in Table 5) [-]."""
    max_grad_norm: float = 0.5
    """Global gradient-norm clip (SB3 default) [-]."""
    normalize_advantage: bool = True
    """Normalise advantages per minibatch (SB3 default)."""
    target_kl: float | None = None
    """Stop an update's epochs early beyond this approximate KL (None: never; SB3 default) [-]."""
    log_std_init: float = 0.0
    """Initial log std of the Gaussian action distribution (SB3 default) [-]."""
    ortho_init: bool = True
    """Orthogonal initialisation of the linear layers (SB3 default)."""
    zero_action_init: bool = False
    """Start the actor's output layer (the action mean) at zero, so that the untrained policy's deterministic
    action is 0: the fixed weights. The action is a step of the weights (runtime/weights.py), so a small
    non-zero mean integrates over an episode: with SB3's orthogonal init (gain 0.01) the untrained LSTM-ResB's
    weights drift far enough to turn USA_Peach-4_8's late arrival into a timeout before any training (mean
    vehicle validation reward -4,148 against the fixed weights' -3,206). Applied once, to a fresh model (variants.build_model)."""

    def __post_init__(self) -> None:
        for name in ("learning_rate", "clip_range", "vf_coef", "max_grad_norm"):
            _positive(self, name)
        for name in ("gamma", "gae_lambda"):
            value = getattr(self, name)
            if not (_is_number(value) and 0.0 < value <= 1.0):
                raise ValueError(f"PPOConfig.{name} must be in (0, 1], got {value!r}")
        for name in ("batch_size", "rollout_steps", "n_epochs"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ValueError(f"PPOConfig.{name} must be an int >= 1, got {value!r}")
        if self.batch_size < 2:
            raise ValueError("PPOConfig.batch_size must be >= 2 (advantage normalisation needs two samples)")
        if not (_is_number(self.ent_coef) and self.ent_coef >= 0.0):
            raise ValueError(f"PPOConfig.ent_coef must be a number >= 0, got {self.ent_coef!r}")
        if self.target_kl is not None:
            _positive(self, "target_kl")
        if not isinstance(self.zero_action_init, bool):
            raise ValueError(f"PPOConfig.zero_action_init must be a bool, got {self.zero_action_init!r}")
        if not _is_number(self.log_std_init):
            raise ValueError(f"PPOConfig.log_std_init must be a finite number, got {self.log_std_init!r}")

    def n_steps(self, n_envs: int) -> int:
        """Steps per environment per rollout [env steps]."""
        return max(2, math.ceil(self.rollout_steps / n_envs))

    def minibatch_size(self, n_envs: int) -> int:
        """The minibatch SB3 is given: ``batch_size`` capped at the rollout (no truncated minibatch warning)."""
        return min(self.batch_size, self.n_steps(n_envs) * n_envs)


@dataclass(frozen=True)
class TrainConfig:
    """One training run. ``total_steps`` counts environment steps of all environments together."""

    variant: str = "lstm-resb"
    """Policy variant (trainer/variants.py, SPEC §10)."""
    profile: str = "pedestrian"
    """Ego profile: vehicle or pedestrian (SPEC §1)."""
    total_steps: int = 1_000_000
    """Environment steps to train for, in total (a resumed run counts from its checkpoint) [env steps]."""
    seed: int = 0
    """Seed of torch, numpy, the action space and environment k (seed + k)."""
    n_envs: int = 2
    """Parallel training environments [-]."""
    vec_env: str = "local-first"
    """local-first: environment 0 in the learner's process, each other one in a worker process that polls for
    its next command before it sleeps (trainer/vec_env.py; the same steps as subproc, faster on a machine with
    few cores); subproc: SB3's SubprocVecEnv, one worker process per environment; dummy: all in this process
    (each environment builds its own MhhtofEnv from its factory, in the process it runs in)."""
    eval_every_steps: int = 20_000
    """Deterministic evaluation on the validation scenarios every this many steps [env steps]."""
    eval_max_scenarios: int | None = None
    """Evaluate on at most this many validation scenarios (the first ones; None: all) [-]."""
    eval_max_episode_steps: int | None = None
    """Cap each evaluation episode at this many cycles (None: the EnvConfig's max_episode_steps) [cycles]."""
    checkpoint_every_steps: int = 50_000
    """Save a resumable checkpoint every this many steps [env steps]."""
    keep_checkpoints: int = 3
    """Keep the newest this many checkpoints (older ones are deleted) [-]."""
    early_stop_patience_evals: int = 10
    """Stop after this many evaluations without a new best mean reward (0: never stop early) [-]."""
    early_stop_min_delta: float = 1.0
    """A new best must beat the old by more than this [reward]."""
    early_stop_min_steps: int = 100_000
    """No early stop before this many steps [env steps]."""
    normalize_obs: bool = True
    """VecNormalize observation normalisation (running mean/std, saved with the model)."""
    normalize_reward: bool = True
    """VecNormalize reward scaling for the updates (module docstring); evaluation reports raw rewards."""
    clip_obs: float = 10.0
    """Clip of the normalised observation [std]."""
    reward_clip: float = 1000.0
    """Clip of the normalised reward [std] (high on purpose: module docstring)."""
    val_fraction: float = 0.2
    """Share of ``../shared/scenarios`` files that are validation (env.split_of, by file-name hash) [-]."""
    pedestrian_train_scenarios: int = 450
    """Generated pedestrian training scenarios, spread evenly over the generator's families (450: 50 for each
    of the nine) [-]."""
    pedestrian_train_seed_start: int = 1000
    """First generator seed of the pedestrian training set (validation uses seeds below it) [-]."""
    pedestrian_val_seeds: int = 5
    """Generator seeds 0 .. n-1 of every family are the pedestrian validation set (0 and 1 of the original four
    families are bundled) [-]."""
    shard_train_scenarios: bool = True
    """Give each training environment its own slice of the training files (each loads fewer worlds)."""
    reward_baseline: str = "none"
    """Per-scenario baseline of the training reward (trainer/reward_baseline.py): "none" (the reward as it is) or
    "fixed" (the reward less the fixed weights' reward at the same step of the same scenario: the discounted
    return becomes G - G_fixed). Training only: evaluation and model selection use the raw reward."""
    torch_threads: int = 1
    """torch threads of the learner (the environments have the other cores) [-]."""
    device: str = "cpu"
    """torch device (the networks are tiny; CPU is faster than a GPU round trip)."""

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise ValueError(f"TrainConfig.profile must be one of {PROFILES}, got {self.profile!r}")
        if self.vec_env not in VEC_ENV_KINDS:
            raise ValueError(f"TrainConfig.vec_env must be one of {VEC_ENV_KINDS}, got {self.vec_env!r}")
        for name in ("total_steps", "n_envs", "eval_every_steps", "checkpoint_every_steps", "keep_checkpoints",
                     "pedestrian_train_scenarios", "torch_threads"):
            _int_at_least(self, name, 1)
        for name in ("seed", "early_stop_patience_evals", "early_stop_min_steps", "pedestrian_train_seed_start",
                     "pedestrian_val_seeds"):
            _int_at_least(self, name, 0)
        for name in ("eval_max_scenarios", "eval_max_episode_steps"):
            if getattr(self, name) is not None:
                _int_at_least(self, name, 1)
        for name in ("clip_obs", "reward_clip"):
            _positive(self, name)
        if not (_is_number(self.early_stop_min_delta) and self.early_stop_min_delta >= 0.0):
            raise ValueError(f"TrainConfig.early_stop_min_delta must be >= 0, got {self.early_stop_min_delta!r}")
        if not (_is_number(self.val_fraction) and 0.0 < self.val_fraction < 1.0):
            raise ValueError(f"TrainConfig.val_fraction must be in (0, 1), got {self.val_fraction!r}")
        if self.pedestrian_val_seeds > self.pedestrian_train_seed_start:
            raise ValueError("TrainConfig: validation seeds 0..pedestrian_val_seeds-1 must stay below "
                             f"pedestrian_train_seed_start ({self.pedestrian_train_seed_start})")
        if self.reward_baseline not in REWARD_BASELINES:
            raise ValueError(f"TrainConfig.reward_baseline must be one of {REWARD_BASELINES}, "
                             f"got {self.reward_baseline!r}")
        if self.seed + self.n_envs >= 2**31:
            raise ValueError("TrainConfig.seed + n_envs must stay below 2**31")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _positive(config: Any, name: str) -> None:
    value = getattr(config, name)
    if not (_is_number(value) and value > 0.0):
        raise ValueError(f"{type(config).__name__}.{name} must be a number > 0, got {value!r}")


def _int_at_least(config: Any, name: str, low: int) -> None:
    value = getattr(config, name)
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= low):
        raise ValueError(f"{type(config).__name__}.{name} must be an int >= {low}, got {value!r}")


def _parse_field(cls: type, name: str, text: str) -> Any:
    """``text`` as the type of field ``name`` of dataclass ``cls`` (int, float, bool, str, or None-able)."""
    hints = typing.get_type_hints(cls)
    if name not in hints:
        raise ValueError(f"{cls.__name__} has no setting {name!r}; settings: "
                         + ", ".join(f.name for f in fields(cls)))
    hint = hints[name]
    args = typing.get_args(hint)
    optional = type(None) in args
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        hint = next(a for a in args if a is not type(None))
    low = text.strip().lower()
    if optional and low in ("none", "null", ""):
        return None
    if hint is bool:
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"{cls.__name__}.{name}: expected true/false, got {text!r}")
    try:
        if hint is int:
            return int(text.replace("_", ""))
        if hint is float:
            return float(text)
    except ValueError:
        raise ValueError(f"{cls.__name__}.{name}: expected a {hint.__name__}, got {text!r}") from None
    return text


def with_overrides(config: Any, assignments: list[str] | tuple[str, ...]) -> Any:
    """A copy of a config dataclass with ``KEY=VALUE`` assignments applied (typed by the fields)."""
    changes: dict[str, Any] = {}
    for item in assignments:
        if "=" not in item:
            raise ValueError(f"expected KEY=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        changes[key.strip()] = _parse_field(type(config), key.strip(), value)
    return replace(config, **changes) if changes else config


def config_from_dict(cls: type, data: dict[str, Any]) -> Any:
    """A config dataclass from its ``asdict`` form (unknown keys are refused: a run folder from a newer
    version must not be resumed silently with other settings)."""
    names = {f.name for f in fields(cls)}
    unknown = set(data) - names
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown settings {sorted(unknown)}")
    return cls(**data)


__all__ = ["PPOConfig", "TrainConfig", "PROFILES", "REWARD_BASELINES", "VEC_ENV_KINDS", "with_overrides",
           "config_from_dict"]
