"""``mhhtof reproduce --budget smoke`` end to end: the sweep trains 12 tiny runs, evaluates them and the
fixed-weight planner on the held-out scenarios and writes REPORT.md; its tables are checked against its CSV
files, and the CSV files against the run folders and evaluations they come from. Then an interrupted sweep:
finished runs are skipped, an unfinished one resumed, a missing one trained, evaluations cached."""

from __future__ import annotations

import csv
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mhhtof.trainer.curves import curve_metrics, smooth
from mhhtof.trainer.reproduce.budgets import BUDGETS, get_budget
from mhhtof.trainer.reproduce.sweep import (BUSY, FINISHED, MISSING, NO_CHECKPOINT, RESUMABLE, plan_runs,
                                            run_state)
from mhhtof.trainer.run_folder import RunPaths, read_json, write_json
from mhhtof.trainer.training_data import REPORT_SCENARIOS

pytestmark = pytest.mark.timeout(900)


def _cli(*args: str):
    from mhhtof.cli import _register, app

    _register()
    return CliRunner().invoke(app, ["reproduce", *args])


@pytest.fixture(scope="module")
def smoke(tmp_path_factory, scenarios_dir) -> Path:
    out = tmp_path_factory.mktemp("reproduce") / "smoke"
    result = _cli("--budget", "smoke", "--out", str(out))
    assert result.exit_code == 0, result.output
    return out


# ----------------------------------------------------------------------------------------------- parsing
def _md_tables(text: str) -> dict[str, list[list[str]]]:
    """Bold title -> rows of cells (header included) of every Markdown table in REPORT.md."""
    tables: dict[str, list[list[str]]] = {}
    title = None
    for line in text.splitlines():
        if line.startswith("**") and line.endswith("**"):
            title = line.strip("*")
            tables[title] = []
        elif line.startswith("|") and title is not None and not line.startswith("|---"):
            tables[title].append([c.strip() for c in line.strip("|").split("|")])
        elif not line.strip() and title is not None and tables.get(title):
            title = None
    return tables


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as handle:
        return list(csv.DictReader(handle))


_NUMBER = r"-?[\d,]*\.?\d+(?:e[-+]?\d+)?"


def _parse_cell(text: str) -> tuple[float | None, float | None, str]:
    """(mean, std, "(k/n)" or "") of a table cell."""
    if text.startswith("—"):
        return None, None, ""
    m = re.fullmatch(rf"({_NUMBER})(?: ± ({_NUMBER}))?(?: \((\d+/\d+)\))?", text)
    assert m, f"unparsable cell {text!r}"
    num = lambda s: None if s is None else float(s.replace(",", ""))  # noqa: E731
    return num(m.group(1)), num(m.group(2)), m.group(3) or ""


def _close(shown: float, value: float) -> bool:
    """A value shown with 4 significant digits (or as an integer with thousands separators)."""
    return math.isclose(shown, value, rel_tol=6e-4, abs_tol=0.51 if abs(value) >= 1000 else 1e-12)


def _float(text: str) -> float | None:
    return None if text == "" else float(text)


# ----------------------------------------------------------------------------------------------- budgets
def test_budgets_are_documented_and_the_sweep_is_named_like_the_leads_runs():
    assert set(BUDGETS) == {"smoke", "small", "full"}
    for budget in BUDGETS.values():
        assert budget.seeds >= 3 and set(budget.profiles) == {"vehicle", "pedestrian"}
    assert get_budget("full").variants == ("lstm-resb", "lstm8", "resb", "ppo-mlp", "frenetix-rl")
    names = [s.name for s in plan_runs(get_budget("smoke"))]
    assert names[:3] == ["vehicle-lstm-resb-s0", "vehicle-lstm-resb-s1", "vehicle-lstm-resb-s2"]
    assert len(names) == 12 and "pedestrian-ppo-mlp-s2" in names
    with pytest.raises(ValueError, match="unknown budget"):
        get_budget("huge")


