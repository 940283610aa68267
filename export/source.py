"""What an export starts from: a trained SB3 model, its observation statistics and its provenance.

``load_source(RUN_DIR | CHECKPOINT)`` reads a run folder of `mhhtof train` (its ``best/`` model by default, or
``final``), a model folder inside one (``best/``, ``final/``, ``checkpoints/step_N/``) or a ``model.zip``; the
profile, seed, weight bounds and git commit come from the run's ``config.json``. This is the trainer's side:
the run folder is our own output, and its ``vecnormalize.pkl`` is unpickled here (never on the device).

``fresh_source(variant, ...)`` builds an untrained model of a variant in memory (SB3's own initialisation) with
optional observation statistics, for the parity tests and `mhhtof bench policy` when no run is given.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from mhhtof.runtime.weights import DELTA_FRACTION


@dataclass
class ExportSource:
    """A model to export and the facts its metadata records (runtime/policy_metadata.py)."""

    model: Any
    """The SB3 model (PPO or RecurrentPPO); its ``policy`` is exported."""
    vec_normalize: Any | None
    """Its VecNormalize (statistics only) or None."""
    variant: str
    profile: str
    seed: int
    training_steps: int
    source_run: str
    """The run folder ("" for an in-memory model)."""
    source_model: str
    """The model inside it: best, final, checkpoints/step_N (or a description of an in-memory model)."""
    lambda_min: tuple[float, ...]
    lambda_max: tuple[float, ...]
    lambda_default: tuple[float, ...]
    git_commit: str = ""
    extra: dict[str, str] = field(default_factory=dict)
    """Further provenance written as mhhtof.<key> metadata (e.g. obs_config)."""

    @property
    def obs_dim(self) -> int:
        return int(self.model.observation_space.shape[0])

    @property
    def lambda_delta(self) -> tuple[float, ...]:
        return tuple(DELTA_FRACTION * (hi - lo) for lo, hi in zip(self.lambda_min, self.lambda_max))

    def trained_policy(self):
        """The trainer's torch policy of this model (the parity reference): SB3 ``predict`` on the
        VecNormalize-normalised observation, deterministic, recurrent state carried."""
        from mhhtof.trainer.trained_policy import TrainedPolicy

        return TrainedPolicy(self.model, self.vec_normalize, name=self.source_model, variant=self.variant)


def _lambdas(record: dict[str, Any], profile: str) -> tuple[tuple[float, ...], ...]:
    planner = (record.get("env") or {}).get("planner_config") or {}
    if all(k in planner for k in ("lambda_min", "lambda_max", "lambda_default")):
        return tuple(tuple(float(v) for v in planner[k]) for k in ("lambda_min", "lambda_max", "lambda_default"))
    from mhhtof.runtime.config import PlannerConfig

    config = PlannerConfig.for_profile(profile)
    return tuple(tuple(float(v) for v in getattr(config, k)) for k in ("lambda_min", "lambda_max", "lambda_default"))


def load_source(path: Path | str, which: str = "best") -> ExportSource:
    """The model of a run folder, model folder or model.zip (module docstring); ValueError when unusable."""
    import json

    from mhhtof.trainer.run_folder import RunPaths, read_json
    from mhhtof.trainer.trained_policy import TrainedPolicy

    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such run folder or checkpoint")
    if which not in ("best", "final"):
        raise ValueError(f"which must be best or final, got {which!r}")
    try:
        policy = TrainedPolicy.load(path, which=which)
    except ValueError:
        raise
    except Exception as error:  # a damaged model.zip: SB3 raises whatever its zip/torch loading raises
        raise ValueError(f"{path}: the model cannot be loaded: {type(error).__name__}: {error}") from None
    run = policy.run_dir
    record = read_json(RunPaths(run).config)
    profile = record["profile"]
    lambda_min, lambda_max, lambda_default = _lambdas(record, profile)
    env_config = record.get("env_config") or {}
    paper_obs = bool(env_config.get("paper_obs", False))
    expected_obs = 15 if paper_obs else 21
    if policy.obs_dim != expected_obs:
        raise ValueError(f"{path}: the model takes {policy.obs_dim} observations but the run's env_config "
                         f"(paper_obs={paper_obs}) gives {expected_obs}")
    extra = {}
    obs_config = (record.get("env") or {}).get("obs_config")
    if obs_config is not None:
        extra["obs_config"] = json.dumps(obs_config, sort_keys=True)
    return ExportSource(
        model=policy.model, vec_normalize=policy.vec_normalize, variant=policy.variant, profile=profile,
        seed=int(record["seed"]), training_steps=int(policy.model.num_timesteps),
        source_run=str(run.resolve()), source_model=str(policy.model_dir.resolve().relative_to(run.resolve())),
        lambda_min=lambda_min, lambda_max=lambda_max, lambda_default=lambda_default,
        git_commit=str((record.get("git") or {}).get("commit") or ""), extra=extra)


class _SpacesEnv(gym.Env):
    """A gymnasium env with the MhhtofEnv's spaces and nothing else: SB3 reads the spaces to build a model."""

    def __init__(self, obs_dim: int) -> None:
        from mhhtof.runtime.observation import OBS_BOUND

        self.observation_space = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (6,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        return np.zeros(self.observation_space.shape, np.float32), {}

    def step(self, action):
        return np.zeros(self.observation_space.shape, np.float32), 0.0, False, False, {}


def fresh_source(variant: str, profile: str = "pedestrian", obs_dim: int = 21, seed: int = 0,
                 obs_mean: np.ndarray | None = None, obs_var: np.ndarray | None = None,
                 clip_obs: float = 10.0) -> ExportSource:
    """An untrained model of ``variant`` (SB3's initialisation, seeded) and, when ``obs_mean``/``obs_var`` are
    given, a VecNormalize holding them (else one with mean 0, var 1)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.trainer.train_config import PPOConfig
    from mhhtof.trainer.variants import build_model, get_variant

    spec = get_variant(variant)
    venv = VecNormalize(DummyVecEnv([lambda: _SpacesEnv(obs_dim)]), norm_obs=True, norm_reward=False,
                        clip_obs=clip_obs)
    if obs_mean is not None:
        venv.obs_rms.mean = np.asarray(obs_mean, dtype=np.float64).copy()
    if obs_var is not None:
        venv.obs_rms.var = np.asarray(obs_var, dtype=np.float64).copy()
    model = build_model(spec, venv, PPOConfig(rollout_steps=64, batch_size=32), seed=seed, n_envs=1)
    config = PlannerConfig.for_profile(profile)
    return ExportSource(
        model=model, vec_normalize=venv, variant=spec.name, profile=profile, seed=seed, training_steps=0,
        source_run="", source_model=f"untrained {spec.name} (seed {seed})",
        lambda_min=tuple(config.lambda_min), lambda_max=tuple(config.lambda_max),
        lambda_default=tuple(config.lambda_default))


__all__ = ["ExportSource", "load_source", "fresh_source"]


def run_provenance(source: ExportSource) -> dict[str, Any]:
    """What a bundled model's manifest records of the run it came from (issue 9: command, seed, steps, scenario
    lists, evaluation figures): the run's command line, git commit, PPO settings, the scenario files by name
    (training and validation), and its evaluation series (step, mean reward, goal and collision rates, cost at
    the default weights). Empty for an in-memory model or a run folder without its records."""
    from mhhtof.trainer.run_folder import RunPaths, read_json

    if not source.source_run:
        return {}
    paths = RunPaths(Path(source.source_run))
    try:
        record = read_json(paths.config)
    except (OSError, ValueError):
        return {}
    sets = record.get("scenarios") or {}
    provenance: dict[str, Any] = {
        "command": record.get("command"), "seed": record.get("seed"), "variant": record.get("variant"),
        "profile": record.get("profile"), "git": record.get("git"), "ppo": record.get("ppo"),
        "scenario_rule": sets.get("source"),
        "train_scenarios": [Path(p).name for p in sets.get("train", [])],
        "val_scenarios": [Path(p).name for p in sets.get("val", [])],
        "model": source.source_model, "training_steps": source.training_steps,
    }
    eval_path = paths.root / "eval.json"
    try:
        series = read_json(eval_path).get("evaluations", [])
    except (OSError, ValueError, AttributeError):
        series = []
    keys = ("step", "mean_reward", "goal_rate", "collision_rate", "mean_cost_default", "episodes")
    provenance["evaluations"] = [{k: e.get(k) for k in keys} for e in series if isinstance(e, dict)]
    return provenance
