"""The actor of a trained SB3 policy as one torch module with the SPEC §13 interface, ready for tracing.

    forward(obs [1, obs_dim], h [1, 1, H], c [1, 1, H], episode_start [1]) -> (action [1, 6], h_out, c_out)

    x      = clamp((obs - mean) / std, -clip_obs, clip_obs)     VecNormalize's statistics as constants
                                                                (std = sqrt(var + epsilon)); identity without
    keep   = 1 - episode_start                                  the mask, applied to the incoming state ALWAYS
    f      = features_extractor(x)                              the actor's own (pi_features_extractor)
    recurrent:      y, (h_out, c_out) = lstm_actor(f, (h keep, c keep));  latent = policy_net(y)
    non-recurrent:  latent = policy_net(f);  h_out = h keep, c_out = c keep  (pass-through state)
    action = clamp(action_net(latent), low, high)               the deterministic (mean) action

Why the mask is written here and not taken from sb3-contrib: its ``_process_sequence`` branches in Python on
``th.all(episode_starts == 0)``; a trace follows the branch of the example input and bakes it in, so the
exported graph would ignore ``episode_start`` (or drop the input altogether). Here the multiply is
unconditional and the graph computes exactly what the recurrent policy computes in both branches (the
multiply by 1 is exact). The critic, the value head and the action distribution's log std are not exported.

The modules are the policy's own (not copies), so the export traces the trained weights themselves. The
only observation normalisation these policies see is VecNormalize's: SB3's ``preprocess_obs`` of a Box is a
float cast (``normalize_images`` acts on image spaces only), and the features extractors have no
normalisation layer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch as th
from torch import nn


@dataclass(frozen=True)
class ObsNormalization:
    """VecNormalize's observation statistics: x = clip((obs - mean) / sqrt(var + epsilon), -clip, clip)."""

    mean: np.ndarray
    """(obs_dim,) running mean of the raw observation."""
    var: np.ndarray
    """(obs_dim,) running variance of the raw observation."""
    epsilon: float
    """Added to var before the square root (VecNormalize's epsilon, 1e-8 by default)."""
    clip_obs: float
    """Clip of the normalised observation [std]."""

    @classmethod
    def from_vec_normalize(cls, vec_normalize) -> "ObsNormalization | None":
        """The statistics of a VecNormalize (None when it does not normalise observations)."""
        if vec_normalize is None or not getattr(vec_normalize, "norm_obs", False):
            return None
        rms = vec_normalize.obs_rms
        return cls(np.asarray(rms.mean, dtype=np.float64).copy(), np.asarray(rms.var, dtype=np.float64).copy(),
                   float(vec_normalize.epsilon), float(vec_normalize.clip_obs))


class _Normalize(nn.Module):
    """In float64, then cast to float32, as VecNormalize (float64) and the policy's tensor conversion do: a
    feature whose variance is tiny (std near sqrt(epsilon)) would otherwise amplify float32 rounding of
    obs - mean by 1/std into the network's input."""

    def __init__(self, stats: ObsNormalization) -> None:
        super().__init__()
        self.register_buffer("mean", th.tensor(stats.mean, dtype=th.float64).reshape(1, -1))
        self.register_buffer("std", th.tensor(np.sqrt(stats.var + stats.epsilon), dtype=th.float64).reshape(1, -1))
        self.clip = float(stats.clip_obs)

    def forward(self, obs: th.Tensor) -> th.Tensor:
        return th.clamp((obs.double() - self.mean) / self.std, -self.clip, self.clip).float()


class ActorGraph(nn.Module):
    """The exported actor (module docstring). ``policy``: an SB3 ActorCriticPolicy or sb3-contrib
    RecurrentActorCriticPolicy with a Box action space and a diagonal Gaussian; ``hidden_size`` of the
    pass-through state for a non-recurrent policy."""

    def __init__(self, policy, normalization: ObsNormalization | None, pass_through_hidden: int = 8) -> None:
        super().__init__()
        from stable_baselines3.common.distributions import DiagGaussianDistribution

        if not isinstance(policy.action_dist, DiagGaussianDistribution):
            raise ValueError(f"only Gaussian (Box) policies export; this one has {type(policy.action_dist).__name__}")
        if getattr(policy, "squash_output", False):
            raise ValueError("a policy with squashed (tanh) output does not export: its mean is not its action")
        if getattr(policy, "normalize_images", False) and len(policy.observation_space.shape) != 1:
            raise ValueError("only flat observations export")
        low = np.asarray(policy.action_space.low, dtype=np.float64)
        high = np.asarray(policy.action_space.high, dtype=np.float64)
        if not (np.all(low == low[0]) and np.all(high == high[0])):
            raise ValueError("the action bounds must be one interval for every entry")
        self.low, self.high = float(low[0]), float(high[0])
        self.normalization = normalization
        self.normalize = _Normalize(normalization) if normalization is not None else nn.Identity()
        self.extractor = policy.pi_features_extractor
        self.policy_net = policy.mlp_extractor.policy_net
        self.action_net = policy.action_net
        self.lstm = getattr(policy, "lstm_actor", None)
        if self.lstm is not None:
            if self.lstm.num_layers != 1 or self.lstm.bidirectional or self.lstm.batch_first:
                raise ValueError("only a one-layer, unidirectional, sequence-first LSTM exports")
            self.hidden_size = int(self.lstm.hidden_size)
        else:
            self.hidden_size = int(pass_through_hidden)
        self.obs_dim = int(policy.observation_space.shape[0])
        self.action_dim = int(policy.action_space.shape[0])

    @property
    def recurrent(self) -> bool:
        return self.lstm is not None

    def forward(self, obs: th.Tensor, h: th.Tensor, c: th.Tensor, episode_start: th.Tensor):
        keep = 1.0 - episode_start  # [1], broadcast over [1, 1, H]
        h_in = h * keep
        c_in = c * keep
        features = self.extractor(self.normalize(obs))  # (1, features_dim)
        if self.lstm is not None:
            out, (h_out, c_out) = self.lstm(features.unsqueeze(0), (h_in, c_in))
            latent = self.policy_net(out.squeeze(0))
        else:
            latent = self.policy_net(features)
            h_out, c_out = h_in, c_in
        action = th.clamp(self.action_net(latent), self.low, self.high)
        return action, h_out, c_out

    def example_inputs(self) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor]:
        """Inputs for the trace: a mid-episode step (episode_start 0) with a non-zero state."""
        gen = th.Generator().manual_seed(0)
        return (th.randn(1, self.obs_dim, generator=gen), th.randn(1, 1, self.hidden_size, generator=gen),
                th.randn(1, 1, self.hidden_size, generator=gen), th.zeros(1))


__all__ = ["ActorGraph", "ObsNormalization"]
