"""Policies the evaluation can run: the fixed-weight planner, or an exported (ONNX) learned policy.

A policy maps the observation o_cog to an action in [-1, 1]^6, the change of the six stage-2 weights
(SPEC §9). ``FixedWeightPolicy`` always answers 0, so lambda stays at its defaults: the fixed-weight planner,
the baseline every learned variant must beat (SPEC §10).
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

ACTION_DIM = 6


class Policy(Protocol):
    name: str

    def reset(self) -> None:
        """Start of an episode."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Action (6,) in [-1, 1] for observation ``obs``."""


class FixedWeightPolicy:
    """The zero action: lambda keeps its defaults (the fixed-weight planner)."""

    name = "fixed"

    def __init__(self) -> None:
        self._action = np.zeros(ACTION_DIM, dtype=np.float64)

    def reset(self) -> None:
        pass

    def act(self, obs: np.ndarray) -> np.ndarray:
        self._action[:] = 0.0
        return self._action


class ExportedPolicy:
    """A learned policy exported to ONNX (SPEC §13), run by the runtime's onnxruntime runner."""

    def __init__(self, path: str | Path, obs_dim: int) -> None:
        from mhhtof.runtime.onnx_policy import OnnxPolicy

        self._runner = OnnxPolicy(path, obs_dim=obs_dim)
        self.name = Path(path).stem

    @property
    def metadata(self) -> dict[str, str]:
        return self._runner.metadata

    def reset(self) -> None:
        self._runner.reset()

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self._runner.act(obs)


#: File suffixes of training checkpoints (stable-baselines3 saves zip archives).
CHECKPOINT_SUFFIXES = (".zip", ".pt", ".pth", ".ckpt")


def load_policy(spec: str, obs_dim: int) -> Policy:
    """``"fixed"`` or the path of an exported ``.onnx`` policy; ValueError with the reason otherwise."""
    if spec == "fixed":
        return FixedWeightPolicy()
    path = Path(spec)
    if path.suffix.lower() in CHECKPOINT_SUFFIXES:
        raise ValueError(f"policy {spec}: evaluating a training checkpoint needs the trainer, which is not part "
                         "of this build yet; export the checkpoint to ONNX and pass the .onnx file")
    if not path.exists():
        raise ValueError(f"policy {spec!r} is neither 'fixed' nor an existing file")
    if path.suffix.lower() != ".onnx":
        raise ValueError(f"policy {spec}: expected 'fixed' or an .onnx file, got a {path.suffix or 'suffix-less'} file")
    return ExportedPolicy(path, obs_dim)


__all__ = ["Policy", "FixedWeightPolicy", "ExportedPolicy", "load_policy"]
