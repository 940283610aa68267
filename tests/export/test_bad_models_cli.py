"""Bad policy files on the command line: each a one-line error and exit status 2, never a traceback or a hang
(`mhhtof evaluate --policy ...`); and `mhhtof export` on unusable sources."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference.policy_graphs import constant_policy, counting_policy, example_metadata  # noqa: E402

from mhhtof.runtime.model_manifest import build_manifest, manifest_path, write_manifest  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "trainer" / "data" / "scenarios" / "ZAM_PedCrosswalk-1_1_T-1.xml"


def _bad_model(tmp_path: Path, case: str) -> str:
    good = counting_policy(tmp_path / "good.onnx", metadata=example_metadata(profile="pedestrian"))
    path = tmp_path / f"{case}.onnx"
    if case == "missing":
        pass
    elif case == "truncated":
        path.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    elif case == "random_bytes":
        path.write_bytes(np.random.default_rng(1).bytes(5000))
    elif case == "wrong_obs_size":  # 17 features: no observation this runtime builds
        counting_policy(path, obs_dim=17, metadata=example_metadata(profile="pedestrian") | {"mhhtof.obs_dim": "17"})
    elif case == "no_metadata":
        constant_policy(path, 21, 0.0, metadata={"producer": "someone else"})
    elif case == "hash_mismatch":
        counting_policy(path, metadata=example_metadata(profile="pedestrian"))
        write_manifest(manifest_path(path), build_manifest(path.read_bytes(), path.name, {}, {}))
        # the same graph saved again with one metadata value changed: a valid model, not the manifest's file
        counting_policy(path, metadata=example_metadata(profile="pedestrian") | {"mhhtof.seed": "7"})
    elif case == "bundled":
        return "bundled"
    return str(path)


EXPECTED = {
    "missing": "not found",
    "truncated": "cannot be loaded (not a valid ONNX model)",
    "random_bytes": "cannot be loaded (not a valid ONNX model)",
    "wrong_obs_size": "obs size 17 is not one this runtime builds",
    "no_metadata": "has no mhhtof metadata",
    "hash_mismatch": "SHA-256 mismatch",
    "bundled": "no bundled pedestrian model in this build; train and export one",
}


@pytest.mark.parametrize("case", sorted(EXPECTED))
def test_evaluate_refuses_a_bad_model_in_one_line(tmp_path, case):
    if case == "bundled":
        from mhhtof.runtime.bundled_models import bundled_models_dir

        if (bundled_models_dir() / "pedestrian.onnx").exists():
            pytest.skip("this build bundles a pedestrian model")
    spec = _bad_model(tmp_path, case)
    proc = subprocess.run(
        [sys.executable, "-m", "mhhtof", "evaluate", "--scenarios", str(SCENARIO), "--profile", "pedestrian",
         "--policy", spec, "--out", str(tmp_path / "out"), "--no-plots", "--max-steps", "1"],
        capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr[-2000:]
    assert EXPECTED[case] in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "out" / "metrics.csv").exists()  # nothing was evaluated


@pytest.mark.parametrize("case", ["no_such_run", "not_a_run", "no_output", "unknown_graph"])
def test_export_refuses_unusable_sources(tmp_path, case):
    args, message = {
        "no_such_run": ([str(tmp_path / "no-such-run"), "-o", str(tmp_path / "m.onnx")], "no such run folder"),
        "not_a_run": ([str(tmp_path), "-o", str(tmp_path / "m.onnx")], "no trained model"),
        "no_output": ([str(tmp_path)], "give exactly one of -o FILE.onnx and --install-bundled"),
        "unknown_graph": ([str(tmp_path), "-o", str(tmp_path / "m.onnx"), "--graph", "fused"],
                          "unknown graph form 'fused'; choose one of lean, traced"),
    }[case]
    proc = subprocess.run([sys.executable, "-m", "mhhtof", "export", *args], capture_output=True, text=True,
                          cwd=REPO, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert not (tmp_path / "m.onnx").exists()
