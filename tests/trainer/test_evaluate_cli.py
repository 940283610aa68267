"""``mhhtof evaluate --json`` end to end: a usable and a broken scenario -> an error row, the run goes on,
the exit status says a scenario failed; metrics.csv, metrics.md and the plots are written."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

from crafted_scenarios import add_moving_car, planning_problem, straight_scenario, write_scenario

REPO = Path(__file__).resolve().parents[2]


def test_evaluate_json_with_a_broken_scenario(tmp_path):
    scenario = straight_scenario("ZAM_EvalOk-1_1_T-1")
    add_moving_car(scenario, 120.0, 3.0, 100)
    good = write_scenario(tmp_path / "ZAM_EvalOk-1_1_T-1.xml", scenario, planning_problem(40.0, (0, 60)))
    broken = tmp_path / "ZAM_EvalBroken-1_1_T-1.xml"
    broken.write_text(good.read_text()[:400])  # truncated XML
    out = tmp_path / "eval"
    proc = subprocess.run(
        [sys.executable, "-m", "mhhtof", "evaluate", "--scenarios", str(broken), str(good), "--policy", "fixed",
         "--profile", "vehicle", "--out", str(out), "--json", "--max-steps", "80"],
        capture_output=True, text=True, cwd=REPO, timeout=300)
    assert proc.returncode == 1, proc.stderr[-2000:]
    summary = json.loads(proc.stdout)
    assert set(summary) >= {"scenarios", "goal_rate", "collision_rate"}
    rows = {r["name"]: r for r in summary["scenarios"]}
    assert list(rows) == ["ZAM_EvalBroken-1_1_T-1", "ZAM_EvalOk-1_1_T-1"]  # input order kept
    for row in rows.values():
        assert set(row) >= {"name", "status", "goal_reached", "collision", "clusters", "avg_cost", "avg_ego_risk",
                            "error"}
    bad, ok = rows["ZAM_EvalBroken-1_1_T-1"], rows["ZAM_EvalOk-1_1_T-1"]
    assert bad["status"] == "error" and "unreadable" in bad["error"]
    assert ok["status"] == "ok" and ok["goal_reached"] and not ok["collision"] and ok["clusters"] > 0
    assert summary["goal_rate"] == 0.5 and summary["collision_rate"] == 0.0
    assert summary["aggregates"]["n_ok"] == 1 and summary["aggregates"]["mean_avg_cost"] == ok["avg_cost"]
    assert "Means over the usable scenarios" in (out / "metrics.md").read_text()
    with open(out / "metrics.csv") as handle:
        table = list(csv.DictReader(handle))
    assert [r["name"] for r in table] == list(rows)
    assert "| ZAM_EvalOk-1_1_T-1 | ok | 1 |" in (out / "metrics.md").read_text()
    for figure in ("trajectory", "speed_acceleration", "cumulative_cost", "cumulative_action"):
        assert (out / "ZAM_EvalOk-1_1_T-1" / f"{figure}.png").stat().st_size > 1000


def test_evaluate_rejects_a_checkpoint_outside_a_run_folder(tmp_path):
    ckpt = tmp_path / "model.zip"
    ckpt.write_bytes(b"PK")
    proc = subprocess.run([sys.executable, "-m", "mhhtof", "evaluate", "--scenarios", str(tmp_path / "x.xml"),
                           "--policy", str(ckpt), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=REPO, timeout=300)
    assert proc.returncode == 2 and "not inside a run folder" in proc.stderr and "Traceback" not in proc.stderr


def test_evaluate_accepts_a_relative_scenario_path(tmp_path):
    scenario = straight_scenario("ZAM_EvalRel-1_1_T-1")
    write_scenario(tmp_path / "ZAM_EvalRel-1_1_T-1.xml", scenario, planning_problem(40.0, (0, 60)))
    proc = subprocess.run(
        [sys.executable, "-m", "mhhtof", "evaluate", "--scenarios", "ZAM_EvalRel-1_1_T-1.xml", "--policy", "fixed",
         "--profile", "vehicle", "--out", "eval", "--json", "--no-plots", "--max-steps", "5"],
        capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (row,) = json.loads(proc.stdout)["scenarios"]
    assert row["name"] == "ZAM_EvalRel-1_1_T-1" and row["status"] == "ok"


def test_evaluate_several_policies_gives_mean_and_std(tmp_path):
    """One --policy per training seed: each run in OUT/run-K, their mean ± std in OUT/summary.json (issue 9); the
    per-run summary carries the aggregates, avg_cost at the default weights and the no-feasible count."""
    scenario = straight_scenario("ZAM_EvalRuns-1_1_T-1")
    add_moving_car(scenario, 120.0, 3.0, 100)
    good = write_scenario(tmp_path / "ZAM_EvalRuns-1_1_T-1.xml", scenario, planning_problem(40.0, (0, 60)))
    out = tmp_path / "eval"
    proc = subprocess.run(
        [sys.executable, "-m", "mhhtof", "evaluate", "--scenarios", str(good), "--policy", "fixed", "--policy",
         "fixed", "--profile", "vehicle", "--out", str(out), "--json", "--no-plots", "--max-steps", "20"],
        capture_output=True, text=True, cwd=REPO, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout)
    assert summary["n_runs"] == 2 and [r["folder"] for r in summary["runs"]] == [str(out / "run-0"),
                                                                                 str(out / "run-1")]
    cost = summary["over_runs"]["mean_avg_cost"]
    assert cost["n"] == 2 and cost["std"] == 0.0 and cost["mean"] > 0  # the same deterministic run twice
    agg = summary["runs"][0]["aggregates"]
    assert set(agg) >= {"mean_avg_cost", "mean_avg_cost_current_weights", "mean_avg_ego_risk",
                        "mean_min_clearance_m", "n_no_feasible_cycles"}
    assert agg["mean_avg_cost"] == agg["mean_avg_cost_current_weights"]  # fixed weights
    for k in (0, 1):
        with open(out / f"run-{k}" / "metrics.csv") as handle:
            (row,) = list(csv.DictReader(handle))
        assert {"avg_cost", "avg_cost_current_weights", "no_feasible_cycles", "late_arrival"} <= set(row)
    assert "mean ± std" in (out / "runs.md").read_text()


def test_scenario_commands_without_the_train_extra_say_so_in_one_line(tmp_path):
    # the base install has no commonroad, gymnasium or tqdm: evaluate, record and generate-scenarios answer with
    # one line naming the extra (before, evaluate died with a ModuleNotFoundError traceback)
    code = ("import sys\n"
            "for m in ('tqdm', 'commonroad', 'gymnasium'):\n"
            "    sys.modules[m] = None\n"
            "from mhhtof.cli import main\n"
            "sys.argv = ['mhhtof'] + sys.argv[1:]\n"
            "main()\n")
    for args in (["evaluate", "--out", str(tmp_path / "e")], ["record", str(REPO / "pyproject.toml"), "-o",
                                                             str(tmp_path / "r.npz")],
                 ["generate-scenarios", "--out", str(tmp_path / "g")]):
        proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=REPO,
                              timeout=120)
        assert proc.returncode == 2, (args, proc.stderr[-1500:])
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "needs the train extra" in lines[0] and "Traceback" not in proc.stderr, lines
        assert "tqdm" in lines[0] and "commonroad-io" in lines[0] and "mhhtof[train]" in lines[0]


def test_a_run_trained_on_other_planner_settings_is_named(tmp_path):
    from mhhtof.cli.evaluate import run_folder_of, trained_elsewhere
    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.trainer.run_folder import git_state, jsonable, write_json

    run = tmp_path / "vehicle-lstm-resb-s0"
    (run / "best").mkdir(parents=True)
    (run / "best" / "model.zip").write_bytes(b"")
    planner = jsonable(PlannerConfig.for_profile("vehicle"))
    record = {"profile": "vehicle", "env": {"planner_config": planner}, "git": git_state()}
    write_json(run / "config.json", record)
    assert run_folder_of(str(run)) == run
    assert run_folder_of(str(run / "best" / "model.zip")) == run       # a checkpoint names its run
    assert run_folder_of("fixed") is None and run_folder_of(str(tmp_path)) is None
    assert trained_elsewhere(run, "vehicle") is None                     # this checkout's settings and commit
    planner["person_clearance_m"] = 0.0
    write_json(run / "config.json", record)
    note = trained_elsewhere(run, "vehicle")
    assert note.startswith("note: ") and "person_clearance_m: 0.0 -> 0.35" in note


def test_a_run_whose_best_model_is_its_untrained_start_is_named(tmp_path):
    from mhhtof.cli.evaluate import untrained_best
    from mhhtof.trainer.run_folder import write_json

    run = tmp_path / "vehicle-ppo-mlp-s2"
    (run / "best").mkdir(parents=True)
    (run / "final").mkdir()
    write_json(run / "best" / "eval.json", {"step": 0, "mean_reward": -3331.9})
    for spec in (run, run / "best", run / "best" / "model.zip"):
        note = untrained_best(str(spec), run)
        assert note.startswith("note: ") and "untrained start (step 0" in note and "RUN/final for the model training ended with" in note
    assert untrained_best(str(run / "final"), run) is None              # not the best model: nothing to say
    write_json(run / "best" / "eval.json", {"step": 60000, "mean_reward": 553.5})
    assert untrained_best(str(run), run) is None
    (run / "best" / "eval.json").write_text("{not json")
    assert untrained_best(str(run), run) is None                        # unreadable: no claim either way
