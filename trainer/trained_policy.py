"""A trained model of a run folder as a ``Policy`` (trainer/policies.py): ``reset()``, ``act(obs)``.

``TrainedPolicy.load(RUN_DIR)`` takes ``RUN_DIR/best`` (or ``which="final"``, or a checkpoint folder, or a
``model.zip`` directly), with the VecNormalize statistics saved beside it, and acts like the evaluation during
training: observation normalised with those statistics, the deterministic (mean) action, the recurrent state
carried between calls and reset by ``reset()``. The export issue reads ``obs_mean``/``obs_var`` for the graph.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

from mhhtof.trainer.run_folder import MODEL_FILE, VECNORM_FILE, RunPaths, read_json
from mhhtof.trainer.variants import algorithm_class, get_variant


class TrainedPolicy:
    """A trained SB3 model with its observation normalisation (module docstring)."""

    def __init__(self, model: Any, vec_normalize: Any | None, name: str, variant: str,
                 run_dir: Path | None = None, model_dir: Path | None = None) -> None:
        self.model = model
        self.vec_normalize = vec_normalize
        self.name = name
        self.variant = variant
        self.run_dir = run_dir
        """The run folder it came from (None for a model built in memory)."""
        self.model_dir = model_dir
        """The folder of its model.zip inside the run (best/, final/, checkpoints/step_N/)."""
        self._state = None
        self._start = np.ones(1, dtype=bool)

    @classmethod
    def load(cls, path: Path | str, which: str = "best", device: str = "cpu") -> "TrainedPolicy":
        path = Path(path)
        if path.is_dir() and (path / "config.json").is_file():  # a run folder
            run, folder = path, path / which
        elif path.is_dir():  # best/, final/ or a checkpoint folder
            run, folder = _run_of(path), path
        else:  # a model.zip
            run, folder = _run_of(path.parent), path.parent
        model_file = folder / MODEL_FILE if path.is_dir() else path
        if not model_file.is_file():
            raise ValueError(f"{path}: no trained model at {model_file}")
        if run is None:
            raise ValueError(f"{path}: not inside a run folder (no config.json above it): the variant is unknown")
        variant = get_variant(read_json(RunPaths(run).config)["variant"]["name"])
        model = algorithm_class(variant).load(model_file, device=device)
        vn_file = folder / VECNORM_FILE
        vec_normalize = None
        if vn_file.is_file():
            with vn_file.open("rb") as fh:
                vec_normalize = pickle.load(fh)  # a VecNormalize without its venv: only the statistics
        return cls(model, vec_normalize, name=f"{run.name}/{folder.name}", variant=variant.name, run_dir=run,
                   model_dir=folder)

    @property
    def obs_dim(self) -> int:
        """Size of the observation the model takes (21, or 15 for a run with paper_obs)."""
        return int(self.model.observation_space.shape[0])

    @property
    def obs_mean(self) -> np.ndarray | None:
        return None if self.vec_normalize is None else np.asarray(self.vec_normalize.obs_rms.mean)

    @property
    def obs_var(self) -> np.ndarray | None:
        return None if self.vec_normalize is None else np.asarray(self.vec_normalize.obs_rms.var)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32).reshape(1, -1)
        if self.vec_normalize is None or not self.vec_normalize.norm_obs:
            return x
        return self.vec_normalize.normalize_obs(x)

    def reset(self) -> None:
        self._state = None
        self._start[:] = True

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Action (6,) in [-1, 1] for observation ``obs`` (float64)."""
        action, self._state = self.model.predict(self.normalize(obs), state=self._state,
                                                 episode_start=self._start, deterministic=True)
        self._start[:] = False
        return np.asarray(action[0], dtype=np.float64)


def _run_of(folder: Path) -> Path | None:
    """The run folder above ``folder`` (best/, final/ or checkpoints/step_N/)."""
    for candidate in (folder, folder.parent, folder.parent.parent):
        if (candidate / "config.json").is_file():
            return candidate
    return None


__all__ = ["TrainedPolicy"]
