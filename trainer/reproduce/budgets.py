"""The named budgets of ``mhhtof reproduce``: how long each run trains, how often it is evaluated, which variants,
profiles and how many seeds a sweep has, and what the smoke budget shrinks to finish in minutes.

    budget  steps/run   eval every  variants                                   seeds  profiles          runs
    smoke         512          256  lstm-resb, ppo-mlp                             3  vehicle, pedestrian  12
    small     150,000       20,000  lstm-resb, ppo-mlp, frenetix-rl                3  vehicle, pedestrian  18
    full    2,000,000       20,000  lstm-resb, lstm8, resb, ppo-mlp, frenetix-rl   3  vehicle, pedestrian  30

* ``smoke`` is a test of the pipeline, not of learning: 512 steps in 128-step rollouts (4 updates of 2
  epochs, 64-step minibatches), episodes capped at 30 cycles, the first 4 training and 2 validation scenarios
  of each profile, the environments in the learner's process (no worker processes to start), 8 generated
  pedestrian training scenarios. Its numbers mean nothing; it runs end to end in a few minutes on 2 cores.
* ``small`` fits two working days on the 2-core development machine: 18 runs x 150,000 steps = 2.7 M steps at
  the ~100-150 steps/s `mhhtof bench train` measured there with 2 environments (README, Results) is 5-7.5 h of
  vehicle runs; a pedestrian run takes about twice as long (its validation evaluation of 45 generated scenes
  alone is 2-5 min, 8 of them per run). It trains with gamma 0.99 instead of Table 5's 0.80: with 0.80 the
  return's horizon is ~5 cycles, the goal (+) and timeout (-8000) rewards come 100-300 cycles later, and a
  vehicle policy trained so drifted lambda_AE and lambda_VO to 0 and fell from 50 % to 30 % validation goals in
  60,000 steps (README, "What the first training runs showed"). ``full`` keeps Table 5 as the paper ran it. The paper's
  LSTM-ResB against its PPO baseline, and the Frenetix-RL baseline; lstm8 and resb (the ablation) are left to
  ``full`` or ``--variants``.
* ``full`` is the paper's: every variant of SPEC §10, 2 M steps per run (the paper trains "more than 10^6
  steps" and reports convergence steps up to 1.56 M, Table 6), Table 5's PPO settings, the trainer's defaults
  otherwise (checkpoints every 50,000 steps, early stop after 10 evaluations without a new best, not before
  100,000 steps). Weeks on 2 cores: a cluster job (``--ray-address``).

``small`` and ``full`` train with the trainer's defaults (Table 5, 2 environments in worker processes, the
default scenario sets of trainer/training_data.py); only ``smoke`` overrides settings, listed in its fields.
``--variants``, ``--profiles`` and ``--seeds`` replace a budget's choice on the command line.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from mhhtof.trainer.train_config import PROFILES


@dataclass(frozen=True)
class Budget:
    """One named budget (module docstring). Settings are the trainer's own (TrainConfig, PPOConfig,
    EnvConfig field names), applied with ``with_overrides`` semantics."""

    name: str
    steps: int
    """Environment steps per run [env steps]."""
    eval_every_steps: int
    """Validation evaluation every this many steps [env steps]."""
    variants: tuple[str, ...]
    seeds: int
    """Seeds 0 .. seeds-1 of every variant and profile [-]."""
    profiles: tuple[str, ...] = PROFILES
    description: str = ""
    train_settings: dict[str, Any] = field(default_factory=dict)
    """TrainConfig fields besides steps, eval interval, variant, profile and seed."""
    ppo_settings: dict[str, Any] = field(default_factory=dict)
    """PPOConfig fields that differ from Table 5."""
    env_settings: dict[str, Any] = field(default_factory=dict)
    """EnvConfig fields that differ from the profile's defaults (``EnvConfig.for_profile``)."""
    max_train_scenarios: int | None = None
    """Use only the first this many default training scenarios of a profile (None: all) [-]."""
    max_val_scenarios: int | None = None
    """Use only the first this many default validation scenarios of a profile (None: all) [-]."""
    max_test_scenarios: int | None = None
    """Use only the first this many pedestrian test scenarios (``sweep.held_out``; None: all 45) [-]."""

    def __post_init__(self) -> None:
        if self.steps < 1 or self.eval_every_steps < 1:
            raise ValueError(f"Budget {self.name}: steps and eval_every_steps must be >= 1")
        if self.seeds < 1:
            raise ValueError(f"Budget {self.name}: seeds must be >= 1, got {self.seeds}")
        if not self.variants:
            raise ValueError(f"Budget {self.name}: no variants")
        unknown = [p for p in self.profiles if p not in PROFILES]
        if unknown or not self.profiles:
            raise ValueError(f"Budget {self.name}: profiles must be some of {PROFILES}, got {self.profiles}")
        for name in ("max_train_scenarios", "max_val_scenarios", "max_test_scenarios"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"Budget {self.name}: {name} must be None or >= 1, got {value}")

    def with_choices(self, variants: tuple[str, ...] | None = None, profiles: tuple[str, ...] | None = None,
                     seeds: int | None = None) -> "Budget":
        """The budget with the command line's --variants / --profiles / --seeds (None: keep)."""
        changes: dict[str, Any] = {}
        if variants:
            changes["variants"] = tuple(variants)
        if profiles:
            changes["profiles"] = tuple(profiles)
        if seeds is not None:
            changes["seeds"] = seeds
        return replace(self, **changes) if changes else self

    def as_record(self) -> dict[str, Any]:
        return {"name": self.name, "steps": self.steps, "eval_every_steps": self.eval_every_steps,
                "variants": list(self.variants), "seeds": self.seeds, "profiles": list(self.profiles),
                "train_settings": dict(self.train_settings), "ppo_settings": dict(self.ppo_settings),
                "env_settings": dict(self.env_settings), "max_train_scenarios": self.max_train_scenarios,
                "max_val_scenarios": self.max_val_scenarios, "max_test_scenarios": self.max_test_scenarios,
                "description": self.description}