def test_cli_refuses_bad_input_in_one_line(tmp_path):
    for args, message in ((["--budget", "huge"], "unknown budget"),
                          (["--variants", "gru-resb"], "not available"),
                          (["--runs", str(tmp_path / "nowhere")], "not a folder")):
        result = _cli(*args, "--out", str(tmp_path / "out"))
        assert result.exit_code == 2 and message in result.output, result.output
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------------------------- the report
def test_report_has_every_table_figure_and_the_provenance(smoke):
    text = (smoke / "REPORT.md").read_text()
    for needle in ("Command: `mhhtof reproduce --budget smoke --out", "git commit `", "Machine: ",
                   "DEU_Salzwedel-80_1_T-2 stands in for DEU_Lengede-21_1_T-15", "## Where our results differ"):
        assert needle in text
    for name in ("table6_reward_vehicle", "table7_length_vehicle", "table8_cost_risk_vehicle", "table10_scenarios",
                 "table6_reward_pedestrian", "table7_length_pedestrian", "table8_cost_risk_pedestrian",
                 "table8_cost_risk_pedestrian_test", "runs"):
        assert (smoke / f"{name}.csv").is_file(), name
    figures = {p.name for p in (smoke / "figures").glob("*.png")}
    for profile in ("vehicle", "pedestrian"):
        assert {f"fig07_reward_{profile}.png", f"fig08_length_{profile}.png", f"fig09_cost_risk_{profile}.png"} <= figures
    for scenario in REPORT_SCENARIOS:
        for prefix in ("fig10_paths", "fig11_13_profiles", "fig12_14_actions"):
            assert f"{prefix}_{scenario}.png" in figures
            assert f"figures/{prefix}_{scenario}.png" in text
    for path in (smoke / "figures").glob("*.png"):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_tables_match_their_csv_files(smoke):
    tables = _md_tables((smoke / "REPORT.md").read_text())
    checked = 0
    for title, rows in tables.items():
        name = _csv_name(title)
        csv_rows = [r for r in _read_csv(smoke / f"{name}.csv") if r["source"] == "ours"]
        header, body = rows[0], rows[1:]
        keys = _csv_keys(name)
        first = header.index("seeds") + 1
        ours = [r for r in body if "(paper only" not in r[0] and "(paper only" not in r[1]]
        assert len(ours) == len(csv_rows), title
        for cells, row in zip(ours, csv_rows):
            label = cells[1] if name.startswith("table10") else cells[0]
            assert (row["algorithm"] == "fixed") == label.startswith("fixed-weight planner"), (title, label)
            if row["algorithm"] != "fixed":
                assert label.startswith(row["algorithm"])
            for key, text in zip(keys, cells[first:first + len(keys)]):
                mean, std, share = _parse_cell(text)
                if key == "CS" and row["algorithm"] == "fixed":
                    assert text.startswith("—")
                    continue
                want = _float(row[f"{key}_mean"])
                if want is None:
                    assert mean is None, (title, key, text)
                    continue
                assert mean is not None and _close(mean, want), (title, row["algorithm"], key, text, want)
                want_std = _float(row[f"{key}_std"])
                if std is not None:
                    assert want_std is not None and _close(std, want_std), (title, key, text)
                if share:
                    assert share == f"{row[f'{key}_n']}/{row['seeds']}"
                checked += 1
    assert checked > 100


def _csv_name(title: str) -> str:
    number, profile, suffix = re.match(r"Table (\d+) \((\w+)(?:, (\w+))?\)", title).groups()
    return {"6": f"table6_reward_{profile}", "7": f"table7_length_{profile}",
            "8": f"table8_cost_risk_{profile}" + (f"_{suffix}" if suffix else ""), "10": "table10_scenarios"}[number]


def _csv_keys(name: str) -> tuple[str, ...]:
    from mhhtof.trainer.reproduce.tables import CURVE_KEYS, TABLE8_KEYS, TABLE10_KEYS

    if name.startswith(("table6", "table7")):
        return CURVE_KEYS
    return TABLE8_KEYS if name.startswith("table8") else TABLE10_KEYS


