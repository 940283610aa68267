"""``mhhtof plan`` and ``mhhtof warmup`` (typer CliRunner): the demo plans and prints valid JSON, input files
are validated with clear errors, --out writes the CSV."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mhhtof.cli import _register, app
from mhhtof.runtime.plan_input import demo_input
from mhhtof.runtime.config import PlannerConfig

_register()
runner = CliRunner()


@pytest.mark.parametrize("profile", ["vehicle", "pedestrian"])
def test_plan_demo_json(profile, tmp_path):
    out = tmp_path / "traj.csv"
    result = runner.invoke(app, ["plan", "--demo", "--json", "--profile", profile, "--out", str(out)])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    assert payload["status"] in ("OK", "OK_DEADLINE") and payload["profile"] == profile
    rows = np.array(payload["trajectory"]["rows"])
    assert rows.shape == (PlannerConfig.for_profile(profile).n_steps, 8) and np.isfinite(rows).all()
    assert len(payload["costs"]["phi"]) == 6 and payload["counts"]["n_candidates"] > 0
    csv = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(csv, rows, atol=1e-5)


def test_plan_input_file_and_table(tmp_path):
    f = tmp_path / "in.json"
    data = demo_input("vehicle")
    data["budget_ms"] = 20.0
    f.write_text(json.dumps(data))
    result = runner.invoke(app, ["plan", "--input", str(f)])
    assert result.exit_code == 0, result.output
    assert "status" in result.stdout and "kappa" in result.stdout


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.pop("reference_path"), "reference_path is required"),
    (lambda d: d.update(reference_path=[[0, 0]]), "at least 2 distinct"),
    (lambda d: d["ego"].update(v_mps="fast"), "ego.v_mps"),
    (lambda d: d["obstacles"][0].update(type="spaceship"), "obstacles[0].type"),
    (lambda d: d.update(weights=[1, 2]), "weights"),
    (lambda d: d.update(corridor={"d_left_m": 1.0}), "corridor"),
])
def test_plan_input_errors_name_the_field(tmp_path, mutate, message):
    data = demo_input("vehicle")
    mutate(data)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(data))
    result = runner.invoke(app, ["plan", "--input", str(f)])
    assert result.exit_code == 2
    assert message in result.output


def test_plan_needs_exactly_one_source(tmp_path):
    assert runner.invoke(app, ["plan"]).exit_code != 0
    f = tmp_path / "x.json"
    f.write_text("{not json")
    result = runner.invoke(app, ["plan", "--input", str(f)])
    assert result.exit_code == 2 and "not valid JSON" in result.output


def test_warmup_command():
    result = runner.invoke(app, ["warmup", "--profile", "pedestrian"])
    assert result.exit_code == 0 and "ready in" in result.stdout
