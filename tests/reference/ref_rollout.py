"""Plain NumPy float64 reference of one rollout step of LSTM-ResB's recurrent policy (trainer/rollout_kernels.py
documents the formulas), written from the torch modules' parameters: slow, obvious, no rounding to float32
anywhere except the inputs. The fused kernel and sb3-contrib's float32 forward are both compared with it."""

from __future__ import annotations

import math

import numpy as np


def _p(t) -> np.ndarray:
    return t.detach().cpu().numpy().astype(np.float64)


def _linear(x: np.ndarray, linear) -> np.ndarray:
    return x @ _p(linear.weight).T + _p(linear.bias)


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)


def _features(extractor, obs: np.ndarray) -> np.ndarray:
    x = _relu(_linear(obs, extractor.projection[0]))
    for block in extractor.blocks:
        x = _relu(x + _linear(_relu(_linear(x, block.fc1)), block.fc2))
    return x


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-z))


def _lstm(lstm, x: np.ndarray, h: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    g = h @ _p(lstm.weight_hh_l0).T + _p(lstm.bias_hh_l0) + x @ _p(lstm.weight_ih_l0).T + _p(lstm.bias_ih_l0)
    i, f, gg, o = np.split(g, 4, axis=1)
    c_new = _sigmoid(f) * c + _sigmoid(i) * np.tanh(gg)
    return _sigmoid(o) * np.tanh(c_new), c_new


def ref_policy_step(policy, obs: np.ndarray, states: list[np.ndarray], starts: np.ndarray,
                    noise: np.ndarray) -> dict[str, np.ndarray]:
    """One step: obs (n, obs_dim), states [h_pi, c_pi, h_vf, c_vf] (n, H), starts (n,) bool, noise (n, A).
    Returns float64 actions (n, A), values (n,), log_probs (n,), h_pi, c_pi, h_vf, c_vf (n, H)."""
    obs = obs.astype(np.float64)
    keep = (1.0 - starts.astype(np.float64))[:, None]
    h_pi, c_pi, h_vf, c_vf = (s.astype(np.float64) * keep for s in states)
    h_pi, c_pi = _lstm(policy.lstm_actor, _features(policy.pi_features_extractor, obs), h_pi, c_pi)
    h_vf, c_vf = _lstm(policy.lstm_critic, _features(policy.vf_features_extractor, obs), h_vf, c_vf)
    mean = _linear(h_pi, policy.action_net)
    std = np.exp(_p(policy.log_std))
    actions = mean + std * noise.astype(np.float64)
    log_probs = np.sum(-((actions - mean) ** 2) / (2.0 * std ** 2) - np.log(std) - math.log(math.sqrt(2 * math.pi)),
                       axis=1)
    values = _linear(h_vf, policy.value_net)[:, 0]
    return {"actions": actions, "values": values, "log_probs": log_probs, "h_pi": h_pi, "c_pi": c_pi,
            "h_vf": h_vf, "c_vf": c_vf}
