"""Numba kernels of the rollout-time policy step (``trainer/rollout.py``): one gradient-free pass of the
recurrent actor and critic for every environment of a vectorised step.

Network (``trainer/networks.py``, ``trainer/variants.py``; sb3-contrib's ``RecurrentActorCriticPolicy`` with
``share_features_extractor=False``, ``shared_lstm=False``, ``enable_critic_lstm=True``, empty ``net_arch``),
per network (actor, critic), for each row i of the batch (one environment):

    x      = ReLU(W0 obs + b0)                                   (obs_dim -> width)
    x      = ReLU(x + W2 ReLU(W1 x + b1) + b2)                   (each residual block; width -> width)
    h, c   = h * keep, c * keep                                  (keep = 1 - episode_start: a new episode
                                                                  starts from zero states)
    g      = (W_hh h + b_hh) + (W_ih x + b_ih)                   (4 H gates, PyTorch's order i, f, g, o)
    c'     = sigmoid(g_f) c + sigmoid(g_i) tanh(g_g);  h' = sigmoid(g_o) tanh(c')
    actor:  mean = W_a h' + b_a;  action = mean + exp(log_std) * noise  (noise ~ N(0, 1) from torch's
            generator, drawn by the caller as torch's rsample draws it)
            log_prob = sum_j -(action_j - mean_j)^2 / (2 std_j^2) - log(std_j) - log(sqrt(2 pi))
    critic: value = W_v h' + b_v

Arithmetic is float64 on float32 inputs (parameters, observation, states), the outputs are rounded to float32,
the dtype of sb3-contrib's tensors: the results agree with PyTorch's float32 forward to its own rounding (about
1e-7 relative; ``tests/trainer/test_rollout.py``). The log-probability is taken of the float32 action that the
rollout buffer stores, as in sb3-contrib.

Layouts: weights are transposed to (in, out) C-contiguous arrays so that the inner loop runs over contiguous
outputs; residual blocks are stacked (n_blocks, width, width). Every buffer is preallocated by the caller; the
kernels allocate nothing.
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit

#: log(sqrt(2 pi)), the Gaussian log-density's constant (torch.distributions.Normal.log_prob).
_LOG_SQRT_2PI = math.log(math.sqrt(2.0 * math.pi))


@njit(**JIT)
def _dense(x, wt, b, out, relu):
    """out (n, o) = x (n, i) @ wt (i, o) + b (o,), then ReLU when ``relu``."""
    n, n_in = x.shape
    n_out = wt.shape[1]
    for r in range(n):
        for j in range(n_out):
            out[r, j] = 0.0
        for k in range(n_in):
            xk = x[r, k]
            for j in range(n_out):
                out[r, j] += xk * wt[k, j]
        for j in range(n_out):
            v = out[r, j] + b[j]
            out[r, j] = max(v, 0.0) if relu else v


@njit(**JIT)
def _residual_features(obs, w0t, b0, w1t, b1, w2t, b2, x, u, v):
    """The residual extractor into x (n, width); u, v (n, width) scratch."""
    _dense(obs, w0t, b0, x, True)
    n, width = x.shape
    for blk in range(w1t.shape[0]):
        _dense(x, w1t[blk], b1[blk], u, True)
        _dense(u, w2t[blk], b2[blk], v, False)
        for r in range(n):
            for j in range(width):
                x[r, j] = max(x[r, j] + v[r, j], 0.0)


@njit(**JIT)
def _sigmoid(z):
    return 1.0 / (1.0 + math.exp(-z))


@njit(**JIT)
def _lstm_step(x, h32, c32, keep, wiht, whht, bih, bhh, hk, gh, gx, h_out32, c_out32):
    """One LSTM step of every row: states h32, c32 (n, H) float32 in, h_out32, c_out32 out; hk (n, H),
    gh, gx (n, 4 H) scratch."""
    n, hidden = h32.shape
    for r in range(n):
        for j in range(hidden):
            hk[r, j] = np.float64(h32[r, j]) * keep[r]
    _dense(hk, whht, bhh, gh, False)
    _dense(x, wiht, bih, gx, False)
    for r in range(n):
        for j in range(hidden):
            gi = _sigmoid(gh[r, j] + gx[r, j])
            gf = _sigmoid(gh[r, hidden + j] + gx[r, hidden + j])
            gg = math.tanh(gh[r, 2 * hidden + j] + gx[r, 2 * hidden + j])
            go = _sigmoid(gh[r, 3 * hidden + j] + gx[r, 3 * hidden + j])
            c = gf * (np.float64(c32[r, j]) * keep[r]) + gi * gg
            c_out32[r, j] = c
            h_out32[r, j] = go * math.tanh(c)


@njit(**JIT)
def policy_step(obs32, keep,
                pi_w0t, pi_b0, pi_w1t, pi_b1, pi_w2t, pi_b2, pi_wiht, pi_whht, pi_bih, pi_bhh,
                vf_w0t, vf_b0, vf_w1t, vf_b1, vf_w2t, vf_b2, vf_wiht, vf_whht, vf_bih, vf_bhh,
                act_wt, act_b, std, val_wt, val_b,
                h_pi32, c_pi32, h_vf32, c_vf32, noise32,
                obs, x, u, v, hk, gh, gx, h64, mean, value,
                actions32, values32, log_probs32, h_pi_out32, c_pi_out32, h_vf_out32, c_vf_out32):
    """The rollout step of the module docstring for n rows.

    obs32 (n, obs_dim) float32; keep (n,) float64, 1 - episode_start; the actor's and the critic's parameters
    (float64, transposed); std (A,) = exp(log_std); states (n, H) float32 in; noise32 (n, A) float32 standard
    normal draws. Scratch (float64): obs (n, obs_dim), x, u, v (n, width), hk, h64 (n, H), gh, gx (n, 4 H),
    mean (n, A), value (n, 1). Outputs (float32): actions32 (n, A), values32 (n, 1), log_probs32 (n,), the new
    states (n, H).
    """
    n, obs_dim = obs32.shape
    for r in range(n):
        for k in range(obs_dim):
            obs[r, k] = obs32[r, k]
    hidden = h_pi32.shape[1]
    # actor: features, LSTM, Gaussian head
    _residual_features(obs, pi_w0t, pi_b0, pi_w1t, pi_b1, pi_w2t, pi_b2, x, u, v)
    _lstm_step(x, h_pi32, c_pi32, keep, pi_wiht, pi_whht, pi_bih, pi_bhh, hk, gh, gx, h_pi_out32, c_pi_out32)
    for r in range(n):
        for j in range(hidden):
            h64[r, j] = h_pi_out32[r, j]
    _dense(h64, act_wt, act_b, mean, False)
    n_act = mean.shape[1]
    for r in range(n):
        total = 0.0
        for j in range(n_act):
            a32 = np.float32(mean[r, j] + std[j] * np.float64(noise32[r, j]))
            actions32[r, j] = a32
            d = np.float64(a32) - mean[r, j]
            total += -(d * d) / (2.0 * std[j] * std[j]) - math.log(std[j]) - _LOG_SQRT_2PI
        log_probs32[r] = total
    # critic: features, LSTM, value head
    _residual_features(obs, vf_w0t, vf_b0, vf_w1t, vf_b1, vf_w2t, vf_b2, x, u, v)
    _lstm_step(x, h_vf32, c_vf32, keep, vf_wiht, vf_whht, vf_bih, vf_bhh, hk, gh, gx, h_vf_out32, c_vf_out32)
    for r in range(n):
        for j in range(hidden):
            h64[r, j] = h_vf_out32[r, j]
    _dense(h64, val_wt, val_b, value, False)
    for r in range(n):
        values32[r, 0] = value[r, 0]
