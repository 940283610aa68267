"""The policy variants of the ablation (SPEC §10) and how each becomes an SB3 model.

* ``lstm-resb`` (ours), sb3-contrib RecurrentPPO: Linear(obs->64), ReLU, 2 x ResBlock(64) -> LSTM(64->8) ->
  Linear(8->6) (actor) / Linear(8->1) (critic).
* ``lstm8``, RecurrentPPO: Linear(obs->64), ReLU -> LSTM(64->8) -> the heads (the ResBlocks removed; the LSTM sees
  the same 64 ReLU features).
* ``resb``, SB3 PPO: Linear(obs->64), ReLU, 2 x ResBlock(64) -> Linear(64->8), tanh -> the heads (the LSTM replaced
  by a dense layer of its width and output range).
* ``ppo-mlp``, SB3 PPO: SB3's MlpPolicy, 64-64 tanh.
* ``frenetix-rl``, RecurrentPPO: sb3-contrib's MlpLstmPolicy as TUM-AVS/Frenetix-RL builds it
  (``RecurrentPPO("MlpLstmPolicy", ...)`` without policy_kwargs): LSTM(obs->256), then 64-64 tanh.

Actor and critic have independent parameters in every variant: their own features extractor
(``share_features_extractor=False``; FlattenExtractor has none), their own LSTM (``shared_lstm=False``,
``enable_critic_lstm=True``), their own layers (``net_arch=dict(pi=..., vf=...)``). Every variant trains with the
same PPO settings (Table 5), so the comparison isolates the network; Frenetix-RL's own ppo2.yml differs
(gamma 0.97, GAE 0.99, n_steps 147 with 4 environments) and is not used.

The recurrent variants train with ``LeanRecurrentPPO`` (trainer/rollout.py): RecurrentPPO with the rollout's
per-step policy call fused into one Numba pass for LSTM-ResB and lstm8 (frenetix-rl keeps sb3-contrib's loop)
and the update's LSTM run once per batch; the same loss and optimiser, the same saved model (a stock
``MlpLstmPolicy`` that ``RecurrentPPO.load`` reads).

``gru-resb`` and ``rnn-resb`` are not provided: sb3-contrib's RecurrentActorCriticPolicy builds ``nn.LSTM``
itself and its rollout buffer and ``predict`` carry (h, c) pairs; there is no option for another cell. They are
listed in ``UNAVAILABLE_VARIANTS`` with that reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from mhhtof.trainer.train_config import PPOConfig

#: LSTM width of LSTM-ResB and lstm8 (SPEC §10, the paper's "eight hidden units").
LSTM_HIDDEN = 8
#: sb3-contrib's MlpLstmPolicy default, which Frenetix-RL keeps.
FRENETIX_LSTM_HIDDEN = 256

_NO_OTHER_CELL = ("sb3-contrib's RecurrentPPO hard-codes nn.LSTM (RecurrentActorCriticPolicy builds lstm_actor/"
                  "lstm_critic as nn.LSTM and its buffer stores (h, c) pairs), so a {cell} cannot be given to it; "
                  "not provided (see trainer/variants.py)")
UNAVAILABLE_VARIANTS: dict[str, str] = {
    "gru-resb": _NO_OTHER_CELL.format(cell="GRU"),
    "rnn-resb": _NO_OTHER_CELL.format(cell="plain RNN cell"),
}


@dataclass(frozen=True)
class VariantSpec:
    """One policy variant: its algorithm and network."""

    name: str
    """Variant name (``mhhtof train --variant``)."""
    recurrent: bool
    """True: sb3-contrib RecurrentPPO with an LSTM; False: SB3 PPO."""
    description: str
    """One line for tables and the run folder."""
    residual_blocks: int | None
    """ResBlocks of the residual extractor; None: no residual extractor (SB3's FlattenExtractor)."""
    lstm_hidden: int | None
    """LSTM hidden units (None for PPO)."""
    net_arch_pi: tuple[int, ...]
    """Actor layers between the extractor/LSTM and the action head."""
    net_arch_vf: tuple[int, ...]
    """Critic layers between the extractor/LSTM and the value head."""
    activation: str
    """Activation of those layers: "tanh" or "relu"."""

    @property
    def algorithm(self) -> str:
        return "RecurrentPPO" if self.recurrent else "PPO"

    def policy_kwargs(self, ppo: PPOConfig) -> dict[str, Any]:
        """SB3 ``policy_kwargs`` of this variant."""
        from torch import nn

        from mhhtof.trainer.networks import RESIDUAL_WIDTH, ResidualExtractor

        kwargs: dict[str, Any] = {
            "net_arch": {"pi": list(self.net_arch_pi), "vf": list(self.net_arch_vf)},
            "activation_fn": {"tanh": nn.Tanh, "relu": nn.ReLU}[self.activation],
            "share_features_extractor": False,
            "ortho_init": ppo.ortho_init,
            "log_std_init": ppo.log_std_init,
        }
        if self.residual_blocks is not None:
            kwargs["features_extractor_class"] = ResidualExtractor
            kwargs["features_extractor_kwargs"] = {"width": RESIDUAL_WIDTH, "n_blocks": self.residual_blocks}
        if self.recurrent:
            kwargs.update(lstm_hidden_size=self.lstm_hidden, n_lstm_layers=1, shared_lstm=False,
                          enable_critic_lstm=True)
        return kwargs

    def as_record(self) -> dict[str, Any]:
        """JSON-able description for the run folder."""
        return {"name": self.name, "algorithm": self.algorithm, "policy": self.policy_name,
                "description": self.description, "residual_blocks": self.residual_blocks,
                "lstm_hidden": self.lstm_hidden, "net_arch": {"pi": list(self.net_arch_pi),
                                                               "vf": list(self.net_arch_vf)},
                "activation": self.activation, "share_features_extractor": False,
                "shared_lstm": False if self.recurrent else None,
                "enable_critic_lstm": True if self.recurrent else None}

    @property
    def policy_name(self) -> str:
        return "MlpLstmPolicy" if self.recurrent else "MlpPolicy"


VARIANTS: dict[str, VariantSpec] = {v.name: v for v in (
    VariantSpec("lstm-resb", True, "ours: 2 ResBlocks(64) + LSTM(8), independent actor and critic",
                residual_blocks=2, lstm_hidden=LSTM_HIDDEN, net_arch_pi=(), net_arch_vf=(), activation="relu"),
    VariantSpec("lstm8", True, "ablation: LSTM(8) on Linear(obs->64)+ReLU, no ResBlocks",
                residual_blocks=0, lstm_hidden=LSTM_HIDDEN, net_arch_pi=(), net_arch_vf=(), activation="relu"),
    VariantSpec("resb", False, "ablation: 2 ResBlocks(64), a dense tanh layer of 8 instead of the LSTM (PPO)",
                residual_blocks=2, lstm_hidden=None, net_arch_pi=(LSTM_HIDDEN,), net_arch_vf=(LSTM_HIDDEN,),
                activation="tanh"),
    VariantSpec("ppo-mlp", False, "baseline: PPO with SB3's MLP 64-64 tanh",
                residual_blocks=None, lstm_hidden=None, net_arch_pi=(64, 64), net_arch_vf=(64, 64),
                activation="tanh"),
    VariantSpec("frenetix-rl", True, "baseline: RecurrentPPO MlpLstmPolicy defaults (LSTM 256, 64-64 tanh), "
                "as Frenetix-RL", residual_blocks=None, lstm_hidden=FRENETIX_LSTM_HIDDEN,
                net_arch_pi=(64, 64), net_arch_vf=(64, 64), activation="tanh"),
)}


def get_variant(name: str) -> VariantSpec:
    """The variant called ``name``; ValueError naming the choices (or why a listed one is unavailable)."""
    if name in VARIANTS:
        return VARIANTS[name]
    if name in UNAVAILABLE_VARIANTS:
        raise ValueError(f"variant {name!r} is not available: {UNAVAILABLE_VARIANTS[name]}")
    raise ValueError(f"unknown variant {name!r}; choose one of {', '.join(VARIANTS)}")


def build_model(variant: VariantSpec, env: Any, ppo: PPOConfig, seed: int, n_envs: int, device: str = "cpu",
                algorithm: type | None = None):
    """A fresh SB3 model of ``variant`` on the vectorised ``env`` with the PPO settings ``ppo``; ``algorithm``:
    the class to build (default ``algorithm_class(variant)``; e.g. sb3-contrib's own RecurrentPPO to compare)."""
    kwargs = dict(
        learning_rate=ppo.learning_rate, n_steps=ppo.n_steps(n_envs), batch_size=ppo.minibatch_size(n_envs),
        n_epochs=ppo.n_epochs, gamma=ppo.gamma, gae_lambda=ppo.gae_lambda, clip_range=ppo.clip_range,
        normalize_advantage=ppo.normalize_advantage, ent_coef=ppo.ent_coef, vf_coef=ppo.vf_coef,
        max_grad_norm=ppo.max_grad_norm, target_kl=ppo.target_kl, policy_kwargs=variant.policy_kwargs(ppo),
        verbose=0, seed=seed, device=device)
    model = (algorithm or algorithm_class(variant))(variant.policy_name, env, **kwargs)
    if ppo.zero_action_init:   # the untrained policy acts as the fixed weights (PPOConfig.zero_action_init)
        import torch

        with torch.no_grad():
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()
    return model


def algorithm_class(variant: VariantSpec) -> type:
    """RecurrentPPO (as ``LeanRecurrentPPO``: its rollout's policy step fused, trainer/rollout.py) or PPO."""
    if variant.recurrent:
        from mhhtof.trainer.rollout import LeanRecurrentPPO
        return LeanRecurrentPPO
    from stable_baselines3 import PPO
    return PPO


__all__ = ["VariantSpec", "VARIANTS", "UNAVAILABLE_VARIANTS", "get_variant", "build_model", "algorithm_class",
           "LSTM_HIDDEN"]