BUDGETS: dict[str, Budget] = {b.name: b for b in (
    Budget("smoke", steps=512, eval_every_steps=256, variants=("lstm-resb", "ppo-mlp"), seeds=3,
           description="pipeline test: tiny rollouts, 30-cycle episodes, 4 training / 2 validation scenarios "
                       "per profile, 2 pedestrian test scenarios; the numbers mean nothing",
           train_settings={"vec_env": "dummy", "checkpoint_every_steps": 256, "early_stop_patience_evals": 0,
                           "pedestrian_train_scenarios": 8},
           ppo_settings={"rollout_steps": 128, "batch_size": 64, "n_epochs": 2},
           env_settings={"max_episode_steps": 30}, max_train_scenarios=4, max_val_scenarios=2,
           max_test_scenarios=2),
    Budget("small", steps=150_000, eval_every_steps=20_000, variants=("lstm-resb", "ppo-mlp", "frenetix-rl"),
           seeds=3, description="two working days on 2 cores: the paper's LSTM-ResB against its PPO baseline and "
                                "the Frenetix-RL baseline, 150,000 steps each, gamma 0.99 (Table 5's 0.80 cannot "
                                "see the goal; budgets.py)",
           ppo_settings={"gamma": 0.99}),
    Budget("full", steps=2_000_000, eval_every_steps=20_000,
           variants=("lstm-resb", "lstm8", "resb", "ppo-mlp", "frenetix-rl"), seeds=3,
           description="the paper's budget: every SPEC §10 variant, 2 M steps each (a cluster job)"),
)}


def get_budget(name: str) -> Budget:
    if name not in BUDGETS:
        raise ValueError(f"unknown budget {name!r}; choose one of {', '.join(BUDGETS)}")
    return BUDGETS[name]


__all__ = ["Budget", "BUDGETS", "get_budget"]
