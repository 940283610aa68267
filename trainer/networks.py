"""The residual features extractor of LSTM-ResB (SPEC §10, paper Tables 2–3 and the remark after eq. for h_t).

    x (obs_dim,) -> Linear(obs_dim -> 64) -> ReLU -> ResBlock(64) -> ResBlock(64) -> (64,)
    ResBlock(x) = ReLU(x + Linear(ReLU(Linear(x))))        (identity shortcut, no normalisation)

The paper's tables give "Linear (4 -> 32), ResBlock x2, output 100" and "LSTM (100 -> 8)", which cannot all hold
(a 32-wide block with an identity shortcut outputs 32); SPEC §10 fixes one width, 64, for the projection and
both blocks. Actor and critic each get their own instance (``share_features_extractor=False``): the paper's
"parameters are fully independent".

``n_blocks=0`` keeps only the projection (the ``lstm8`` ablation: the LSTM sees the same 64-wide ReLU
features, without the residual blocks).
"""

from __future__ import annotations

import gymnasium as gym
import torch as th
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

#: Width of the projection and of the residual blocks (SPEC §10).
RESIDUAL_WIDTH = 64
#: Residual blocks of LSTM-ResB (SPEC §10: "2 x ResBlock(64)").
RESIDUAL_BLOCKS = 2


class ResBlock(nn.Module):
    """Linear–ReLU–Linear plus the identity, then ReLU; ``width`` in and out."""

    def __init__(self, width: int) -> None:
        super().__init__()
        if not (isinstance(width, int) and width >= 1):
            raise ValueError(f"ResBlock width must be an int >= 1, got {width!r}")
        self.fc1 = nn.Linear(width, width)
        self.fc2 = nn.Linear(width, width)
        self.act = nn.ReLU()

    def forward(self, x: th.Tensor) -> th.Tensor:  # x: (batch, width)
        return self.act(x + self.fc2(self.act(self.fc1(x))))


class ResidualExtractor(BaseFeaturesExtractor):
    """Linear(obs -> width), ReLU, then ``n_blocks`` ResBlocks(width); features_dim = width.

    Used as SB3's ``features_extractor_class``; the observation is a flat Box (SPEC §9, 21 or 15 features).
    """

    def __init__(self, observation_space: gym.spaces.Box, width: int = RESIDUAL_WIDTH,
                 n_blocks: int = RESIDUAL_BLOCKS) -> None:
        if len(observation_space.shape) != 1:
            raise ValueError(f"ResidualExtractor needs a flat observation, got shape {observation_space.shape}")
        if not (isinstance(n_blocks, int) and n_blocks >= 0):
            raise ValueError(f"n_blocks must be an int >= 0, got {n_blocks!r}")
        super().__init__(observation_space, features_dim=width)
        obs_dim = int(observation_space.shape[0])
        self.projection = nn.Sequential(nn.Linear(obs_dim, width), nn.ReLU())
        self.blocks = nn.Sequential(*(ResBlock(width) for _ in range(n_blocks)))

    @property
    def n_blocks(self) -> int:
        return len(self.blocks)

    def forward(self, observations: th.Tensor) -> th.Tensor:  # (batch, obs_dim) -> (batch, width)
        return self.blocks(self.projection(observations))


__all__ = ["ResBlock", "ResidualExtractor", "RESIDUAL_WIDTH", "RESIDUAL_BLOCKS"]
