"""``mhhtof record`` and ``mhhtof generate-scenarios`` end to end (typer's test runner, in process)."""

from __future__ import annotations

from typer.testing import CliRunner

from mhhtof.cli import _register, app
from mhhtof.runtime.recording import Recording
from mhhtof.trainer import bundled_scenarios


def test_record_writes_a_loadable_recording(tmp_path):
    _register()
    out = tmp_path / "sidewalk.npz"
    src = next(p for p in bundled_scenarios() if "Sidewalk" in p.name)
    result = CliRunner().invoke(app, ["record", str(src), "-o", str(out), "--profile", "pedestrian"])
    assert result.exit_code == 0, result.output
    rec = Recording.load(out)
    assert rec.name == src.stem and rec.profile == "pedestrian"
    assert len(rec.obstacles_at(0, 31, 0.1)) == rec.obstacle_ids.size


def test_record_reports_an_unusable_scenario(tmp_path):
    _register()
    bad = tmp_path / "bad.xml"
    bad.write_text("<commonRoad")
    result = CliRunner().invoke(app, ["record", str(bad), "-o", str(tmp_path / "x.npz")])
    assert result.exit_code == 2
    assert "unreadable CommonRoad XML" in result.output
    assert not (tmp_path / "x.npz").exists()


def test_generate_scenarios_writes_files(tmp_path):
    _register()
    result = CliRunner().invoke(app, ["generate-scenarios", "--family", "crosswalk", "--seed", "7",
                                      "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert [p.name for p in tmp_path.iterdir()] == ["ZAM_PedCrosswalk-8_1_T-1.xml"]
    result = CliRunner().invoke(app, ["generate-scenarios", "--family", "roundabout", "--out", str(tmp_path)])
    assert result.exit_code != 0