def test_csv_files_match_the_runs_and_evaluations(smoke):
    # Table 6: each variant's FP is the mean over its seeds of the smoothed final validation reward
    for row in _read_csv(smoke / "table6_reward_vehicle.csv"):
        if row["source"] != "ours" or row["algorithm"] == "fixed":
            continue
        finals = []
        for seed in range(3):
            series = read_json(smoke / "runs" / f"vehicle-{row['algorithm']}-s{seed}" / "eval.json")["evaluations"]
            steps = [r["step"] for r in series]
            assert steps == [0, 256, 512]
            rewards = [r["mean_reward"] for r in series]
            finals.append(curve_metrics(steps, rewards).fp)
            assert finals[-1] == pytest.approx(float(smooth(rewards)[-1]))
        assert float(row["FP_mean"]) == pytest.approx(np.mean(finals))
        assert float(row["FP_std"]) == pytest.approx(np.std(finals, ddof=1), abs=1e-9)
    # Table 8: the fixed-weight planner's mean cost is the mean over the held-out rows of its metrics.csv
    fixed = next(r for r in _read_csv(smoke / "table8_cost_risk_vehicle.csv") if r["algorithm"] == "fixed")
    rows = [r for r in _read_csv(smoke / "eval" / "vehicle" / "fixed" / "metrics.csv") if r["status"] == "ok"]
    assert len(rows) >= 4
    assert float(fixed["mean_avg_cost_mean"]) == pytest.approx(np.mean([float(r["avg_cost"]) for r in rows]))
    assert float(fixed["goal_rate_mean"]) == pytest.approx(np.mean([r["goal_reached"] == "1" for r in rows]))
    # Table 10: one row per scenario and policy, the fixed planner's weights never move
    t10 = _read_csv(smoke / "table10_scenarios.csv")
    assert {r["scenario"] for r in t10} == set(REPORT_SCENARIOS)
    for r in t10:
        if r["algorithm"] == "fixed":
            assert float(r["weight_shift_mean"]) == 0.0
    assert {r["paper_scenario"] for r in t10 if r["scenario"] == "DEU_Salzwedel-80_1_T-2"} == {"DEU_Lengede-21_1_T-15"}


def test_learned_policies_are_evaluated_only_on_scenarios_they_did_not_train_on(smoke):
    for run in (smoke / "runs").iterdir():
        if not run.is_dir():
            continue
        profile = read_json(run / "config.json")["profile"]
        trained = {Path(p).name for p in read_json(run / "config.json")["scenarios"]["train"]}
        evaluated = {Path(name).name for name, _ in read_json(smoke / "eval" / profile / run.name /
                                                              "fingerprint.json")["scenarios"]}
        assert evaluated and not (trained & evaluated), run.name
        if profile == "vehicle":
            assert {f"{n}.xml" for n in REPORT_SCENARIOS} <= evaluated


# ----------------------------------------------------------------------------------------------- resume
def test_an_interrupted_sweep_goes_on_where_it_stopped(smoke, tmp_path):
    out = tmp_path / "again"
    shutil.copytree(smoke, out)
    runs = out / "runs"
    unfinished = RunPaths(runs / "pedestrian-ppo-mlp-s1")  # interrupted after its checkpoint at step 256
    (unfinished.summary).unlink()
    shutil.rmtree(unfinished.checkpoint(512))
    series = read_json(unfinished.eval_json)["evaluations"]
    write_json(unfinished.eval_json, {"schema": 1, "evaluations": series[:2]})
    shutil.rmtree(runs / "pedestrian-ppo-mlp-s2")  # never started
    finished = RunPaths(runs / "pedestrian-lstm-resb-s0")
    before = finished.eval_json.read_bytes()
    assert run_state(unfinished.root)[0] == RESUMABLE
    assert run_state(runs / "pedestrian-ppo-mlp-s2")[0] == MISSING
    assert run_state(finished.root)[0] == FINISHED

    result = _cli("--budget", "smoke", "--out", str(out), "--profiles", "pedestrian")
    assert result.exit_code == 0, result.output
    last = read_json(out / "sweep.json")["invocations"][-1]
    actions = {r["run"]: r["action"] for r in last["train"]}
    assert actions["pedestrian-ppo-mlp-s1"] == "resumed from step 256 to 512"
    assert actions["pedestrian-ppo-mlp-s2"] == "trained 512 steps"
    assert all(a == "skipped" for name, a in actions.items() if name not in ("pedestrian-ppo-mlp-s1",
                                                                            "pedestrian-ppo-mlp-s2"))
    assert finished.eval_json.read_bytes() == before
    assert [r["step"] for r in read_json(unfinished.eval_json)["evaluations"]] == [0, 256, 512]
    evaluations = {r["label"]: r["action"] for r in last["evaluations"]}
    assert evaluations["fixed"] == "cached" and evaluations["pedestrian-lstm-resb-s0"] == "cached"
    assert evaluations["pedestrian-ppo-mlp-s2"] == "evaluated"
    assert "pedestrian-ppo-mlp-s2" in (out / "REPORT.md").read_text()


