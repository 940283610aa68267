"""``OUT/REPORT.md``: the tables (trainer/reproduce/tables.py) with their CSV files, the generated comparison
with the paper (findings.py), the figures (figures.py), and the provenance: the exact command, the git commit of
the code that evaluated and of each run's training, the machine, the budget, the split.

Every number and sentence in it is computed from the run folders and the cached evaluations, so
``mhhtof reproduce --report-only`` rebuilds it from the files alone.
"""

from __future__ import annotations

import os
import platform
import subprocess
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from mhhtof.trainer.reproduce import findings, paper
from mhhtof.trainer.reproduce.budgets import Budget
from mhhtof.trainer.reproduce.figures import box_figure, curve_figures, scenario_figures
from mhhtof.trainer.reproduce.results import EvalRecord, RunRecord
from mhhtof.trainer.reproduce.sweep import FIXED, HeldOut, code_fingerprint
from mhhtof.trainer.reproduce.tables import Table, cost_risk_table, curve_table, runs_table, scenario_table
from mhhtof.trainer.run_folder import git_state, now_iso, versions

REPORT_FILE = "REPORT.md"


@dataclass(frozen=True)
class Provenance:
    command: str
    executor: str
    train_wall_s: float | None
    """Seconds this invocation spent on training tasks (None with --report-only)."""
    eval_wall_s: float
    runs_root: Path


def machine() -> str:
    """One line: CPU model, cores, memory, OS."""
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory = ""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                memory = f", {int(line.split()[1]) / 2**20:.0f} GiB memory"
                break
    except (OSError, ValueError):
        pass
    return f"{model or platform.processor() or 'unknown CPU'}, {os.cpu_count()} cores{memory}, {platform.platform()}"


def write_report(out: Path, budget: Budget, runs: Sequence[RunRecord], evals: Sequence[EvalRecord],
                 held: dict[str, HeldOut], provenance: Provenance,
                 log: Callable[[str], None] = lambda m: None, reported: Sequence[RunRecord] | None = None) -> Path:
    """Tables, CSV files, figures and REPORT.md into ``out``; returns the report's path. ``reported``: the runs
    the tables, figures and findings use (default: all of ``runs``); the Runs table lists all of ``runs``."""
    from mhhtof.runtime.config import PlannerConfig

    figures_dir = out / "figures"
    figures_dir.mkdir(parents=True, exist_ok=True)
    tables: list[Table] = []
    body: list[str] = []
    found: list[str] = []
    reported = list(runs) if reported is None else list(reported)
    for profile in budget.profiles:
        mine = [r for r in reported if r.spec.profile == profile]
        mine_evals = [e for e in evals if e.profile == profile]
        fixed = next((e for e in mine_evals if e.variant == FIXED), None)
        h = held.get(profile)
        val_names = {p.stem for p in h.val} if h else set()
        t6 = curve_table("reward", profile, mine, fixed, val_names)
        t7 = curve_table("length", profile, mine, fixed, val_names)
        # Table 8 on the validation (+ Table 10) files; where the profile has a test set (pedestrian), a second
        # Table 8 on it, and the verdict against the fixed weights comes from that one: the validation files
        # chose each run's best model, so a policy's lead there is partly selection
        heldout = {p.stem for p in (*h.val, *h.report)} if h else set()
        test = {p.stem for p in h.test} if h else set()
        val_evals = [replace(e, report=e.rows_of(heldout)) for e in mine_evals] if test else mine_evals
        t8 = cost_risk_table(profile, val_evals, len(heldout) if h else 0,
                             which="validation" if test else "held-out",
                             note="they chose each run's best model" if test else "")
        tables += [t6, t7, t8]
        t8_test = None
        if test:
            t8_test = cost_risk_table(profile, [replace(e, report=e.rows_of(test)) for e in mine_evals], len(test),
                                      which="test", suffix="test",
                                      note="generator seeds no run trained on or chose a model on")
            tables.append(t8_test)
        log(f"figures: {profile} learning curves and box plots")
        figs = curve_figures(profile, mine, fixed, val_names, figures_dir)
        box = box_figure(profile, val_evals, figures_dir)
        body += [f"## {profile.capitalize()} profile", ""]
        body += _curve_section(t6, t7, figs, profile, out)
        body += [*t8.markdown, ""]
        if t8_test is not None:
            body += [*t8_test.markdown, ""]
        if box is not None:
            body += [f"![Fig. 9, {profile}]({box.relative_to(out)})", ""]
        t10 = None
        if profile == "vehicle" and h is not None and h.report:
            t10 = scenario_table(mine_evals, [p.stem for p in h.report], PlannerConfig.for_profile("vehicle"))
            tables.append(t10)
            body += [*t10.markdown, "",
                     "Weight shift: mean over the cycles and the six weights of |λ − λ₀| / (λ_max − λ_min) "
                     "(0: the weights never left λ₀).", ""]
            log("figures: Table 10 scenarios")
            figs10 = scenario_figures(h.report, mine_evals, figures_dir)
            body += ["Figs. 10–14 for each Table 10 scenario: the fixed-weight planner (black, dashed) against "
                     "lstm-resb and ppo-mlp, one line per seed (the paper's Figs. 10a, 11, 12 are DEU_Lengede, here "
                     "its substitute DEU_Salzwedel-80_1_T-2; 10b, 13, 14 are ZAM_Tjunction-1_119_T-1).", ""]
            for prefix, caption in (("fig10", "Fig. 10, driven paths"), ("fig11_13", "Figs. 11/13, speed, "
                                    "acceleration, cumulative cost"), ("fig12_14", "Figs. 12/14, cumulative action")):
                body += [f"![{caption}: {f.stem.split('_', 2 if prefix == 'fig10' else 3)[-1]}]({f.relative_to(out)})"
                         for f in figs10 if f.name.startswith(prefix + "_")] + [""]
        ctx = findings.Context(
            steps_per_run=max((r.steps for r in mine if r.steps is not None), default=None),
            eval_every_steps=_eval_every(mine), seeds=max(len({r.spec.seed for r in mine}), 1),
            n_val=len(h.val) if h else 0, n_report=len(h.report) if h else 0, n_train=h.n_train if h else 0)
        if profile == "vehicle":
            found += findings.vehicle_findings(t6, t8, t10, ctx)
        scale = findings.reward_scale(t6, profile)
        if scale:
            found.append(scale)
        found += findings.against_fixed(profile, t8 if t8_test is None else t8_test,
                                        "test" if t8_test is not None else "validation (+ Table 10)")
    runs_tab = runs_table(runs)
    tables.append(runs_tab)
    for table in tables:
        table.write_csv(out)
    lines = _header(budget, runs, held, provenance, out)
    left_out = [r.spec.name for r in runs if r not in reported and r.state != "missing"]
    if left_out:
        lines += [f"- Not in the tables: {', '.join(f'`{n}`' for n in left_out)}, not finished (see Runs; "
                  "`--include-unfinished` reports their best model so far).", ""]
    lines += ["## Where our results differ from the paper's", "",
              "Generated from the tables below (paper: `../shared/paper/MHHTOF-paper.tex`).", ""]
    lines += [f"- {sentence}" for sentence in found] + [""]
    lines += ["## Runs", "", *runs_tab.markdown, ""]
    lines += body
    lines += ["## Files", "", "Each table's CSV file holds the same figures as mean, std and count per cell "
              "(`<figure>_mean`, `_std`, `_n`), the paper's rows with `source` = paper:", ""]
    lines += [f"- `{t.name}.csv`: {t.title}" for t in tables]
    lines += ["- `eval/<profile>/<policy>/`: each policy's evaluation (metrics.csv, metrics.md, summary.json, "
              "the episode logs of the Table 10 scenarios, fingerprint.json)", "- `figures/`: the PNG figures", ""]
    path = out / REPORT_FILE
    path.write_text("\n".join(lines) + "\n")
    return path


