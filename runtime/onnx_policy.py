"""Run an exported policy with onnxruntime on a small CPU device (the SPEC §13 export contract).

Graph, batch 1 (written by `mhhtof export`, export/onnx_export.py):
    inputs   obs [1, obs_dim] f32 (the RAW observation of runtime/observation.py), h [1, 1, H] f32,
             c [1, 1, H] f32, episode_start [1] f32 (1.0 on the first cycle of an episode, else 0.0)
    outputs  action [1, 6] f32 (deterministic, clamped to [-1, 1]), h_out [1, 1, H], c_out [1, 1, H]
The graph normalises the observation itself (the run's VecNormalize statistics) and multiplies the incoming
state by (1 - episode_start), as the recurrent policy does in training; non-recurrent variants pass h and c
through (masked the same way), so every model has this interface.

Loading is strict (``OnnxPolicy.__init__``), each failure a one-line ``PolicyLoadError`` (a ValueError):
    1. the file exists, is a regular file and at most ``PolicyConfig.max_model_bytes``; its bytes are read once;
    2. when ``<stem>.manifest.json`` is beside it (runtime/model_manifest.py), the bytes must hash to its SHA-256
       (``require_manifest`` makes the manifest mandatory);
    3. onnxruntime builds the session from those bytes (a truncated file or random bytes fail here);
    4. the graph has the inputs and outputs above, float32, with static sizes;
    5. the metadata (runtime/policy_metadata.py) is present, of this runtime's schema version, consistent with
       the graph (obs size, hidden size, action size) and with what the caller expects (profile, obs size,
       weight bounds).
Nothing is ever unpickled; onnxruntime parses a protobuf.

The session is set up for a 2-core device that also plans: one intra-op and one inter-op thread, sequential
execution, no spinning threads (``session.intra_op.allow_spinning`` / ``session.inter_op.allow_spinning`` = 0),
all graph optimisations, no CPU memory arena (the few intermediate buffers of a run come from one
memory-pattern block; the arena's bookkeeping cost more than it saved, ~1.5 µs of a ~17 µs run). Inputs and
outputs are numpy arrays allocated at load and bound once (``IOBinding``), in two bindings that swap the state
buffers: binding 0 reads (h0, c0) and writes (h1, c1), binding 1 the other way round, so the state never
needs copying back. ``act`` copies the observation in, runs with a ``RunOptions`` made once (passing None
makes onnxruntime build one per call, ~2.5 µs), and writes the float64 action (clamped to [-1, 1], NaN read
as 0) with one small Numba kernel: numpy's ufuncs, each cheap in isolation, cost 4-8 µs apiece right after a
run (they were half of the step). It returns that buffer (valid until the next call) and allocates nothing.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit
from mhhtof.runtime.model_manifest import ManifestError, manifest_path, read_manifest, verify
from mhhtof.runtime.policy_metadata import (ACTION_DIM, PolicyMetadata, PolicyMetadataError, check_expected,
                                            parse)

INPUT_NAMES = ("obs", "h", "c", "episode_start")
OUTPUT_NAMES = ("action", "h_out", "c_out")


class PolicyLoadError(ValueError):
    """A policy file that cannot be used: missing, unreadable, not ours, or not matching the run (one line)."""


@dataclass(frozen=True)
class PolicyConfig:
    """How the runtime runs a policy (the defaults are the device's)."""

    intra_op_threads: int = 1
    """onnxruntime intra-op threads [-] (1: the other core plans)."""
    inter_op_threads: int = 1
    """onnxruntime inter-op threads [-]."""
    allow_spinning: bool = False
    """Let onnxruntime's threads busy-wait between runs (off: a 10 Hz cycle must not burn a core)."""
    max_model_bytes: int = 64 << 20
    """Refuse larger files without reading them [bytes] (ours are well under 2 MB)."""
    require_manifest: bool = False
    """Refuse a model without its manifest (the bundled models always have one)."""

    def __post_init__(self) -> None:
        for name in ("intra_op_threads", "inter_op_threads", "max_model_bytes"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ValueError(f"PolicyConfig.{name} must be an int >= 1, got {value!r}")


def _one_line(error: BaseException, limit: int = 160) -> str:
    text = " ".join(str(error).split())
    return text if len(text) <= limit else text[:limit] + "..."


def _read_model(path: Path, config: PolicyConfig) -> bytes:
    if not path.exists():
        raise PolicyLoadError(f"ONNX policy file not found: {path}")
    if not path.is_file():
        raise PolicyLoadError(f"ONNX policy {path} is not a regular file")
    try:
        size = path.stat().st_size
        if size > config.max_model_bytes:
            raise PolicyLoadError(f"ONNX policy {path} is {size} bytes, over the {config.max_model_bytes}-byte limit")
        data = path.read_bytes()
    except OSError as error:
        raise PolicyLoadError(f"ONNX policy {path} cannot be read: {_one_line(error)}") from None
    if not data:
        raise PolicyLoadError(f"ONNX policy {path} is empty")
    return data


@njit(**JIT)
def _finish_action(raw: np.ndarray, out: np.ndarray, low: float, high: float) -> None:
    """out[i] = raw[i] clamped to [low, high], 0.0 where raw[i] is NaN ("keep the weights"); raw (n,) float32,
    out (n,) float64 (the caller's buffer). The graph clamps already; this keeps the contract for any graph."""
    for i in range(out.shape[0]):
        value = raw[i]
        if value != value:
            out[i] = 0.0
        elif value > high:
            out[i] = high
        elif value < low:
            out[i] = low
        else:
            out[i] = value


def warm_kernel() -> float:
    """Compile (or load from Numba's cache) the action kernel; returns the seconds it took. The first Numba
    kernel of a process also initialises Numba itself (~1-2 s on a loaded 2-core machine), which the device's
    planner pays at its own warm-up anyway; ``OnnxPolicy`` calls this at load."""
    started = time.perf_counter()
    _finish_action(np.zeros(ACTION_DIM, dtype=np.float32), np.zeros(ACTION_DIM), -1.0, 1.0)
    return time.perf_counter() - started


def _static_shape(value, name: str, rank: int, where: str) -> tuple[int, ...]:
    shape = list(value.shape)
    if len(shape) != rank or not all(isinstance(d, int) and d >= 1 for d in shape):
        raise PolicyLoadError(f"{where}: {name} has shape {shape}, expected {rank} fixed sizes")
    if value.type != "tensor(float)":
        raise PolicyLoadError(f"{where}: {name} is {value.type}, expected tensor(float)")
    return tuple(shape)


class OnnxPolicy:
    """An exported policy: ``reset()`` at an episode start, ``act(obs)`` every cycle (module docstring).

    ``obs_dim``, ``profile``, ``lambda_min``/``lambda_max``/``lambda_default``: what this run needs; the model's
    metadata must agree with each one given (None: not checked). ``model_bytes``: the graph itself when it is
    not (yet) in a file (the export checks it before writing it); ``path`` then only names it in messages.
    ``load_time_s``: reading, checking and building the session [s].
    """

    def __init__(self, path: str | Path, obs_dim: int | None = None, *, profile: str | None = None,
                 lambda_min=None, lambda_max=None, lambda_default=None,
                 config: PolicyConfig | None = None, model_bytes: bytes | None = None) -> None:
        import onnxruntime as ort  # imported here: `mhhtof --help` must not load it

        started = time.perf_counter()
        self.config = config or PolicyConfig()
        self.path = Path(path)
        where = f"ONNX policy {self.path.name}"
        data = _read_model(self.path, self.config) if model_bytes is None else bytes(model_bytes)

        manifest_file = manifest_path(self.path)
        self.manifest: dict | None = None
        if model_bytes is not None:
            pass  # a graph not (yet) in a file: the export's own check; no manifest to compare with
        elif manifest_file.is_file():
            try:
                self.manifest = read_manifest(manifest_file)
                verify(self.path, data, self.manifest, where)
            except ManifestError as error:
                raise PolicyLoadError(str(error)) from None
        elif self.config.require_manifest:
            raise PolicyLoadError(f"{where}: no manifest {manifest_file.name} beside it (required here)")

        options = ort.SessionOptions()
        options.intra_op_num_threads = self.config.intra_op_threads
        options.inter_op_num_threads = self.config.inter_op_threads
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        options.enable_cpu_mem_arena = False  # module docstring
        spinning = "1" if self.config.allow_spinning else "0"
        options.add_session_config_entry("session.intra_op.allow_spinning", spinning)
        options.add_session_config_entry("session.inter_op.allow_spinning", spinning)
        options.log_severity_level = 3  # errors only: a refused file is reported by us, in one line
        try:
            self.session = ort.InferenceSession(data, sess_options=options, providers=["CPUExecutionProvider"])
        except Exception as error:  # onnxruntime raises its own exception types for unreadable graphs
            raise PolicyLoadError(f"{where} cannot be loaded (not a valid ONNX model): {_one_line(error)}") from None

        inputs = {i.name: i for i in self.session.get_inputs()}
        outputs = {o.name: o for o in self.session.get_outputs()}
        missing = [n for n in INPUT_NAMES if n not in inputs]
        if missing:
            raise PolicyLoadError(f"{where} lacks input(s) {missing}; has {sorted(inputs)}")
        missing = [n for n in OUTPUT_NAMES if n not in outputs]
        if missing:
            raise PolicyLoadError(f"{where} lacks output(s) {missing}; has {sorted(outputs)}")
        batch_obs, graph_obs_dim = _static_shape(inputs["obs"], "input 'obs'", 2, where)
        batch_h, seq_h, hidden = _static_shape(inputs["h"], "input 'h'", 3, where)
        if (batch_obs, batch_h, seq_h) != (1, 1, 1):
            raise PolicyLoadError(f"{where}: the graph is not batch 1 (obs {inputs['obs'].shape}, h {inputs['h'].shape})")
        if _static_shape(inputs["c"], "input 'c'", 3, where) != (1, 1, hidden):
            raise PolicyLoadError(f"{where}: input 'c' has shape {inputs['c'].shape}, expected [1, 1, {hidden}]")
        if _static_shape(inputs["episode_start"], "input 'episode_start'", 1, where) != (1,):
            raise PolicyLoadError(f"{where}: input 'episode_start' has shape {inputs['episode_start'].shape}, "
                                  "expected [1]")
        batch_action, graph_action_dim = _static_shape(outputs["action"], "output 'action'", 2, where)
        if batch_action != 1 or graph_action_dim != ACTION_DIM:
            raise PolicyLoadError(f"{where} outputs {outputs['action'].shape} actions, the planner takes "
                                  f"[1, {ACTION_DIM}]")

        self.metadata: dict[str, str] = dict(self.session.get_modelmeta().custom_metadata_map)
        try:
            self.meta: PolicyMetadata = parse(self.metadata, where)
            if self.meta.obs_dim != graph_obs_dim:
                raise PolicyMetadataError(f"{where}: metadata obs size {self.meta.obs_dim} but the graph's obs "
                                          f"input has {graph_obs_dim}")
            if self.meta.hidden_size != hidden:
                raise PolicyMetadataError(f"{where}: metadata hidden_size {self.meta.hidden_size} but the graph's "
                                          f"h input has {hidden}")
            check_expected(self.meta, where, profile=profile, obs_dim=obs_dim, lambda_min=lambda_min,
                           lambda_max=lambda_max, lambda_default=lambda_default)
        except PolicyMetadataError as error:
            raise PolicyLoadError(str(error)) from None
        self.obs_dim = graph_obs_dim
        self.hidden_size = hidden

        # Preallocated inputs and outputs, bound once (SPEC §14: no allocation in the cycle); the state lives in
        # two buffer pairs, binding k reads pair k and writes pair 1 - k (module docstring).
        self._obs = np.zeros((1, self.obs_dim), dtype=np.float32)
        self._start = np.ones(1, dtype=np.float32)
        self._action_out = np.zeros((1, ACTION_DIM), dtype=np.float32)
        self._states = tuple((np.zeros((1, 1, hidden), dtype=np.float32), np.zeros((1, 1, hidden), dtype=np.float32))
                             for _ in range(2))
        # OrtValues over the numpy buffers: onnxruntime writes the outputs into them in place.
        action_value = ort.OrtValue.ortvalue_from_numpy(self._action_out)
        state_values = tuple(tuple(ort.OrtValue.ortvalue_from_numpy(a) for a in pair) for pair in self._states)
        self._bindings = []
        for k in range(2):
            binding = self.session.io_binding()
            for name, array in zip(INPUT_NAMES, (self._obs, *self._states[k], self._start)):
                binding.bind_cpu_input(name, array)
            for name, value in zip(OUTPUT_NAMES, (action_value, *state_values[1 - k])):
                binding.bind_ortvalue_output(name, value)
            self._bindings.append(binding)
        self._out_values = (action_value, state_values)  # kept alive with the bindings
        self._turn = 0
        """The binding of the next run (its input pair holds the current state)."""
        self._run_options = ort.RunOptions()
        self._run = self.session.run_with_iobinding
        self._action_row = self._action_out[0]
        self._action = np.zeros(ACTION_DIM, dtype=np.float64)
        warm_kernel()  # compiled (or loaded) before the first cycle
        self.load_time_s = time.perf_counter() - started

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The recurrent state (h, c) [1, 1, H] the next ``act`` starts from (views; zero after ``reset``)."""
        return self._states[self._turn]

    def reset(self) -> None:
        """A new episode: zero the recurrent state and flag the next call as an episode start."""
        h, c = self._states[self._turn]
        h[...] = 0.0
        c[...] = 0.0
        self._start[0] = 1.0

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action (6,) float64 in [-1, 1] for the raw observation ``obs`` (obs_dim,)."""
        if np.shape(obs) != (self.obs_dim,):     # a scalar or a wrong length would broadcast or fail unnamed
            raise ValueError(f"OnnxPolicy.act obs must have shape ({self.obs_dim},), got {np.shape(obs)}")
        try:
            self._obs[0, :] = obs
        except (TypeError, ValueError):
            raise ValueError(f"OnnxPolicy.act obs must be {self.obs_dim} numbers") from None
        self._run(self._bindings[self._turn], self._run_options)
        self._turn ^= 1  # the new state is in the other pair, the input of the other binding
        self._start[0] = 0.0
        _finish_action(self._action_row, self._action, -1.0, 1.0)  # NaN (a NaN observation) -> 0: keep the weights
        return self._action


__all__ = ["OnnxPolicy", "PolicyConfig", "PolicyLoadError", "INPUT_NAMES", "OUTPUT_NAMES", "warm_kernel"]