def test_run_state_of_partial_and_busy_folders(tmp_path):
    run = tmp_path / "vehicle-lstm-resb-s0"
    run.mkdir()
    write_json(run / "config.json", {"train": {"total_steps": 1000}})
    assert run_state(run, busy_after_s=0)[0] == NO_CHECKPOINT
    assert run_state(run, busy_after_s=600)[0] == BUSY  # just written: another process may be training it
    assert run_state(run, now=1e12, busy_after_s=600)[0] == NO_CHECKPOINT


def test_report_only_rebuilds_the_report_without_training(smoke, tmp_path):
    out = tmp_path / "report"
    result = _cli("--budget", "smoke", "--out", str(out), "--runs", str(smoke / "runs"), "--report-only",
                  "--profiles", "pedestrian", "--variants", "lstm-resb")
    assert result.exit_code == 0, result.output
    last = read_json(out / "sweep.json")["invocations"][-1]
    assert last["train"] == [] and last["train_wall_s"] is None
    assert not (out / "runs").exists()
    text = (out / "REPORT.md").read_text()
    assert "no training (report only)" in text and f"run folders in `{smoke / 'runs'}`" in text


def test_runs_trained_with_other_settings_than_the_budget_are_named_in_the_report(tmp_path):
    from mhhtof.trainer.reproduce.report import run_deviations
    from mhhtof.trainer.reproduce.results import collect_runs

    budget = get_budget("small")
    specs = plan_runs(budget)[:2]
    same, other = (tmp_path / s.name for s in specs)
    for folder, steps, gamma in ((same, budget.steps, 0.99), (other, 100_000, 0.8)):
        folder.mkdir()
        write_json(folder / "config.json", {"train": {"total_steps": steps}, "ppo": {"gamma": gamma}})
    deviations = dict(run_deviations(budget, collect_runs(specs, tmp_path)))
    assert list(deviations) == [specs[1].name]
    assert "total_steps=100,000 (budget 150,000)" in deviations[specs[1].name]
    assert "gamma=0.8 (budget 0.99)" in deviations[specs[1].name]


def test_unfinished_runs_stay_out_of_the_tables_unless_asked_for(smoke, tmp_path):
    runs = tmp_path / "runs"
    shutil.copytree(smoke / "runs", runs)
    unfinished = RunPaths(runs / "pedestrian-lstm-resb-s1")
    unfinished.summary.unlink()  # its best model exists, but the run is not finished
    assert run_state(unfinished.root)[0] != FINISHED
    out = tmp_path / "report"
    args = ("--budget", "smoke", "--runs", str(runs), "--report-only", "--profiles", "pedestrian",
            "--variants", "lstm-resb")
    result = _cli(*args, "--out", str(out))
    assert result.exit_code == 0, result.output
    labels = {r["label"] for r in read_json(out / "sweep.json")["invocations"][-1]["evaluations"]}
    assert "pedestrian-lstm-resb-s1" not in labels and "pedestrian-lstm-resb-s0" in labels
    text = (out / "REPORT.md").read_text()
    assert "Not in the tables: `pedestrian-lstm-resb-s1`, not finished" in text
    rows = list(csv.DictReader(open(out / "table8_cost_risk_pedestrian.csv")))
    assert {r["seeds"] for r in rows if r["algorithm"] == "lstm-resb"} == {"2"}
    result = _cli(*args, "--out", str(tmp_path / "all"), "--include-unfinished")
    assert result.exit_code == 0, result.output
    labels = {r["label"] for r in read_json(tmp_path / "all" / "sweep.json")["invocations"][-1]["evaluations"]}
    assert "pedestrian-lstm-resb-s1" in labels


