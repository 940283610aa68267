"""A leaner RecurrentPPO for the recurrent variants: the same PPO, one fused policy step per vectorised step and
one LSTM call per update batch.

sb3-contrib's ``RecurrentPPO.collect_rollouts`` calls the whole policy module once per vectorised step: two
features extractors, two ``nn.LSTM`` calls through ``_process_sequence``, a ``torch.distributions.Normal`` with
its argument checks, then a log-probability. For LSTM-ResB's tiny networks that is dozens of PyTorch operator
calls of a few microseconds each, about 1 ms of the learner's CPU per vectorised step, which is more than the
arithmetic. Its update steps the LSTM through each batch one time step at a time (``process_sequence``).
:class:`LeanRecurrentPPO` is ``RecurrentPPO`` with those two things replaced: the rollout's policy step is one
Numba call (:class:`RolloutForward`, ``trainer/rollout_kernels.py``) on the policy's own parameters, with the
rest of the step (clipping, ``env.step``, callbacks, the truncation bootstrap, the rollout buffer, the last
values) as sb3-contrib does it, in its order; the update's LSTM runs once over the padded batch.

What is computed does not change, up to float32 rounding:

* the actions are mean + std * noise with the noise drawn from torch's default generator exactly as
  ``torch.distributions.Normal.rsample`` draws it (one ``randn`` of shape (n_envs, action_dim) per step), so
  the same seed gives the same random stream; actions, values, log-probabilities and LSTM states agree with
  sb3-contrib's forward to its float32 rounding (the kernel computes in float64: within a float32 ulp of the
  exact step); ``tests/trainer/test_rollout.py`` compares both and the whole rollout buffer;
* the update is RecurrentPPO's (``train``: batches, loss, clipping, optimiser); its values and log-probabilities
  agree with sb3-contrib's to float32 rounding and its gradients to float32 summation order. A run is therefore
  not bit for bit an sb3-contrib run: Adam turns rounding-level differences of near-zero gradient components
  into steps of up to the learning rate, as any change of BLAS or thread count does;
* the saved files and the policy class are sb3-contrib's: a model trained by ``LeanRecurrentPPO`` is a
  ``MlpLstmPolicy`` in its zip and loads with ``sb3_contrib.RecurrentPPO.load``, ``TrainedPolicy`` and the
  export;
* policies of another structure (``frenetix-rl``'s MLP heads and FlattenExtractor, gSDE, a GPU device, dict
  observations) take sb3-contrib's rollout loop (``RolloutForward.unsupported`` says why); their update uses
  ``process_sequence`` too.

Non-finite actions (a diverged policy) stop the rollout with a ValueError naming them, where PyTorch's argument
checks would have raised in ``Normal`` (the learner turns those checks off: ``configure_learner_torch``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib import RecurrentPPO
from sb3_contrib.common.recurrent.buffers import RecurrentRolloutBuffer
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from sb3_contrib.common.recurrent.type_aliases import RNNStates
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.utils import obs_as_tensor
from torch import nn

from mhhtof.trainer.networks import ResBlock, ResidualExtractor
from mhhtof.trainer.rollout_kernels import policy_step


_STOCK_PROCESS_SEQUENCE = RecurrentActorCriticPolicy._process_sequence


def configure_learner_torch(threads: int) -> None:
    """PyTorch settings of the learner process: ``threads`` intra-op threads (the networks are tiny: 1 is
    fastest) and no argument validation in ``torch.distributions`` (it checks every Normal's parameters on each
    call; the values are the same without it, a NaN is caught by the rollout's own check)."""
    th.set_num_threads(threads)
    th.distributions.Distribution.set_default_validate_args(False)


def _t64(linear: nn.Linear) -> tuple[np.ndarray, np.ndarray]:
    """(weight transposed to (in, out), bias) of a Linear as C-contiguous float64 copies."""
    w = linear.weight.detach().cpu().numpy().astype(np.float64).T
    return np.ascontiguousarray(w), linear.bias.detach().cpu().numpy().astype(np.float64)


def _extractor_params(extractor: ResidualExtractor) -> tuple[np.ndarray, ...]:
    """(w0t, b0, w1t, b1, w2t, b2) of a residual extractor; the blocks stacked (n_blocks, width, width)."""
    w0t, b0 = _t64(extractor.projection[0])
    width = w0t.shape[1]
    blocks: list[ResBlock] = list(extractor.blocks)
    w1t = np.zeros((len(blocks), width, width))
    b1 = np.zeros((len(blocks), width))
    w2t = np.zeros((len(blocks), width, width))
    b2 = np.zeros((len(blocks), width))
    for i, block in enumerate(blocks):
        w1t[i], b1[i] = _t64(block.fc1)
        w2t[i], b2[i] = _t64(block.fc2)
    return w0t, b0, w1t, b1, w2t, b2


def _lstm_params(lstm: nn.LSTM) -> tuple[np.ndarray, ...]:
    """(W_ih^T (in, 4H), W_hh^T (H, 4H), b_ih, b_hh) of a one-layer LSTM, float64."""
    def arr(t: th.Tensor) -> np.ndarray:
        return t.detach().cpu().numpy().astype(np.float64)
    return (np.ascontiguousarray(arr(lstm.weight_ih_l0).T), np.ascontiguousarray(arr(lstm.weight_hh_l0).T),
            arr(lstm.bias_ih_l0), arr(lstm.bias_hh_l0))


class RolloutForward:
    """The rollout step of a ``RecurrentActorCriticPolicy`` of LSTM-ResB's structure for ``n_envs`` rows
    (``trainer/rollout_kernels.py``): ``sync`` copies the parameters (after every update), ``step`` computes
    one vectorised step and keeps the new LSTM states. Buffers are preallocated; ``step``'s outputs are
    overwritten by the next step."""

    def __init__(self, policy: Any, n_envs: int) -> None:
        reason = self.unsupported(policy)
        if reason:
            raise ValueError(f"RolloutForward cannot run this policy: {reason}")
        if not (isinstance(n_envs, int) and n_envs >= 1):
            raise ValueError(f"n_envs must be an int >= 1, got {n_envs!r}")
        self.n_envs = n_envs
        self.obs_dim = int(policy.observation_space.shape[0])
        self.action_dim = int(policy.action_space.shape[0])
        self.hidden = int(policy.lstm_actor.hidden_size)
        self.width = int(policy.pi_features_extractor.features_dim)
        n, h, w = n_envs, self.hidden, self.width
        self._params: tuple[np.ndarray, ...] = ()
        # float64 scratch of the kernel
        self._scratch = (np.zeros((n, self.obs_dim)), np.zeros((n, w)), np.zeros((n, w)), np.zeros((n, w)),
                         np.zeros((n, h)), np.zeros((n, 4 * h)), np.zeros((n, 4 * h)), np.zeros((n, h)),
                         np.zeros((n, self.action_dim)), np.zeros((n, 1)))
        self._keep = np.ones(n)
        self.actions = np.zeros((n, self.action_dim), dtype=np.float32)
        """(n_envs, action_dim) float32: the latest step's actions (before clipping)."""
        self.values = np.zeros((n, 1), dtype=np.float32)
        """(n_envs, 1) float32: the latest step's values."""
        self.log_probs = np.zeros(n, dtype=np.float32)
        """(n_envs,) float32: the latest step's log-probabilities of ``actions``."""
        # LSTM states (h_pi, c_pi, h_vf, c_vf), each (1, n_envs, H) float32 as sb3-contrib's tensors: the
        # states going into the next step, and the buffers the step writes.
        self._states = tuple(np.zeros((1, n, h), dtype=np.float32) for _ in range(4))
        self._next = tuple(np.zeros((1, n, h), dtype=np.float32) for _ in range(4))

    @staticmethod
    def unsupported(policy: Any) -> str:
        """Why this policy cannot take the fused step ("" when it can)."""
        if not isinstance(policy, RecurrentActorCriticPolicy):
            return f"not a recurrent actor-critic policy ({type(policy).__name__})"
        if str(policy.device) != "cpu":
            return f"the policy is on {policy.device}, the fused step runs on the CPU"
        if not (isinstance(policy.observation_space, spaces.Box) and len(policy.observation_space.shape) == 1):
            return "the observation is not a flat Box"
        if not (isinstance(policy.action_space, spaces.Box) and len(policy.action_space.shape) == 1):
            return "the action space is not a flat Box"
        if policy.use_sde or policy.squash_output or not isinstance(policy.action_dist, DiagGaussianDistribution):
            return "the action distribution is not a plain diagonal Gaussian (gSDE or squashing)"
        if policy.share_features_extractor or policy.shared_lstm or policy.lstm_critic is None:
            return "actor and critic do not have their own extractor and LSTM"
        for ex in (policy.pi_features_extractor, policy.vf_features_extractor):
            if type(ex) is not ResidualExtractor or type(ex.projection[0]) is not nn.Linear or \
                    type(ex.projection[1]) is not nn.ReLU or any(type(b) is not ResBlock for b in ex.blocks):
                return f"the features extractor is {type(ex).__name__}, not the residual extractor"
        for lstm in (policy.lstm_actor, policy.lstm_critic):
            if lstm.num_layers != 1 or not lstm.bias or lstm.batch_first or lstm.bidirectional or \
                    lstm.proj_size != 0:
                return "the LSTM is not one plain layer with biases"
        if len(policy.mlp_extractor.policy_net) or len(policy.mlp_extractor.value_net):
            return "the policy has layers between the LSTM and the heads (net_arch)"
        if policy.action_net.bias is None or policy.value_net.bias is None:
            return "a head has no bias"
        return ""

    def sync(self, policy: Any) -> None:
        """Copy the policy's current parameters (float64, transposed) for the kernel."""
        pi = _extractor_params(policy.pi_features_extractor) + _lstm_params(policy.lstm_actor)
        vf = _extractor_params(policy.vf_features_extractor) + _lstm_params(policy.lstm_critic)
        act_wt, act_b = _t64(policy.action_net)
        val_wt, val_b = _t64(policy.value_net)
        std = np.exp(policy.log_std.detach().cpu().numpy().astype(np.float64))
        self._params = pi + vf + (act_wt, act_b, std, val_wt, val_b)

    def load_states(self, states: RNNStates) -> None:
        """Set the LSTM states going into the next step from sb3-contrib's ``RNNStates`` (tensors (1, n, H))."""
        for dst, src in zip(self._states, (*states.pi, *states.vf)):
            dst[:] = src.detach().cpu().numpy()

    def states(self, copy: bool = True) -> RNNStates:
        """The LSTM states going into the next step as ``RNNStates`` of tensors (1, n_envs, H); ``copy=False``:
        views of this object's buffers, valid until the step after next."""
        t = [th.from_numpy(s.copy() if copy else s) for s in self._states]
        return RNNStates((t[0], t[1]), (t[2], t[3]))

    def step(self, obs: np.ndarray, episode_starts: np.ndarray, noise: np.ndarray) -> None:
        """One step: obs (n_envs, obs_dim), episode_starts (n_envs,) bool (reset the states of those rows),
        noise (n_envs, action_dim) float32 standard normal. Fills ``actions``, ``values``, ``log_probs`` and
        the new states (``advance`` makes them the current ones). ValueError on non-finite actions."""
        if not self._params:
            raise RuntimeError("RolloutForward.step before sync")
        obs32 = np.ascontiguousarray(obs, dtype=np.float32)
        if obs32.shape != (self.n_envs, self.obs_dim):
            raise ValueError(f"obs must have shape {(self.n_envs, self.obs_dim)}, got {obs32.shape}")
        keep = self._keep
        keep[:] = episode_starts
        np.subtract(1.0, keep, out=keep)
        s, nx = self._states, self._next
        policy_step(obs32, keep, *self._params, s[0][0], s[1][0], s[2][0], s[3][0],
                    np.ascontiguousarray(noise, dtype=np.float32), *self._scratch,
                    self.actions, self.values, self.log_probs, nx[0][0], nx[1][0], nx[2][0], nx[3][0])
        if not np.isfinite(self.actions).all():
            raise ValueError("the policy produced non-finite actions (NaN or inf): its parameters or the "
                             "observation hold non-finite values (a diverged update?)")

    def next_states(self) -> RNNStates:
        """The states the latest step computed, as views (valid until the step after next)."""
        t = [th.from_numpy(s) for s in self._next]
        return RNNStates((t[0], t[1]), (t[2], t[3]))

    def advance(self) -> None:
        """Make the latest step's new states the states going into the next step."""
        self._states, self._next = self._next, self._states


def process_sequence(features: th.Tensor, lstm_states: tuple[th.Tensor, th.Tensor], episode_starts: th.Tensor,
                     lstm: nn.LSTM) -> tuple[th.Tensor, tuple[th.Tensor, th.Tensor]]:
    """``RecurrentActorCriticPolicy._process_sequence`` with one LSTM call per batch of sequences.

    sb3-contrib steps the LSTM through a batch one time step at a time (a call of its own per step, each
    masking the states by 1 - episode_start) as soon as any sequence of the batch starts an episode, which the
    update's batches always do. Its recurrent buffer starts a new sequence at every episode start, so a start
    can only be a sequence's first step: masking the initial states once and running the whole padded batch
    through one call is the same computation (values and gradients agree to float32 rounding: the LSTM
    kernel sums in another order, ``tests/trainer/test_rollout.py``). A batch with a start later in a sequence
    is handed to sb3-contrib's own loop.
    """
    n_seq = lstm_states[0].shape[1]
    starts = episode_starts.reshape((n_seq, -1)).swapaxes(0, 1)  # (max length, n_seq)
    if starts.shape[0] > 1 and bool((starts[1:] != 0.0).any()):
        return _STOCK_PROCESS_SEQUENCE(features, lstm_states, episode_starts, lstm)
    sequence = features.reshape((n_seq, -1, lstm.input_size)).swapaxes(0, 1)  # (max length, n_seq, features)
    keep = (1.0 - starts[0]).view(1, n_seq, 1)
    output, states = lstm(sequence, (keep * lstm_states[0], keep * lstm_states[1]))
    return th.flatten(output.transpose(0, 1), start_dim=0, end_dim=1), states


class LeanRecurrentPPO(RecurrentPPO):
    """sb3-contrib's RecurrentPPO with the rollout's policy step fused and the update's LSTM run once per batch
    (module docstring, ``process_sequence``); the loss, the optimiser and the saved model are RecurrentPPO's."""

    _rollout_forward: RolloutForward | None = None

    def _setup_model(self) -> None:
        super()._setup_model()
        # an instance attribute, so the policy's class (and what a saved zip records) stays sb3-contrib's
        self.policy._process_sequence = process_sequence

    def _excluded_save_params(self) -> list[str]:
        # the fused step's parameter copies and buffers are rebuilt on demand, never saved: the zip stays
        # RecurrentPPO's
        return [*super()._excluded_save_params(), "_rollout_forward"]

    def _fused_forward(self, env: Any) -> RolloutForward | None:
        if RolloutForward.unsupported(self.policy) or not isinstance(self.action_space, spaces.Box):
            return None
        fwd = self._rollout_forward
        if fwd is None or fwd.n_envs != env.num_envs:
            fwd = self._rollout_forward = RolloutForward(self.policy, env.num_envs)
        return fwd

    def collect_rollouts(self, env, callback, rollout_buffer, n_rollout_steps: int) -> bool:
        """Fill ``rollout_buffer`` with ``n_rollout_steps`` steps per environment, as
        ``RecurrentPPO.collect_rollouts`` does, with the fused policy step (module docstring)."""
        fwd = self._fused_forward(env)
        if fwd is None or self.use_sde:
            return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
        if not isinstance(rollout_buffer, RecurrentRolloutBuffer):
            raise ValueError(f"{type(rollout_buffer).__name__} does not support a recurrent policy")
        if self._last_obs is None:
            raise RuntimeError("no previous observation: call learn(), which resets the environments")
        self.policy.set_training_mode(False)
        fwd.sync(self.policy)
        fwd.load_states(self._last_lstm_states)
        n_envs = env.num_envs
        noise_shape = (n_envs, fwd.action_dim)
        low, high = self.action_space.low, self.action_space.high
        n_steps = 0
        rollout_buffer.reset()
        callback.on_rollout_start()
        try:
            while n_steps < n_rollout_steps:
                noise = th.randn(noise_shape, dtype=th.float32)  # what Normal.rsample draws
                fwd.step(self._last_obs, self._last_episode_starts, noise.numpy())
                actions = fwd.actions
                values, log_probs = th.from_numpy(fwd.values), th.from_numpy(fwd.log_probs)
                lstm_states = fwd.next_states()
                clipped_actions = np.clip(actions, low, high)
                new_obs, rewards, dones, infos = env.step(clipped_actions)
                self.num_timesteps += n_envs
                callback.update_locals(locals())
                if not callback.on_step():
                    return False
                self._update_info_buffer(infos, dones)
                n_steps += 1
                # a truncated episode: bootstrap with the value of its terminal observation (sb3 GH #633)
                for idx, done in enumerate(dones):
                    if done and infos[idx].get("terminal_observation") is not None and \
                            infos[idx].get("TimeLimit.truncated", False):
                        terminal_obs = self.policy.obs_to_tensor(infos[idx]["terminal_observation"])[0]
                        with th.no_grad():
                            terminal_state = (lstm_states.vf[0][:, idx:idx + 1, :].contiguous(),
                                              lstm_states.vf[1][:, idx:idx + 1, :].contiguous())
                            starts = th.tensor([False], dtype=th.float32)
                            terminal_value = self.policy.predict_values(terminal_obs, terminal_state, starts)[0]
                        rewards[idx] += self.gamma * terminal_value
                rollout_buffer.add(self._last_obs, actions, rewards, self._last_episode_starts, values, log_probs,
                                   lstm_states=fwd.states(copy=False))
                self._last_obs = new_obs
                self._last_episode_starts = dones
                fwd.advance()
        finally:
            self._last_lstm_states = fwd.states()  # a copy: the buffers are reused by the next rollout
        with th.no_grad():
            starts = th.tensor(dones, dtype=th.float32)
            values = self.policy.predict_values(obs_as_tensor(new_obs, self.device), self._last_lstm_states.vf,
                                                starts)
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        callback.on_rollout_end()
        return True


__all__ = ["LeanRecurrentPPO", "RolloutForward", "configure_learner_torch"]
