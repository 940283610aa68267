"""``mhhtof train`` end to end on bundled scenarios, with tiny rollouts: a smoke run in worker processes that
leaves a loadable model and a complete run folder, determinism of the first rollout, resume, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback
from typer.testing import CliRunner

from mhhtof.trainer.bundled import bundled_scenarios
from mhhtof.trainer.env_config import EnvConfig
from mhhtof.trainer.run_folder import RunPaths, read_json, write_json
from mhhtof.trainer.train import RunFolderError, planner_changes, resume_run, train
from mhhtof.trainer.train_config import PPOConfig, TrainConfig
from mhhtof.trainer.trained_policy import TrainedPolicy
from mhhtof.trainer.training_data import ScenarioSets

#: Small rollouts and minibatches so a few thousand steps take seconds; the settings under test are the rest.
TINY_PPO = PPOConfig(rollout_steps=256, batch_size=128, n_epochs=2)
#: Episodes capped so that resets come often and a validation episode is short.
SHORT_EPISODES = EnvConfig(max_episode_steps=80)


def _sets() -> ScenarioSets:
    files = bundled_scenarios()
    by_name = {p.stem: p for p in files}
    train_files = (by_name["ZAM_PedCrosswalk-1_1_T-1"], by_name["ZAM_PedSidewalk-1_1_T-1"])
    return ScenarioSets(train_files, (by_name["ZAM_PedSidewalk-2_1_T-1"],), "test: bundled")


def _config(**changes) -> TrainConfig:
    base = dict(variant="lstm-resb", profile="pedestrian", total_steps=512, seed=3, n_envs=2, vec_env="dummy",
                eval_every_steps=10**9, eval_max_episode_steps=10, checkpoint_every_steps=10**9)
    base.update(changes)
    return TrainConfig(**base)


class FirstRollout(BaseCallback):
    """Copies the rollout buffer at the end of the first rollout and stops training."""

    def __init__(self) -> None:
        super().__init__()
        self.data: dict[str, np.ndarray] = {}

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        if not self.data:
            buf = self.model.rollout_buffer
            self.data = {"obs": buf.observations.copy(), "actions": buf.actions.copy(),
                         "rewards": buf.rewards.copy(), "starts": buf.episode_starts.copy()}


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory) -> Path:
    """2048 steps of LSTM-ResB with two worker processes, evaluations every 1024 steps."""
    out = tmp_path_factory.mktemp("run") / "lstm-resb"
    config = _config(total_steps=2048, vec_env="subproc", eval_every_steps=1024, checkpoint_every_steps=1024)
    result = train(config, TINY_PPO, out, _sets(), env_config=SHORT_EPISODES, progress=False)
    assert result.steps == 2048 and result.start_step == 0
    return out


def test_smoke_run_leaves_a_complete_run_folder(smoke_run):
    paths = RunPaths(smoke_run)
    cfg = read_json(paths.config)
    assert cfg["variant"]["name"] == "lstm-resb" and cfg["variant"]["lstm_hidden"] == 8
    assert cfg["seed"] == 3 and cfg["profile"] == "pedestrian"
    assert cfg["ppo"]["gamma"] == 0.80 and cfg["ppo"]["rollout_steps"] == 256
    assert cfg["sb3"] == {"n_steps": 128, "batch_size": 128, "rollout_steps": 256}
    assert cfg["env_config"]["max_episode_steps"] == 80
    assert EnvConfig.load_json(paths.root / "env_config.json") == SHORT_EPISODES
    assert [Path(p).name for p in cfg["scenarios"]["val"]] == ["ZAM_PedSidewalk-2_1_T-1.xml"]
    assert len(cfg["scenarios"]["per_env"]) == 2  # each worker its own slice of the two training files
    assert cfg["versions"]["torch"] and cfg["versions"]["sb3-contrib"]
    assert "planner_config" in cfg["env"]
    steps = [row["step"] for row in read_json(paths.eval_json)["evaluations"]]
    assert steps == [0, 1024, 2048]
    assert paths.eval_csv.read_text().splitlines()[0].startswith("step,mean_reward,std_reward,mean_length")
    for folder in (paths.best, paths.final):
        assert (folder / "model.zip").is_file() and (folder / "vecnormalize.pkl").is_file()
    assert [s for s, _ in paths.list_checkpoints()] == [1024, 2048]
    assert any(p.name.startswith("events.out.tfevents") for p in paths.tensorboard.iterdir())
    summary = read_json(paths.summary)
    assert summary["steps"] == 2048 and summary["evaluations"] == 3


def test_smoke_run_model_loads_and_acts(smoke_run):
    from mhhtof.trainer.env import MhhtofEnv

    env = MhhtofEnv([_sets().val[0]], profile="pedestrian", split="all", seed=0)
    for which in ("best", "final"):
        policy = TrainedPolicy.load(smoke_run, which=which)
        assert policy.variant == "lstm-resb" and policy.obs_mean.shape == (21,)
        policy.reset()
        obs, _ = env.reset(options={"scenario": 0})
        for _ in range(3):
            action = policy.act(obs)
            assert action.shape == (6,) and np.all(np.abs(action) <= 1.0)
            obs, *_ = env.step(action)
    # the evaluation's figure is what the loaded best model gives on the same scenario
    best = read_json(RunPaths(smoke_run).best / "eval.json")
    assert best["episodes"] == 1 and np.isfinite(best["mean_reward"])


def test_same_seed_same_first_rollout(tmp_path):
    runs = []
    # the same seed in this process twice, another seed; then SB3's workers and local-first on the same seed
    kinds = ((7, "dummy"), (7, "dummy"), (8, "dummy"), (7, "subproc"), (7, "local-first"))
    for k, (seed, vec_env) in enumerate(kinds):
        grab = FirstRollout()
        train(_config(seed=seed, total_steps=256, vec_env=vec_env), TINY_PPO, tmp_path / f"run{k}", _sets(),
              env_config=SHORT_EPISODES, progress=False, extra_callbacks=[grab])
        runs.append(grab.data)
    a, b, c, d, e = runs
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
        np.testing.assert_array_equal(d[key], e[key], err_msg=f"{key} (local-first against subproc)")
    np.testing.assert_array_equal(a["obs"], e["obs"])   # (the rewards: DummyVecEnv rounds them to float32)
    assert not np.array_equal(a["actions"], c["actions"])


def test_resume_continues_the_step_count(tmp_path):
    out = tmp_path / "run"
    config = _config(total_steps=256, eval_every_steps=128, checkpoint_every_steps=128)
    first = train(config, TINY_PPO, out, _sets(), env_config=SHORT_EPISODES, progress=False)
    assert first.steps == 256
    with pytest.raises(RunFolderError, match="--resume"):
        train(config, TINY_PPO, out, _sets(), progress=False)
    with pytest.raises(RunFolderError, match="larger --steps"):
        resume_run(out, 256, progress=False)
    paths = RunPaths(out)
    record = read_json(paths.config)
    assert planner_changes(record, record["profile"]) == []       # started on today's planner
    # a run that started on another planner (the personal space was 0 for the car before issue 8's change)
    record["env"]["planner_config"]["person_clearance_m"] = 0.0
    write_json(paths.config, record)
    lines: list[str] = []
    second = resume_run(out, 768, progress=False, log=lines.append)
    assert (second.start_step, second.steps) == (256, 768)
    assert any(line.startswith("warning:") and "person_clearance_m: 0.0 -> 0.35" in line for line in lines), lines
    steps = [row["step"] for row in read_json(paths.eval_json)["evaluations"]]
    assert steps == [0, 128, 256, 384, 512, 640, 768]
    assert paths.latest_checkpoint()[0] == 768
    assert TrainedPolicy.load(out, which="final").model.num_timesteps == 768
    cfg = read_json(paths.config)
    assert [r["from_step"] for r in cfg["resumes"]] == [256] and cfg["train"]["total_steps"] == 768
    assert cfg["resumes"][0]["planner_changes"] == ["person_clearance_m: 0.0 -> 0.35"]
    assert sorted(p.name for p in paths.tensorboard.glob("progress_*.csv")) == ["progress_0000000000.csv",
                                                                             "progress_0000000256.csv"]


def test_cli_train_and_resume(tmp_path):
    from mhhtof.cli import _register, app

    _register()
    sets = _sets()
    out = tmp_path / "cli-run"
    args = ["train", "--variant", "ppo-mlp", "--profile", "pedestrian", "--steps", "128", "--seed", "1",
            "--out", str(out), "--vec-env", "dummy", "--n-envs", "1", "--no-progress",
            "--scenarios", str(sets.train[0]), "--val-scenarios", str(sets.val[0]),
            "--ppo", "rollout_steps=64", "--ppo", "batch_size=32", "--set", "eval_max_episode_steps=5",
            "--env", "max_episode_steps=40"]
    runner = CliRunner()
    done = runner.invoke(app, args)
    assert done.exit_code == 0, done.output
    assert "best mean validation reward" in done.output
    assert read_json(RunPaths(out).config)["variant"]["name"] == "ppo-mlp"
    refused = runner.invoke(app, ["train", "--out", str(out), "--resume", "--steps", "256", "--variant", "resb"])
    assert refused.exit_code == 2 and "only --steps may change" in refused.output
    again = runner.invoke(app, ["train", "--out", str(out), "--resume", "--steps", "192", "--json",
                                "--no-progress"])
    assert again.exit_code == 0, again.output
    assert json.loads(again.output[again.output.index("{"):])["steps"] == 192
    unknown = runner.invoke(app, ["train", "--out", str(tmp_path / "x"), "--variant", "gru-resb"])
    assert unknown.exit_code == 2 and "hard-codes nn.LSTM" in unknown.output


@pytest.mark.parametrize("command", [["train", "--out", "unused"], ["bench", "train"]])
def test_commands_say_in_one_line_that_they_need_the_train_extra(command):
    code = ("import sys; sys.modules['torch'] = None; from mhhtof.cli import main; "
            f"sys.argv = ['mhhtof', *{command!r}]; main()")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "train extra" in lines[0] and "torch" in lines[0], done.stderr


def test_changed_fields_names_every_differing_leaf():
    from mhhtof.trainer.run_folder import changed_fields
    assert changed_fields({"a": 1, "b": {"c": 2.0, "d": [1, 2]}}, {"a": 1, "b": {"c": 2.0, "d": [1, 2]}}) == []
    assert changed_fields({"a": 1, "b": {"c": 2.0}, "gone": 3}, {"a": 2, "b": {"c": 2.5}, "new": 4}) == [
        "a: 1 -> 2", "b.c: 2.0 -> 2.5", "gone: 3 -> None", "new: None -> 4"]