def _eval_every(runs: Sequence[RunRecord]) -> int | None:
    from mhhtof.trainer.run_folder import RunPaths, read_json

    for run in runs:
        paths = RunPaths(run.run_dir)
        if paths.config.is_file():
            return int(read_json(paths.config)["train"]["eval_every_steps"])
    return None


def _curve_section(t6: Table, t7: Table, figs: Sequence[Path], profile: str, out: Path) -> list[str]:
    lines = [*t6.markdown, ""]
    lines += [f"![Fig. 7, {profile}]({f.relative_to(out)})" for f in figs if f.name.startswith("fig07")] + [""]
    lines += [*t7.markdown, ""]
    lines += [f"![Fig. 8, {profile}]({f.relative_to(out)})" for f in figs if f.name.startswith("fig08")] + [""]
    return lines


def run_deviations(budget: Budget, runs: Sequence[RunRecord]) -> list[tuple[str, str]]:
    """(run name, what differs) for every run folder whose saved settings are not the budget's: the total
    steps, and the PPO settings the budget names (a run folder trained by hand, or under an older budget, is
    reported as it is, never silently counted as the budget's)."""
    from mhhtof.trainer.run_folder import RunPaths, read_json

    out = []
    for r in runs:
        paths = RunPaths(r.run_dir)
        if not paths.config.is_file():
            continue
        config = read_json(paths.config)
        diffs = []
        total = int(config["train"]["total_steps"])
        if total != budget.steps:
            diffs.append(f"total_steps={total:,} (budget {budget.steps:,})")
        ppo = config.get("ppo") or {}
        for key, want in budget.ppo_settings.items():
            if key in ppo and ppo[key] != want:
                diffs.append(f"{key}={ppo[key]} (budget {want})")
        if diffs:
            out.append((r.spec.name, ", ".join(diffs)))
    return out


