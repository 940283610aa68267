"""Policies the evaluation can run: the fixed-weight planner, an exported (ONNX) policy, a bundled default model,
or a training run's model through the trainer's torch policy.

A policy maps the observation o_cog to an action in [-1, 1]^6, the change of the six stage-2 weights
(SPEC §9). ``FixedWeightPolicy`` always answers 0, so lambda stays at its defaults: the fixed-weight planner,
the baseline every learned variant must beat (SPEC §10).

``load_policy(spec, profile=..., planner_config=...)`` takes

    "fixed"                    the fixed-weight planner (any observation size)
    "weights=a,b,c,d,e,f"      constant weights: the six stage-2 weights (AE, JM, VO, OPP, RFP, SC) driven from
                               lambda_0 to these values as fast as the action allows (one delta per cycle, at
                               most 10 cycles) and held there; "what the weights can change at all" without a
                               model (within the planner's lambda bounds)
    "bundled"                  the package-data model of ``profile`` (runtime/bundled_models.py; its manifest
                               is required and verified); a one-line error when this build has none
    MODEL.onnx                 an exported policy, run by the device's runner (runtime/onnx_policy.py)
    RUN_DIR | CHECKPOINT       a run folder of `mhhtof train` (its best model), a model folder in one (best/,
                               final/, checkpoints/step_N/) or its model.zip: the trainer's torch policy
                               (trainer/trained_policy.py), with its VecNormalize statistics

Each policy has ``obs_dim``: the observation size it takes (from the ONNX metadata, or the run's model; None
for ``fixed``), so the evaluation builds the environment's observation to match (15 or 21 features) instead of
assuming 21. A model for another profile, or trained with other weight bounds than the planner's, is refused.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

ACTION_DIM = 6


class Policy(Protocol):
    name: str
    obs_dim: int | None

    def reset(self) -> None:
        """Start of an episode."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Action (6,) in [-1, 1] for observation ``obs``."""


class FixedWeightPolicy:
    """The zero action: lambda keeps its defaults (the fixed-weight planner)."""

    name = "fixed"
    obs_dim = None

    def __init__(self) -> None:
        self._action = np.zeros(ACTION_DIM, dtype=np.float64)

    def reset(self) -> None:
        pass

    def act(self, obs: np.ndarray) -> np.ndarray:
        self._action[:] = 0.0
        return self._action


class ExportedPolicy:
    """A learned policy exported to ONNX (SPEC §13), run by the runtime's onnxruntime runner."""

    def __init__(self, path: str | Path, obs_dim: int | None = None, profile: str | None = None,
                 planner_config=None, require_manifest: bool = False, name: str | None = None) -> None:
        from mhhtof.runtime.onnx_policy import OnnxPolicy, PolicyConfig

        bounds = {} if planner_config is None else {
            "lambda_min": planner_config.lambda_min, "lambda_max": planner_config.lambda_max,
            "lambda_default": planner_config.lambda_default}
        self._runner = OnnxPolicy(path, obs_dim=obs_dim, profile=profile,
                                  config=PolicyConfig(require_manifest=require_manifest), **bounds)
        self.name = name or Path(path).stem
        self.obs_dim = self._runner.obs_dim

    @property
    def metadata(self) -> dict[str, str]:
        return self._runner.metadata

    def reset(self) -> None:
        self._runner.reset()

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self._runner.act(obs)


def _trained_policy(path: Path, profile: str | None, planner_config):
    """A run's model as the trainer's torch policy, checked against the evaluation's profile and weights."""
    import importlib.util

    missing = [dist for module, dist in (("torch", "torch"), ("stable_baselines3", "stable-baselines3"),
                                         ("sb3_contrib", "sb3-contrib")) if importlib.util.find_spec(module) is None]
    if missing:
        raise ValueError(f"evaluating a training run needs the train extra ({', '.join(missing)} missing): "
                         "pip install 'mhhtof[train]', or export it to ONNX")
    import torch as th

    from mhhtof.trainer.run_folder import RunPaths, read_json
    from mhhtof.trainer.trained_policy import TrainedPolicy

    try:
        policy = TrainedPolicy.load(path)
    except ValueError:
        raise
    except Exception as error:  # a damaged model.zip: SB3 raises whatever its zip/torch loading raises
        raise ValueError(f"the model cannot be loaded: {type(error).__name__}: {error}") from None
    th.set_num_threads(1)  # a tiny network: one thread is the fastest (and the env has the other core)
    record = read_json(RunPaths(policy.run_dir).config)
    if profile is not None and record.get("profile") != profile:
        raise ValueError(f"profile differs: the run is {record.get('profile')!r}, this evaluation is {profile!r}")
    recorded = (record.get("env") or {}).get("planner_config") or {}
    if planner_config is not None:
        for key in ("lambda_min", "lambda_max", "lambda_default"):
            if key in recorded and tuple(map(float, recorded[key])) != tuple(map(float, getattr(planner_config, key))):
                raise ValueError(f"{key} differs: the run trained with {recorded[key]}, this planner uses "
                                 f"{list(getattr(planner_config, key))}")
    return policy


