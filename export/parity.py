"""Parity of an exported graph with the trainer's torch policy (SPEC §13: max |Δaction| <= 1e-5 over 1000 steps
that include episode resets).

One seeded sequence of ``steps`` raw observations, cut into episodes of random length (1 to ``max_episode``
steps, so the sequence has many starts and some one-step episodes), is run three ways:

    reference  the trainer's torch policy: VecNormalize.normalize_obs, then SB3 ``predict`` (deterministic,
               action clipped to the box); at an episode start it is given the CARRIED state and
               ``episode_start = True``, so sb3-contrib masks the state itself
    graph      the ONNX graph in onnxruntime, fed exactly that: the carried (non-zero) state and
               episode_start = 1 at a start. This is what catches a graph that ignores episode_start
    runtime    the device's runner (runtime/onnx_policy.py, ``reset()`` at a start, which also zeroes h, c)

The observations are drawn around the run's own statistics (mean + 1.5 std N(0, 1)), plus one step in ten
uniform over the whole observation box, and clipped to the box [-obs_bound, obs_bound], so normalisation, its
clip and the action clamp are all exercised. The check also confirms the graph's mask directly: with a
non-zero state, episode_start = 1 must give the outputs of a zero state.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: SPEC §13.
PARITY_TOLERANCE = 1e-5
PARITY_STEPS = 1000


@dataclass(frozen=True)
class ParityReport:
    steps: int
    episode_starts: int
    max_abs_action_diff: float
    """max over steps and entries of |action_graph - action_torch| (graph fed the carried state + mask)."""
    max_abs_action_diff_runtime: float
    """The same for the runtime runner (reset() at each start)."""
    max_abs_state_diff: float
    """max |h_out - h_torch|, |c_out - c_torch| (0 for a non-recurrent policy's pass-through)."""
    mask_max_abs_diff: float
    """max |outputs(non-zero state, start=1) - outputs(zero state, start=1)| (must be 0 up to float noise)."""
    tolerance: float
    seed: int

    @property
    def passed(self) -> bool:
        """The SPEC §13 criterion on the actions, both ways, and the mask. The state difference is reported,
        not judged: the LSTM's cell state is unbounded, so its float32 noise scales with it, and any state
        error that matters shows in the actions of the following steps."""
        return (self.max_abs_action_diff <= self.tolerance and self.max_abs_action_diff_runtime <= self.tolerance
                and self.mask_max_abs_diff <= self.tolerance)

    def as_record(self) -> dict:
        return {**asdict(self), "passed": self.passed}


def observation_sequence(obs_dim: int, steps: int, seed: int, mean: np.ndarray | None, var: np.ndarray | None,
                         obs_bound: float) -> np.ndarray:
    """(steps, obs_dim) float32 raw observations (module docstring)."""
    rng = np.random.default_rng(seed)
    mu = np.zeros(obs_dim) if mean is None else np.asarray(mean, dtype=np.float64)
    sd = np.ones(obs_dim) if var is None else np.sqrt(np.maximum(np.asarray(var, dtype=np.float64), 0.0))
    obs = mu + 1.5 * sd * rng.standard_normal((steps, obs_dim))
    wide = rng.random(steps) < 0.1
    obs[wide] = rng.uniform(-obs_bound, obs_bound, (int(wide.sum()), obs_dim))
    return np.clip(obs, -obs_bound, obs_bound).astype(np.float32)


def episode_starts(steps: int, seed: int, max_episode: int) -> np.ndarray:
    """(steps,) bool, True at the first step of each episode (step 0 included)."""
    rng = np.random.default_rng(seed + 1)
    starts = np.zeros(steps, dtype=bool)
    k = 0
    while k < steps:
        starts[k] = True
        k += int(rng.integers(1, max_episode + 1))
    return starts


def check_parity(model_bytes: bytes, source, steps: int = PARITY_STEPS, seed: int = 0, max_episode: int = 120,
                 tolerance: float = PARITY_TOLERANCE) -> ParityReport:
    """The three-way comparison of the module docstring for the graph ``model_bytes`` of ``source``
    (an export.source.ExportSource). torch runs on one thread meanwhile (a tiny network: more threads only
    wait for each other)."""
    import torch as th

    threads = th.get_num_threads()
    th.set_num_threads(1)
    try:
        return _check_parity(model_bytes, source, steps, seed, max_episode, tolerance)
    finally:
        th.set_num_threads(threads)


def _check_parity(model_bytes: bytes, source, steps: int, seed: int, max_episode: int,
                  tolerance: float) -> ParityReport:
    import onnxruntime as ort

    from mhhtof.runtime.observation import OBS_BOUND
    from mhhtof.runtime.onnx_policy import OnnxPolicy

    reference = source.trained_policy()
    vn = source.vec_normalize
    normalised = vn is not None and getattr(vn, "norm_obs", False)
    obs = observation_sequence(source.obs_dim, steps, seed, vn.obs_rms.mean if normalised else None,
                               vn.obs_rms.var if normalised else None, OBS_BOUND)
    starts = episode_starts(steps, seed, max_episode)

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    session = ort.InferenceSession(model_bytes, sess_options=options, providers=["CPUExecutionProvider"])
    hidden = int(session.get_inputs()[1].shape[2])
    runner = OnnxPolicy("export-under-check.onnx", model_bytes=model_bytes, profile=source.profile,
                        obs_dim=source.obs_dim)

    recurrent = hasattr(source.model.policy, "lstm_actor")
    h = np.zeros((1, 1, hidden), np.float32)
    c = np.zeros((1, 1, hidden), np.float32)
    state = None  # SB3's (h, c) for the reference
    max_action = max_runtime = max_state = 0.0
    for k in range(steps):
        x = obs[k]
        start = bool(starts[k])
        # reference: the carried state with the episode-start flag (sb3-contrib masks it)
        normalized = reference.normalize(x)
        ref_action, new_state = reference.model.predict(normalized, state=state, episode_start=np.array([start]),
                                                        deterministic=True)
        ref_action = np.asarray(ref_action, dtype=np.float64).reshape(-1)
        # graph: the carried state with episode_start = 1 at a start
        action, h_out, c_out = session.run(None, {"obs": x.reshape(1, -1), "h": h, "c": c,
                                                  "episode_start": np.array([float(start)], np.float32)})
        max_action = max(max_action, float(np.max(np.abs(action.reshape(-1) - ref_action))))
        if recurrent:
            ref_h, ref_c = new_state
            max_state = max(max_state, float(np.max(np.abs(h_out - ref_h))), float(np.max(np.abs(c_out - ref_c))))
        state = new_state
        h, c = h_out, c_out
        # runtime runner
        if start:
            runner.reset()
        max_runtime = max(max_runtime, float(np.max(np.abs(runner.act(x) - ref_action))))

    mask = mask_difference(session, seed)
    return ParityReport(steps=steps, episode_starts=int(starts.sum()), max_abs_action_diff=max_action,
                        max_abs_action_diff_runtime=max_runtime, max_abs_state_diff=max_state,
                        mask_max_abs_diff=mask, tolerance=tolerance, seed=seed)


def mask_difference(session, seed: int = 0, trials: int = 8) -> float:
    """max |outputs(random non-zero state, start=1) - outputs(zero state, start=1)| of an onnxruntime session
    over a few observations: 0 (up to float noise) when the graph applies the episode-start mask itself;
    inf when the graph has no ``episode_start`` input at all (a trace that dropped it)."""
    inputs = {i.name: i for i in session.get_inputs()}
    if "episode_start" not in inputs or "obs" not in inputs or "h" not in inputs:
        return float("inf")
    obs_dim = int(inputs["obs"].shape[1])
    hidden = int(inputs["h"].shape[2])
    rng = np.random.default_rng(seed + 2)
    worst = 0.0
    for _ in range(trials):
        x = rng.standard_normal((1, obs_dim)).astype(np.float32)
        start = np.ones(1, np.float32)
        h = rng.standard_normal((1, 1, hidden)).astype(np.float32) * 3.0
        c = rng.standard_normal((1, 1, hidden)).astype(np.float32) * 3.0
        zero = np.zeros((1, 1, hidden), np.float32)
        with_state = session.run(None, {"obs": x, "h": h, "c": c, "episode_start": start})
        without = session.run(None, {"obs": x, "h": zero, "c": zero, "episode_start": start})
        worst = max(worst, *(float(np.max(np.abs(a - b))) for a, b in zip(with_state, without)))
    return worst


__all__ = ["check_parity", "mask_difference", "ParityReport", "PARITY_TOLERANCE", "PARITY_STEPS",
           "observation_sequence", "episode_starts"]
