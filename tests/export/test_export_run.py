"""The whole chain on a real (tiny) run folder: `mhhtof train` -> `mhhtof export` -> the same episode from the
exported ONNX policy and from the run's torch policy (`evaluate --policy RUN_DIR`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mhhtof.trainer.bundled import bundled_scenarios
from mhhtof.trainer.env_config import EnvConfig
from mhhtof.trainer.train import train
from mhhtof.trainer.train_config import PPOConfig, TrainConfig
from mhhtof.trainer.training_data import ScenarioSets


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    """128 steps of LSTM-ResB (one update) on two bundled scenarios, in this process."""
    files = {p.stem: p for p in bundled_scenarios()}
    sets = ScenarioSets((files["ZAM_PedCrosswalk-1_1_T-1"],), (files["ZAM_PedSidewalk-2_1_T-1"],), "test: bundled")
    config = TrainConfig(variant="lstm-resb", profile="pedestrian", total_steps=128, seed=2, n_envs=1,
                         vec_env="dummy", eval_every_steps=10**9, eval_max_episode_steps=5,
                         checkpoint_every_steps=10**9)
    out = tmp_path_factory.mktemp("run") / "ped"
    train(config, PPOConfig(rollout_steps=128, batch_size=64, n_epochs=1), out, sets,
          env_config=EnvConfig(max_episode_steps=60), progress=False)
    return out


def test_export_cli_on_a_run_folder(tiny_run, tmp_path):
    """In process (typer's runner: torch is loaded already); the subprocess exit codes are tested with the bad
    sources in test_bad_models_cli.py."""
    from typer.testing import CliRunner

    from mhhtof.cli import _register, app

    _register()
    out = tmp_path / "ped.onnx"
    done = CliRunner().invoke(app, ["export", str(tiny_run), "-o", str(out), "--which", "final", "--json",
                                    "--profile", "pedestrian"])
    assert done.exit_code == 0, done.output[-2000:]
    record = json.loads(done.stdout)
    assert record["parity"]["passed"] and record["parity"]["steps"] == 1000 and record["onnx_checker"] == "passed"
    meta = record["metadata"]
    assert meta["mhhtof.training_steps"] == "128" and meta["mhhtof.seed"] == "2"
    assert meta["mhhtof.source_run"] == str(tiny_run.resolve()) and meta["mhhtof.source_model"] == "final"
    assert meta["mhhtof.profile"] == "pedestrian" and meta["mhhtof.variant"] == "lstm-resb"
    assert meta["mhhtof.graph"] == "lean"  # the command's default form (export/lean_graph.py)
    assert out.is_file() and (tmp_path / "ped.manifest.json").is_file()
    refused = CliRunner().invoke(app, ["export", str(tiny_run), "-o", str(tmp_path / "v.onnx"), "--profile",
                                       "vehicle"])
    assert refused.exit_code == 2 and "is a pedestrian run, not vehicle" in refused.output


def test_onnx_and_torch_policies_drive_the_same_episode(tiny_run, tmp_path):
    from mhhtof.export.onnx_export import export_policy
    from mhhtof.export.source import load_source
    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.trainer.env import MhhtofEnv
    from mhhtof.trainer.evaluation import run_episode
    from mhhtof.trainer.policies import ExportedPolicy, load_policy
    from mhhtof.trainer.trained_policy import TrainedPolicy

    model = export_policy(load_source(tiny_run), tmp_path / "ped.onnx").path
    config = PlannerConfig.for_profile("pedestrian")
    onnx_policy = load_policy(str(model), profile="pedestrian", planner_config=config)
    torch_policy = load_policy(str(tiny_run), profile="pedestrian", planner_config=config)
    assert isinstance(onnx_policy, ExportedPolicy) and isinstance(torch_policy, TrainedPolicy)
    assert onnx_policy.obs_dim == torch_policy.obs_dim == 21
    with pytest.raises(ValueError, match="profile differs"):
        load_policy(str(tiny_run), profile="vehicle")
    scenario = next(p for p in bundled_scenarios() if p.stem == "ZAM_PedSidewalk-1_1_T-1")
    env = MhhtofEnv([scenario], profile="pedestrian", split="all")
    logs = [run_episode(env, 0, policy, max_steps=25, keep_trajectories=False)[0]
            for policy in (onnx_policy, torch_policy)]
    assert len(logs[0].action) == len(logs[1].action) == 25
    np.testing.assert_allclose(np.array(logs[0].action), np.array(logs[1].action), atol=1e-5)
    np.testing.assert_allclose(np.array(logs[0].weights), np.array(logs[1].weights), atol=1e-5)


def test_export_of_a_best_model_that_is_the_untrained_start_says_so(tiny_run, tmp_path):
    """The tiny run evaluates only at step 0, so its best model is its untrained start."""
    from typer.testing import CliRunner

    from mhhtof.cli import _register, app

    _register()
    best = CliRunner().invoke(app, ["export", str(tiny_run), "-o", str(tmp_path / "best.onnx")])
    assert best.exit_code == 0, best.output[-2000:]
    assert "best model is its untrained start (step 0" in best.output and "--which final" in best.output
    final = CliRunner().invoke(app, ["export", str(tiny_run), "-o", str(tmp_path / "final.onnx"), "--which",
                                     "final"])
    assert final.exit_code == 0 and "untrained start" not in final.output