#: File suffixes of training checkpoints (stable-baselines3 saves zip archives).
CHECKPOINT_SUFFIXES = (".zip",)


class ConstantWeightPolicy:
    """Drives lambda to ``target`` (6,) in steps of at most one delta (the action's bound) and holds it: the
    action is clip((target - lambda) / delta, -1, 1) with lambda tracked by the same ``WeightSchedule`` update the
    environment applies (runtime/weights.py), so the environment's weights follow it exactly."""

    obs_dim = None

    def __init__(self, target, planner_config) -> None:
        from mhhtof.runtime.weights import WeightSchedule

        self._schedule = WeightSchedule.from_config(planner_config)
        target = np.asarray(target, dtype=np.float64).reshape(-1)
        lo, hi = self._schedule.lambda_min, self._schedule.lambda_max
        if target.shape != (ACTION_DIM,) or not np.all(np.isfinite(target)):
            raise ValueError(f"weights= needs {ACTION_DIM} finite numbers, got {target.tolist()}")
        if np.any(target < lo) or np.any(target > hi):
            raise ValueError(f"weights={','.join(f'{v:g}' for v in target)}: outside the planner's bounds "
                             f"[{', '.join(f'{v:g}' for v in lo)}] .. [{', '.join(f'{v:g}' for v in hi)}]")
        self.target = target
        self.name = "weights=" + ",".join(f"{v:g}" for v in target)
        self._action = np.zeros(ACTION_DIM, dtype=np.float64)

    def reset(self) -> None:
        self._schedule.reset()

    def act(self, obs: np.ndarray) -> np.ndarray:
        weights, delta = self._schedule.weights, self._schedule.delta
        step = np.divide(self.target - weights, delta, out=np.zeros(ACTION_DIM), where=delta > 0)
        np.clip(step, -1.0, 1.0, out=self._action)
        self._schedule.update(self._action)
        return self._action


def _constant_weights(spec: str, planner_config, profile: str | None) -> ConstantWeightPolicy:
    from mhhtof.runtime.config import PlannerConfig

    text = spec.split("=", 1)[1]
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"policy {spec!r}: weights= needs {ACTION_DIM} comma-separated numbers "
                         "(AE, JM, VO, OPP, RFP, SC)") from None
    if len(values) != ACTION_DIM:
        raise ValueError(f"policy {spec!r}: weights= needs {ACTION_DIM} numbers (AE, JM, VO, OPP, RFP, SC), got "
                         f"{len(values)}")
    config = planner_config if planner_config is not None else PlannerConfig.for_profile(profile or "vehicle")
    return ConstantWeightPolicy(values, config)


def load_policy(spec: str, obs_dim: int | None = None, profile: str | None = None, planner_config=None) -> Policy:
    """The policy named by ``spec`` (module docstring); ValueError with the reason otherwise. ``obs_dim``,
    ``profile``, ``planner_config``: what the evaluation runs; a model that disagrees is refused (None: not
    checked, the model's own sizes are used)."""
    if spec == "fixed":
        return FixedWeightPolicy()
    if spec.startswith("weights="):
        return _constant_weights(spec, planner_config, profile)
    if spec == "bundled":
        from mhhtof.runtime.bundled_models import bundled_model_path

        if profile is None:
            raise ValueError("policy 'bundled' needs the profile to choose the model")
        path = bundled_model_path(profile)
        return ExportedPolicy(path, obs_dim=obs_dim, profile=profile, planner_config=planner_config,
                              require_manifest=True, name=f"bundled-{profile}")
    path = Path(spec)
    if not path.exists():
        raise ValueError(f"policy {spec!r} not found: expected 'fixed', 'bundled', an .onnx file or a training run "
                         "folder / checkpoint")
    if path.is_dir() or path.suffix.lower() in CHECKPOINT_SUFFIXES:
        try:
            policy = _trained_policy(path, profile, planner_config)
        except ValueError as error:
            message = str(error)  # the trainer's own messages start with the path already
            raise ValueError(message if message.startswith(str(path)) else f"policy {spec}: {message}") from None
        if obs_dim is not None and policy.obs_dim != obs_dim:
            raise ValueError(f"policy {spec}: obs size differs: the model takes {policy.obs_dim}, this run gives "
                             f"{obs_dim}")
        return policy
    if path.suffix.lower() != ".onnx":
        raise ValueError(f"policy {spec}: expected 'fixed', 'bundled', an .onnx file or a training run, got a "
                         f"{path.suffix or 'suffix-less'} file")
    return ExportedPolicy(path, obs_dim=obs_dim, profile=profile, planner_config=planner_config)


__all__ = ["Policy", "FixedWeightPolicy", "ConstantWeightPolicy", "ExportedPolicy", "load_policy"]