def test_pedestrian_verdict_comes_from_the_test_scenes_no_run_chose_a_model_on(smoke):
    text = (smoke / "REPORT.md").read_text()
    assert "2 test files never seen at all, generated with seeds no run trained on or chose a model on" in text
    verdicts = [line for line in text.splitlines() if line.startswith("- pedestrian, ") and "fixed-weight" in line]
    assert verdicts and all("on the test scenarios" in line for line in verdicts), verdicts
    test_rows = _read_csv(smoke / "table8_cost_risk_pedestrian_test.csv")
    assert {r["algorithm"] for r in test_rows} >= {"fixed", "lstm-resb", "ppo-mlp"}


def test_pedestrian_test_set_is_disjoint_from_training_and_validation(tmp_path):
    from dataclasses import replace

    from mhhtof.trainer.reproduce.sweep import held_out
    from mhhtof.trainer.scenario_generator import FAMILIES, scenario_name
    from mhhtof.trainer.train_config import TrainConfig
    from mhhtof.trainer.training_data import pedestrian_pairs, pedestrian_test_pairs

    config = TrainConfig(profile="pedestrian")
    train, val = pedestrian_pairs(config)
    test = pedestrian_test_pairs(config)
    assert len(test) == 5 * len(FAMILIES) and {s for _, s in test} == set(range(5, 10))
    assert not {scenario_name(*p) for p in test} & {scenario_name(*p) for p in train + val}
    with pytest.raises(ValueError, match="below pedestrian_train_seed_start"):
        pedestrian_test_pairs(TrainConfig(profile="pedestrian", pedestrian_train_seed_start=8))
    run = tmp_path / "pedestrian-lstm-resb-s0"
    run.mkdir()
    val_files = [str(tmp_path / "c" / f"{scenario_name(*p)}.xml") for p in val]
    write_json(run / "config.json", {"scenarios": {"val": val_files, "train": []}, "env_config": {},
                                     "train": {"pedestrian_val_seeds": 6}})
    held = held_out("pedestrian", [run], replace(get_budget("small"), max_test_scenarios=2), tmp_path / "cache")
    # the run's own validation seeds decide where the test seeds start
    assert [p.stem for p in held.test] == [scenario_name(FAMILIES[0], s) for s in (6, 7)]
    assert all(p.is_file() for p in held.test) and held.files[-2:] == held.test
    from mhhtof.trainer.reproduce.report import _seed_span
    assert _seed_span(held.test).startswith("seeds 6–7 of every family")   # the seeds, not the file numbers


def test_validation_files_of_runs_in_two_scenario_caches_are_matched_by_name(tmp_path):
    from dataclasses import replace

    from mhhtof.trainer.reproduce.sweep import held_out

    small = replace(get_budget("small"), max_test_scenarios=1)
    names = [f"ZAM_PedSharedPath-{k}_1_T-1.xml" for k in (1, 2, 3)]
    runs = []
    for k, cache in enumerate(("pedestrian-aaaa", "pedestrian-bbbb")):
        run = tmp_path / f"pedestrian-lstm-resb-s{k}"
        run.mkdir()
        val = [str(tmp_path / cache / n) for n in (names if k == 0 else names[:2])]
        write_json(run / "config.json", {"scenarios": {"val": val, "train": [str(tmp_path / cache / "X-1000.xml")]},
                                         "env_config": {}})
        runs.append(run)
    same = held_out("pedestrian", runs[:1] + [runs[0]], small, tmp_path / "cache")
    assert [p.name for p in same.val] == names and not same.notes
    moved = tmp_path / "pedestrian-lstm-resb-s9"
    moved.mkdir()
    write_json(moved / "config.json", {"scenarios": {"val": [str(tmp_path / "pedestrian-cccc" / n) for n in names],
                                                     "train": []}, "env_config": {}})
    assert [p.name for p in held_out("pedestrian", [runs[0], moved], small, tmp_path / "cache").val] == names
    fewer = held_out("pedestrian", runs, small, tmp_path / "cache")
    assert [p.name for p in fewer.val] == names[:2] and "differ" in fewer.notes[0]


