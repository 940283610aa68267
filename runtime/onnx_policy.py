"""Run an exported recurrent policy with onnxruntime (the SPEC §13 export contract).

Graph, batch 1:
    inputs   obs [1, obs_dim] float32, h [1, 1, H] float32, c [1, 1, H] float32, episode_start [1] float32
    outputs  action [1, 6] (deterministic, already in [-1, 1]), h_out [1, 1, H], c_out [1, 1, H]
The runner keeps the recurrent state between calls and feeds episode_start = 1 on the first call after
``reset`` (the graph zeroes the state itself then, as the recurrent policy does in training).

Inputs are preallocated at load; ``act`` copies the observation in, runs the session and returns a view of the
action (valid until the next call). The session runs on one thread so a cycle's latency does not depend on a
thread pool waking up.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

INPUT_NAMES = ("obs", "h", "c", "episode_start")
OUTPUT_NAMES = ("action", "h_out", "c_out")
ACTION_DIM = 6


def _static_dim(shape: list, index: int, what: str) -> int | None:
    """A fixed dimension of an ONNX value's shape, or None when it is symbolic."""
    if len(shape) <= index:
        raise ValueError(f"ONNX policy {what} has rank {len(shape)}, expected more than {index}")
    dim = shape[index]
    return dim if isinstance(dim, int) else None


class OnnxPolicy:
    """A recurrent policy from an ONNX file: ``reset()`` at an episode start, ``act(obs)`` every cycle."""

    def __init__(self, path: str | Path, obs_dim: int | None = None, intra_op_threads: int = 1) -> None:
        import onnxruntime as ort  # imported here: `mhhtof --help` must not load it

        self.path = Path(path)
        if not self.path.is_file():
            raise ValueError(f"ONNX policy file not found: {self.path}")
        options = ort.SessionOptions()
        options.intra_op_num_threads = int(intra_op_threads)
        options.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(self.path), sess_options=options,
                                                providers=["CPUExecutionProvider"])
        except Exception as error:  # onnxruntime raises its own exception types for unreadable graphs
            raise ValueError(f"ONNX policy {self.path} cannot be loaded: {error}") from None
        inputs = {i.name: i for i in self.session.get_inputs()}
        outputs = [o.name for o in self.session.get_outputs()]
        missing = [n for n in INPUT_NAMES if n not in inputs]
        if missing:
            raise ValueError(f"ONNX policy {self.path.name} lacks input(s) {missing}; has {sorted(inputs)}")
        missing = [n for n in OUTPUT_NAMES if n not in outputs]
        if missing:
            raise ValueError(f"ONNX policy {self.path.name} lacks output(s) {missing}; has {outputs}")
        action_dim = _static_dim(self.session.get_outputs()[outputs.index("action")].shape, 1, "output 'action'")
        if action_dim is not None and action_dim != ACTION_DIM:
            raise ValueError(f"ONNX policy {self.path.name} outputs {action_dim} actions, expected {ACTION_DIM}")
        graph_obs_dim = _static_dim(inputs["obs"].shape, 1, "input 'obs'")
        if obs_dim is not None and graph_obs_dim is not None and graph_obs_dim != obs_dim:
            raise ValueError(f"ONNX policy {self.path.name} expects obs_dim {graph_obs_dim}, "
                             f"the environment gives {obs_dim}")
        self.obs_dim = graph_obs_dim if graph_obs_dim is not None else obs_dim
        if self.obs_dim is None:
            raise ValueError(f"ONNX policy {self.path.name} has a symbolic obs dimension: pass obs_dim")
        hidden = _static_dim(inputs["h"].shape, 2, "input 'h'")
        if hidden is None:
            raise ValueError(f"ONNX policy {self.path.name} has a symbolic hidden size in input 'h'")
        self.hidden_size = hidden
        self.metadata: dict[str, str] = dict(self.session.get_modelmeta().custom_metadata_map)
        # Preallocated feeds (SPEC §14: no allocation in the cycle beyond what onnxruntime does itself).
        self._obs = np.zeros((1, self.obs_dim), dtype=np.float32)
        self._h = np.zeros((1, 1, hidden), dtype=np.float32)
        self._c = np.zeros((1, 1, hidden), dtype=np.float32)
        self._start = np.ones(1, dtype=np.float32)
        self._feeds = {"obs": self._obs, "h": self._h, "c": self._c, "episode_start": self._start}
        self._outputs = list(OUTPUT_NAMES)
        self._action = np.zeros(ACTION_DIM, dtype=np.float64)

    def reset(self) -> None:
        """A new episode: zero the recurrent state and flag the next call as an episode start."""
        self._h[...] = 0.0
        self._c[...] = 0.0
        self._start[0] = 1.0

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action (6,) float64 in [-1, 1] for observation ``obs`` (obs_dim,)."""
        if np.shape(obs) != (self.obs_dim,):     # a scalar or a wrong length would broadcast or fail unnamed
            raise ValueError(f"OnnxPolicy.act obs must have shape ({self.obs_dim},), got {np.shape(obs)}")
        try:
            self._obs[0, :] = obs
        except (TypeError, ValueError):
            raise ValueError(f"OnnxPolicy.act obs must be {self.obs_dim} numbers") from None
        action, h_out, c_out = self.session.run(self._outputs, self._feeds)
        self._h[...] = h_out
        self._c[...] = c_out
        self._start[0] = 0.0
        np.clip(action.reshape(-1)[:ACTION_DIM], -1.0, 1.0, out=self._action)
        # A NaN from a broken graph must not reach the weights: it means "keep the weights" there.
        np.nan_to_num(self._action, copy=False, nan=0.0)
        return self._action


__all__ = ["OnnxPolicy", "INPUT_NAMES", "OUTPUT_NAMES"]
