"""The fused rollout step (trainer/rollout.py) against sb3-contrib's own forward and rollout loop.

* ``RolloutForward.step`` gives sb3-contrib's actions, values, log-probabilities and LSTM states for the same
  torch RNG state, on random parameters, observations, states and episode starts (LSTM-ResB and lstm8);
* ``LeanRecurrentPPO`` fills the same rollout buffer as ``RecurrentPPO`` from the same seed (episode ends,
  truncations with their bootstrap, the last values and advantages), and continues the same random stream;
* a model trained by it is a stock ``MlpLstmPolicy`` zip that ``sb3_contrib.RecurrentPPO.load`` reads;
* a policy of another structure (frenetix-rl) takes sb3-contrib's loop; non-finite actions raise.

The rollout-loop comparison uses an environment whose observations do not depend on the actions (a seeded
random walk with fixed episode lengths): the two loops then see the same observations, so any difference in
the buffers is the loop's. The real environment runs through the lean loop in tests/trainer/test_train.py.
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from sb3_contrib import RecurrentPPO
from sb3_contrib.common.recurrent.type_aliases import RNNStates
from stable_baselines3.common.vec_env import DummyVecEnv

from mhhtof.trainer.rollout import LeanRecurrentPPO, RolloutForward, process_sequence
from mhhtof.trainer.train_config import PPOConfig
from mhhtof.trainer.variants import build_model, get_variant

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference.ref_rollout import ref_policy_step  # noqa: E402

OBS_DIM = 21
#: sb3-contrib's float32 rounding through 64-wide layers and the LSTM: up to a few 1e-6 on the LSTM states,
#: depending on the thread count (MKL's kernels). The kernel computes in float64 and stays within a float32 ulp
#: of the float64 reference (below), so every difference to sb3-contrib is sb3-contrib's own rounding.
TOL = dict(rtol=1e-6, atol=5e-6)


class RandomWalk(gym.Env):
    """Observations from its own seeded random walk (independent of the actions), reward = a fixed function of
    the action, episodes that end after 7 + (seed % 5) steps: terminated on odd episodes, truncated on even
    ones (TimeLimit, so the rollout bootstraps them)."""

    observation_space = gym.spaces.Box(-5.0, 5.0, (OBS_DIM,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (6,), np.float32)

    def __init__(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._length = 7 + seed % 5
        self._episode = 0
        self._t = 0
        self._x = np.zeros(OBS_DIM, dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        self._episode += 1
        self._x = self._rng.normal(0.0, 1.0, OBS_DIM).astype(np.float32)
        return self._x.copy(), {}

    def step(self, action):
        self._t += 1
        self._x = np.clip(self._x + self._rng.normal(0.0, 0.3, OBS_DIM), -5, 5).astype(np.float32)
        reward = float(-np.sum(np.square(np.asarray(action, dtype=np.float64) - 0.1)))
        end = self._t >= self._length
        terminated, truncated = end and self._episode % 2 == 1, end and self._episode % 2 == 0
        return self._x.copy(), reward, terminated, truncated, {}


def _venv(n_envs: int) -> DummyVecEnv:
    return DummyVecEnv([lambda k=k: RandomWalk(k) for k in range(n_envs)])


def _randomise(policy, seed: int, scale: float = 0.05) -> None:
    """Parameters away from their initialisation (biases and log_std too), as after some training."""
    gen = th.Generator().manual_seed(seed)
    with th.no_grad():
        for p in policy.parameters():
            p.add_(scale * th.randn(p.shape, generator=gen))


@pytest.mark.parametrize("variant", ["lstm-resb", "lstm8"])
def test_fused_step_matches_sb3_contrib_forward(variant):
    n = 5
    model = build_model(get_variant(variant), _venv(n), PPOConfig(), seed=0, n_envs=n, algorithm=RecurrentPPO)
    policy = model.policy  # sb3-contrib's, untouched
    assert "_process_sequence" not in vars(policy)
    policy.set_training_mode(False)
    _randomise(policy, 1)
    fwd = RolloutForward(policy, n)
    fwd.sync(policy)
    rng = np.random.default_rng(2)
    for trial in range(20):
        obs = rng.normal(0.0, 1.5, (n, OBS_DIM)).astype(np.float32)  # VecNormalize's scale
        states = [rng.normal(0.0, 1.0, (1, n, 8)).astype(np.float32) for _ in range(4)]
        starts = rng.random(n) < (0.0 if trial % 4 == 0 else 0.4)  # some steps without any episode start
        rnn = RNNStates((th.tensor(states[0]), th.tensor(states[1])), (th.tensor(states[2]), th.tensor(states[3])))
        th.manual_seed(100 + trial)
        with th.no_grad():
            actions, values, log_probs, new = policy(th.tensor(obs), rnn, th.tensor(starts, dtype=th.float32))
        after_stock = th.rand(3)
        th.manual_seed(100 + trial)
        fwd.load_states(rnn)
        fwd.step(obs, starts, th.randn((n, 6), dtype=th.float32).numpy())
        after_fused = th.rand(3)
        assert th.equal(after_stock, after_fused)  # the same draws from the same generator
        th.manual_seed(100 + trial)
        exact = ref_policy_step(policy, obs, [x[0] for x in states], starts, th.randn((n, 6)).numpy())
        got = fwd.next_states()
        for key, mine, theirs in (("actions", fwd.actions, actions), ("values", fwd.values[:, 0], values[:, 0]),
                                  ("log_probs", fwd.log_probs, log_probs), ("h_pi", got.pi[0][0], new.pi[0][0]),
                                  ("c_pi", got.pi[1][0], new.pi[1][0]), ("h_vf", got.vf[0][0], new.vf[0][0]),
                                  ("c_vf", got.vf[1][0], new.vf[1][0])):
            mine, theirs = np.asarray(mine, dtype=np.float64), np.asarray(theirs, dtype=np.float64)
            np.testing.assert_allclose(mine, theirs, err_msg=key, **TOL)
            # closer to the exact step than sb3-contrib's float32 forward is, but for a float32 ulp
            ulp = 2.0 ** -23 * np.maximum(np.abs(exact[key]), 2.0 ** -3)
            assert np.all(np.abs(mine - theirs) <= np.abs(theirs - exact[key]) + 2.0 * ulp), key
        # a row that starts an episode ignores its incoming states
        if starts.any():
            fwd.load_states(RNNStates(*(tuple(th.full_like(t, 7.0) for t in pair) for pair in (rnn.pi, rnn.vf))))
            th.manual_seed(100 + trial)
            kept = fwd.actions[starts].copy()
            fwd.step(obs, starts, th.randn((n, 6), dtype=th.float32).numpy())
            np.testing.assert_array_equal(fwd.actions[starts], kept)


@pytest.mark.parametrize("variant", ["lstm-resb", "lstm8"])
def test_fused_step_matches_the_float64_reference(variant):
    """Large parameters and observations, where float32 forwards drift: the kernel stays within a float32 ulp
    of the exact step (tests/reference/ref_rollout.py)."""
    n = 4
    model = build_model(get_variant(variant), _venv(n), PPOConfig(), seed=0, n_envs=n)
    _randomise(model.policy, 3, scale=0.3)
    fwd = RolloutForward(model.policy, n)
    fwd.sync(model.policy)
    rng = np.random.default_rng(5)
    for _ in range(20):
        obs = rng.normal(0.0, 3.0, (n, OBS_DIM)).astype(np.float32)
        states = [rng.normal(0.0, 2.0, (n, 8)).astype(np.float32) for _ in range(4)]
        starts = rng.random(n) < 0.3
        noise = rng.normal(0.0, 1.0, (n, 6)).astype(np.float32)
        fwd.load_states(RNNStates((th.tensor(states[0][None]), th.tensor(states[1][None])),
                                  (th.tensor(states[2][None]), th.tensor(states[3][None]))))
        fwd.step(obs, starts, noise)
        with np.errstate(over="ignore"):
            ref = ref_policy_step(model.policy, obs, states, starts, noise)
        got = fwd.next_states()
        ulp = dict(rtol=2e-7, atol=2e-7)
        np.testing.assert_allclose(fwd.actions, ref["actions"], **ulp)
        np.testing.assert_allclose(fwd.values[:, 0], ref["values"], **ulp)
        np.testing.assert_allclose(fwd.log_probs, ref["log_probs"], rtol=2e-7, atol=1e-6)
        for key, mine in zip(("h_pi", "c_pi", "h_vf", "c_vf"), (*got.pi, *got.vf)):
            np.testing.assert_allclose(mine.numpy()[0], ref[key], err_msg=key, **ulp)


def _first_rollouts(cls, n_envs: int, n_steps: int, rollouts: int):
    # a learning rate of 1e-30: the updates run (and draw from the RNG) but leave the parameters as they are
    # (to float32), so every rollout can be compared, not only the first (an update's gradients:
    # test_update_gradients_match_sb3_contribs_step_by_step_lstm)
    ppo = PPOConfig(rollout_steps=n_envs * n_steps, batch_size=n_envs * n_steps, n_epochs=1, learning_rate=1e-30)
    venv = _venv(n_envs)
    model = build_model(get_variant("lstm-resb"), venv, ppo, seed=4, n_envs=n_envs, algorithm=cls)
    assert type(model) is cls
    buffers = []

    from stable_baselines3.common.callbacks import BaseCallback

    class Keep(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            b = self.model.rollout_buffer
            buffers.append({k: getattr(b, k).copy() for k in (
                "observations", "actions", "rewards", "episode_starts", "values", "log_probs", "advantages",
                "returns", "hidden_states_pi", "cell_states_pi", "hidden_states_vf", "cell_states_vf")})

    model.learn(total_timesteps=rollouts * n_envs * n_steps, callback=Keep())
    return buffers, th.rand(4)


def test_lean_rollouts_fill_the_buffer_recurrent_ppo_fills():
    stock, stock_after = _first_rollouts(RecurrentPPO, n_envs=3, n_steps=24, rollouts=2)
    lean, lean_after = _first_rollouts(LeanRecurrentPPO, n_envs=3, n_steps=24, rollouts=2)
    assert len(stock) == len(lean) == 2
    for s, m in zip(stock, lean):
        assert s["episode_starts"].sum() >= 6  # episodes ended (terminated and truncated) inside each rollout
        np.testing.assert_array_equal(m["observations"], s["observations"])
        np.testing.assert_array_equal(m["episode_starts"], s["episode_starts"])
        for key in ("actions", "values", "log_probs", "hidden_states_pi", "cell_states_pi", "hidden_states_vf",
                    "cell_states_vf"):
            np.testing.assert_allclose(m[key], s[key], err_msg=key, **TOL)
        # rewards carry the truncation bootstrap (gamma * value of the terminal observation)
        for key in ("rewards", "advantages", "returns"):
            np.testing.assert_allclose(m[key], s[key], err_msg=key, rtol=1e-5, atol=1e-5)
    assert th.equal(stock_after, lean_after)  # the random stream continues identically after the updates


class LongWalk(RandomWalk):
    """RandomWalk with episodes of about the T-junction's length (a rollout holds sequences of ~150 steps)."""

    def __init__(self, seed: int) -> None:
        super().__init__(seed)
        self._length = 60 + 23 * seed


