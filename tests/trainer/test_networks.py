"""The policy networks of SPEC §10: LSTM-ResB's shapes and independent actor/critic, the ablation variants, the
Table 5 defaults. No environment is needed: a stand-in with the env's spaces (21 observations, 6 actions)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from sb3_contrib import RecurrentPPO
from sb3_contrib.common.recurrent.type_aliases import RNNStates
from stable_baselines3.common.vec_env import DummyVecEnv

from mhhtof.trainer.networks import ResBlock, ResidualExtractor
from mhhtof.trainer.train_config import PPOConfig, TrainConfig, with_overrides
from mhhtof.trainer.variants import UNAVAILABLE_VARIANTS, VARIANTS, build_model, get_variant

OBS_DIM = 21


class _Spaces(gym.Env):
    """The MhhtofEnv's spaces, nothing else (the networks do not look at the dynamics)."""

    observation_space = gym.spaces.Box(-5.0, 5.0, (OBS_DIM,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (6,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


def _model(name: str, ppo: PPOConfig | None = None):
    return build_model(get_variant(name), DummyVecEnv([_Spaces]), ppo or PPOConfig(), seed=0, n_envs=1)


def _param_ids(*modules) -> set[int]:
    return {id(p) for m in modules for p in m.parameters()}


def test_lstm_resb_shapes():
    policy = _model("lstm-resb").policy
    for extractor in (policy.pi_features_extractor, policy.vf_features_extractor):
        assert isinstance(extractor, ResidualExtractor)
        assert extractor.n_blocks == 2
        first = extractor.projection[0]
        assert (first.in_features, first.out_features) == (OBS_DIM, 64)
        for block in extractor.blocks:
            assert isinstance(block, ResBlock)
            assert block.fc1.weight.shape == (64, 64) and block.fc2.weight.shape == (64, 64)
    for lstm in (policy.lstm_actor, policy.lstm_critic):
        assert isinstance(lstm, th.nn.LSTM)
        assert (lstm.input_size, lstm.hidden_size, lstm.num_layers) == (64, 8, 1)
    assert (policy.action_net.in_features, policy.action_net.out_features) == (8, 6)
    assert (policy.value_net.in_features, policy.value_net.out_features) == (8, 1)
    assert len(policy.mlp_extractor.policy_net) == 0 and len(policy.mlp_extractor.value_net) == 0
    assert policy.lstm_hidden_state_shape == (1, 1, 8)


def test_lstm_resb_actor_and_critic_share_no_parameter():
    policy = _model("lstm-resb").policy
    assert policy.pi_features_extractor is not policy.vf_features_extractor
    assert not policy.shared_lstm and policy.lstm_critic is not None
    actor = _param_ids(policy.pi_features_extractor, policy.lstm_actor, policy.action_net) | {id(policy.log_std)}
    critic = _param_ids(policy.vf_features_extractor, policy.lstm_critic, policy.value_net)
    assert actor.isdisjoint(critic)
    assert actor | critic == _param_ids(policy)  # nothing else (SB3's features_extractor is the actor's)


def test_lstm_resb_value_loss_moves_no_actor_parameter():
    """Independent parameters in practice: the gradient of the value reaches only the critic."""
    policy = _model("lstm-resb").policy
    obs = th.randn(4, OBS_DIM)
    zeros = th.zeros(1, 4, 8)
    states = RNNStates((zeros, zeros), (zeros.clone(), zeros.clone()))
    values, _, _ = policy.evaluate_actions(obs, th.zeros(4, 6), states, th.zeros(4))
    policy.zero_grad()
    values.sum().backward()
    actor = list(policy.pi_features_extractor.parameters()) + list(policy.lstm_actor.parameters()) + \
        list(policy.action_net.parameters())
    assert all(p.grad is None or not p.grad.any() for p in actor)
    assert any(p.grad is not None and p.grad.any() for p in policy.lstm_critic.parameters())


def test_resblock_is_relu_of_identity_when_its_branch_is_zero():
    block = ResBlock(4)
    with th.no_grad():
        block.fc2.weight.zero_()
        block.fc2.bias.zero_()
    x = th.tensor([[-1.0, 0.5, 2.0, -3.0]])
    assert th.equal(block(x), th.relu(x))


def test_ablation_variants():
    lstm8 = _model("lstm8").policy
    assert lstm8.pi_features_extractor.n_blocks == 0 and lstm8.vf_features_extractor.n_blocks == 0
    assert lstm8.lstm_actor.hidden_size == 8 and lstm8.lstm_critic.hidden_size == 8

    resb = _model("resb")
    assert type(resb).__name__ == "PPO"
    assert resb.policy.pi_features_extractor.n_blocks == 2
    assert resb.policy.pi_features_extractor is not resb.policy.vf_features_extractor
    assert [m.out_features for m in resb.policy.mlp_extractor.policy_net if isinstance(m, th.nn.Linear)] == [8]
    assert not hasattr(resb.policy, "lstm_actor")

    mlp = _model("ppo-mlp")
    assert type(mlp).__name__ == "PPO"
    assert [m.out_features for m in mlp.policy.mlp_extractor.policy_net if isinstance(m, th.nn.Linear)] == [64, 64]
    assert [m.out_features for m in mlp.policy.mlp_extractor.value_net if isinstance(m, th.nn.Linear)] == [64, 64]

    frenetix = _model("frenetix-rl")
    assert isinstance(frenetix, RecurrentPPO)  # LeanRecurrentPPO (trainer/rollout.py)
    assert frenetix.policy.lstm_actor.hidden_size == 256 and frenetix.policy.lstm_critic.hidden_size == 256
    assert frenetix.policy.lstm_actor.input_size == OBS_DIM  # FlattenExtractor: the LSTM sees the observation


@pytest.mark.parametrize("name", sorted(UNAVAILABLE_VARIANTS))
def test_other_recurrent_cells_are_refused_with_the_reason(name):
    with pytest.raises(ValueError, match="hard-codes nn.LSTM"):
        get_variant(name)
    with pytest.raises(ValueError, match="unknown variant"):
        get_variant("bi-lstm-resb")


def test_ppo_defaults_are_table5():
    ppo = PPOConfig()
    assert (ppo.learning_rate, ppo.clip_range, ppo.gamma, ppo.gae_lambda, ppo.batch_size, ppo.n_epochs,
            ppo.ent_coef) == (3e-4, 0.1, 0.80, 0.97, 2352, 5, 0.01)
    # 2352 steps per update whatever the number of environments, one full minibatch
    assert (ppo.n_steps(1), ppo.n_steps(2), ppo.n_steps(16)) == (2352, 1176, 147)
    assert ppo.minibatch_size(2) == 2352
    model = _model("lstm-resb")
    assert (model.n_steps, model.batch_size, model.n_epochs, model.gamma, model.gae_lambda) == (2352, 2352, 5,
                                                                                               0.80, 0.97)
    assert model.clip_range(1.0) == 0.1 and model.ent_coef == 0.01 and model.learning_rate == 3e-4


def test_configs_validate_and_parse_overrides():
    with pytest.raises(ValueError, match="gamma"):
        PPOConfig(gamma=1.5)
    with pytest.raises(ValueError, match="profile"):
        TrainConfig(profile="bicycle")
    assert with_overrides(PPOConfig(), ["gamma=0.97", "target_kl=none"]).gamma == 0.97
    assert with_overrides(TrainConfig(), ["eval_max_scenarios=3", "shard_train_scenarios=false"]) \
        .shard_train_scenarios is False
    with pytest.raises(ValueError, match="no setting"):
        with_overrides(PPOConfig(), ["gama=0.9"])


def test_every_listed_variant_builds_and_predicts():
    for name in VARIANTS:
        model = _model(name, PPOConfig(rollout_steps=16, batch_size=8))
        action, _ = model.predict(np.zeros((1, OBS_DIM), np.float32), episode_start=np.ones(1, bool),
                                  deterministic=True)
        assert action.shape == (1, 6) and np.all(np.abs(action) <= 1.0)


@pytest.mark.parametrize("name", ["lstm-resb", "ppo-mlp"])
def test_zero_action_init_starts_every_variant_at_the_fixed_weights(name):
    ppo = PPOConfig(rollout_steps=16, batch_size=8, zero_action_init=True)
    model = _model(name, ppo)
    obs = np.random.default_rng(0).uniform(-3, 3, (5, OBS_DIM)).astype(np.float32)
    state, start = None, np.ones(1, bool)
    for row in obs:
        action, state = model.predict(row[None], state=state, episode_start=start, deterministic=True)
        start = np.zeros(1, bool)
        np.testing.assert_array_equal(action, 0.0)
    # without it, the untrained mean action is small but not zero (it would integrate into the weights)
    plain, _ = _model(name, PPOConfig(rollout_steps=16, batch_size=8)).predict(
        obs[:1], episode_start=np.ones(1, bool), deterministic=True)
    assert np.any(plain != 0.0)