def test_a_variant_with_fewer_than_three_seeds_is_not_judged_against_the_fixed_weights():
    from mhhtof.trainer.reproduce.findings import against_fixed
    from mhhtof.trainer.reproduce.tables import Table

    def row(algorithm, seeds, goal, cost, std):
        return {"algorithm": algorithm, "source": "ours", "seeds": seeds, "success_rate_mean": goal,
                "mean_avg_cost_mean": cost, "mean_avg_cost_std": std, "collision_rate_mean": 0.0,
                "close_pass_rate_mean": 0.0}

    table = Table("table8_cost_risk_vehicle", "t", [])
    table.rows = [row("fixed", 1, 0.6, 5.0, None), row("frenetix-rl", 1, 0.6, 4.0, None),
                  row("lstm-resb", 3, 0.6, 3.0, 0.5), row("ppo-mlp", 3, 0.6, 4.8, 0.5)]
    lines = against_fixed("vehicle", table)
    assert "not judged: 1 seed(s), fewer than 3" in lines[0]
    assert "beats it (the same safe goal rate at a lower cost" in lines[1]
    assert "does not beat it: the same safe goal rate, and its lower cost is within the spread" in lines[2]


def test_the_evaluation_cache_is_keyed_by_the_code_that_computes_the_numbers():
    """The cached evaluations' code key is a hash of the package's sources (no git commit: a README or test
    commit keeps hours of evaluation); the modules it leaves out exist and only lay out results."""
    from mhhtof.trainer.reproduce import sweep

    key = sweep.code_fingerprint()
    assert re.fullmatch(r"[0-9a-f]{24}", key) and sweep.code_fingerprint() == key
    root = Path(sweep.__file__).resolve().parents[2]
    for rel in sweep.REPORT_ONLY_MODULES:
        module = root / rel
        assert module.is_file(), rel
        assert "def execute_eval" not in module.read_text() and "evaluate(" not in module.read_text(), rel
    task = sweep.EvalTask(label="fixed", policy=sweep.FIXED, profile="vehicle", scenarios=(), env_config={},
                          out_dir="unused")
    assert sweep.fingerprint(task)["code"] == {"sources": key}


def test_table8_median_and_paired_share_are_not_carried_by_one_dear_scenario():
    from mhhtof.trainer.evaluation import EvaluationReport, ScenarioMetrics
    from mhhtof.trainer.reproduce.tables import _figure

    def report(costs, policy):
        rows = [ScenarioMetrics(name=f"s{k}", status="ok", avg_cost=c) for k, c in enumerate(costs)]
        rows.append(ScenarioMetrics(name="broken", status="error"))
        return EvaluationReport(rows, policy, "vehicle")

    fixed = report([1.0, 2.0, 3.0, 10.0], "fixed")
    learned = report([0.5, 1.5, 2.5, 30.0], "run")           # cheaper on 3 of 4, dearer on the mean
    assert _figure(learned, "mean_avg_cost") > _figure(fixed, "mean_avg_cost")
    assert _figure(learned, "median_avg_cost") == 2.0 and _figure(fixed, "median_avg_cost") == 2.5
    assert _figure(learned, "cheaper_than_fixed_share", fixed) == 0.75
    assert math.isnan(_figure(fixed, "cheaper_than_fixed_share", fixed))
    assert math.isnan(_figure(learned, "cheaper_than_fixed_share", None))