def test_update_gradients_match_sb3_contribs_step_by_step_lstm():
    """One minibatch of a real rollout buffer (episode starts inside it): the update's values, log-probabilities
    and gradients are sb3-contrib's to float32 rounding (the LSTM kernels sum in another order)."""
    n = 3
    ppo = PPOConfig(rollout_steps=n * 200, batch_size=n * 200, n_epochs=1)
    model = build_model(get_variant("lstm-resb"), DummyVecEnv([lambda k=k: LongWalk(k) for k in range(n)]), ppo,
                        seed=2, n_envs=n)
    _randomise(model.policy, 4)
    model.learn(total_timesteps=n * 200)
    np.random.seed(0)
    batch = next(iter(model.rollout_buffer.get(n * 200)))
    assert batch.episode_starts.sum() >= 3
    results = []
    for fused in (True, False):
        if fused:
            model.policy._process_sequence = process_sequence
        else:
            del model.policy._process_sequence  # sb3-contrib's own (the class's static method)
        model.policy.zero_grad()
        values, log_prob, entropy = model.policy.evaluate_actions(batch.observations, batch.actions,
                                                                  batch.lstm_states, batch.episode_starts)
        mask = batch.mask > 1e-8
        loss = -(log_prob[mask] * batch.advantages[mask]).mean() + \
            ((values.flatten() - batch.returns)[mask] ** 2).mean()
        loss.backward()
        results.append((values.detach(), log_prob.detach(),
                        {k: p.grad.clone() for k, p in model.policy.named_parameters() if p.grad is not None}))
    (v1, l1, g1), (v2, l2, g2) = results
    np.testing.assert_allclose(v1.numpy(), v2.numpy(), **TOL)
    np.testing.assert_allclose(l1.numpy(), l2.numpy(), **TOL)
    assert set(g1) == set(g2) and any(k.startswith("lstm_actor") for k in g1)
    for key in g1:
        scale = float(g2[key].abs().max())
        assert float((g1[key] - g2[key]).abs().max()) <= 1e-5 * scale + 1e-9, key