def _changed_outside(out: Path) -> list[str] | None:
    """Tracked files with uncommitted changes outside the report's own folder (which a rebuild rewrites), or
    None outside a git checkout."""
    def status(*pathspec: str) -> list[str] | None:
        try:
            done = subprocess.run(["git", "-C", str(Path(__file__).resolve().parent), "status", "--porcelain",
                                   "--untracked-files=no", "--", ":(top)", *pathspec],
                                  capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return [line[3:] for line in done.stdout.splitlines()] if done.returncode == 0 else None

    changed = status(f":(exclude){Path(out).resolve()}")
    return status() if changed is None else changed      # None: the folder is outside the checkout (or no git)


def _header(budget: Budget, runs: Sequence[RunRecord], held: dict[str, HeldOut], prov: Provenance,
            out: Path) -> list[str]:
    git = git_state()
    changed = _changed_outside(out)
    v = versions()
    commits = sorted({(r.commit or "")[:12] for r in runs if r.commit})
    lines = [f"# Reproducing the paper's results: budget `{budget.name}`", "",
             "Written by `mhhtof reproduce`; every figure and sentence comes from the run folders and evaluations "
             "beside this file (rebuild it with `--report-only`).", "",
             f"- Command: `{prov.command}`",
             f"- Code (evaluation, tables): git commit `{git['commit']}`"
             + (f" (uncommitted changes: {', '.join(changed[:5])})" if changed else "")
             + f"; evaluated sources `{code_fingerprint()}` (the evaluation cache's key)",
             f"- Runs trained at commit(s): {', '.join(f'`{c}`' for c in commits) or '—'}; run folders in "
             f"`{prov.runs_root}`",
             f"- Machine: {machine()}; Python {v['python']}, torch {v['torch']}, stable-baselines3 "
             f"{v['stable-baselines3']}, sb3-contrib {v['sb3-contrib']}, commonroad-io {v['commonroad-io']}",
             f"- Written: {now_iso()}; tasks ran in {prov.executor}; this invocation: "
             + ("no training (report only)" if prov.train_wall_s is None else f"training {prov.train_wall_s:,.0f} s")
             + f", evaluation {prov.eval_wall_s:,.0f} s",
             f"- Budget `{budget.name}`: {budget.steps:,} steps per run, evaluation every {budget.eval_every_steps:,} "
             f"steps, variants {', '.join(budget.variants)}, seeds 0–{budget.seeds - 1}, profiles "
             f"{', '.join(budget.profiles)}" + (f"; {budget.description}" if budget.description else ""),
             ]
    overrides = {**budget.train_settings, **budget.ppo_settings, **budget.env_settings}
    if overrides:
        lines.append("- Settings that differ from the trainer's defaults: "
                     + ", ".join(f"`{k}={val}`" for k, val in overrides.items()))
    lines += [f"- Run `{name}` differs from the budget: {diff}" for name, diff in run_deviations(budget, runs)]
    lines += ["", "## The split: learned policies are evaluated only on scenarios they did not train on", ""]
    for profile, h in held.items():
        lines.append(f"- {profile}: trained on {h.n_train} files; evaluated on {len(h.files)} held-out files = "
                     f"{len(h.val)} validation files (they chose each run's best model and its early stop, never "
                     f"trained on: {', '.join(p.stem for p in h.val) or '—'})"
                     + (f" + {len(h.report)} Table 10 scenarios never seen at all ({', '.join(p.stem for p in h.report)}"
                        f"; {', '.join(f'{a} stands in for {b}' for a, b in paper.SUBSTITUTES.items())})"
                        if h.report else "")
                     + (f" + {len(h.test)} test files never seen at all, generated with seeds no run trained on or "
                        f"chose a model on ({_seed_span(h.test)}); the verdict against the fixed weights is theirs"
                        if h.test else ""))
        lines += [f"  - note: {n}" for n in h.notes]
    lines += ["- The fixed-weight planner (λ = λ₀, no policy) is evaluated on the same files and is a row of every "
              "table; it is deterministic, so its rows have no spread.", ""]
    return lines


def _seed_span(files: Sequence[Path]) -> str:
    """'seeds A–B of every family' from generated file names: ``ZAM_PedCrowd-7_1_T-1`` is seed 6, the file's
    number is the generator's seed + 1 (``scenario_generator.scenario_name``)."""
    import re

    seeds = sorted({int(m.group(1)) - 1 for p in files if (m := re.search(r"-(\d+)_\d+_T-\d+$", p.stem))})
    return (f"seeds {seeds[0]}–{seeds[-1]} of every family, files -{seeds[0] + 1} … -{seeds[-1] + 1}" if seeds
            else "generated files")


__all__ = ["write_report", "Provenance", "machine", "REPORT_FILE"]