def test_process_sequence_hands_a_start_inside_a_sequence_to_sb3_contrib():
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy

    lstm = th.nn.LSTM(5, 4)
    features, states = th.randn(2 * 6, 5), (th.randn(1, 2, 4), th.randn(1, 2, 4))
    starts = th.zeros(12)
    starts[3] = 1.0  # the first sequence starts an episode at its fourth step
    with th.no_grad():
        mine = process_sequence(features, states, starts, lstm)
        theirs = RecurrentActorCriticPolicy._process_sequence(features, states, starts, lstm)
    assert th.equal(mine[0], theirs[0]) and th.equal(mine[1][0], theirs[1][0])


def test_lean_model_saves_as_a_stock_recurrent_ppo(tmp_path):
    model = build_model(get_variant("lstm-resb"), _venv(2), PPOConfig(rollout_steps=32, batch_size=32, n_epochs=1),
                        seed=0, n_envs=2)
    assert isinstance(model, LeanRecurrentPPO) and vars(model.policy)["_process_sequence"] is process_sequence
    model.learn(total_timesteps=64)
    assert model._rollout_forward is not None
    model.save(tmp_path / "model.zip")
    loaded = RecurrentPPO.load(tmp_path / "model.zip", device="cpu")
    assert type(loaded) is RecurrentPPO and type(loaded.policy) is type(model.policy)
    assert type(loaded.policy).__module__.startswith("sb3_contrib")
    assert not hasattr(loaded, "_rollout_forward") or loaded._rollout_forward is None
    obs = np.random.default_rng(0).normal(size=(2, OBS_DIM)).astype(np.float32)
    a1, s1 = model.predict(obs, deterministic=True)
    a2, s2 = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a1, a2)


def test_other_structures_take_sb3_contribs_loop():
    model = build_model(get_variant("frenetix-rl"), _venv(2), PPOConfig(rollout_steps=16, batch_size=16, n_epochs=1),
                        seed=0, n_envs=2)
    assert "residual extractor" in RolloutForward.unsupported(model.policy)
    with pytest.raises(ValueError, match="cannot run this policy"):
        RolloutForward(model.policy, 2)
    model.learn(total_timesteps=32)
    assert model._rollout_forward is None and model.num_timesteps == 32


def test_non_finite_actions_raise():
    model = build_model(get_variant("lstm-resb"), _venv(2), PPOConfig(), seed=0, n_envs=2)
    with th.no_grad():
        model.policy.action_net.bias[0] = float("nan")
    fwd = RolloutForward(model.policy, 2)
    fwd.sync(model.policy)
    with pytest.raises(ValueError, match="non-finite actions"):
        fwd.step(np.zeros((2, OBS_DIM), np.float32), np.ones(2, bool), np.zeros((2, 6), np.float32))
    with pytest.raises(ValueError, match="obs must have shape"):
        fwd.step(np.zeros((3, OBS_DIM), np.float32), np.ones(3, bool), np.zeros((3, 6), np.float32))
