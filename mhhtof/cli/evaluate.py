"""``mhhtof evaluate``: one episode per scenario with a policy; SPEC §12 metrics, tables and plots."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from mhhtof.cli import app


def silence_native_leak_report() -> None:
    """pycrcc (nanobind) prints "leaked N instances" at interpreter exit; it is harmless (scenarios' NOTES.md)
    but buries the command's output, so stderr is closed right before the interpreter tears modules down."""
    import atexit
    import os

    def _close_stderr() -> None:
        try:
            sys.stderr.flush()
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 2)
        except OSError:
            pass

    atexit.register(_close_stderr)


def run_folder_of(spec: str) -> Path | None:
    """The training run folder a --policy value names (the folder itself, or the run that holds a checkpoint
    file or a best/ or checkpoints/step_N/ folder), or None for any other policy."""
    path = Path(spec)
    if not path.exists():
        return None
    for folder in [path if path.is_dir() else path.parent, *path.resolve().parents][:4]:
        if (folder / "config.json").is_file():
            return folder
    return None


def untrained_best(spec: str, run_dir: Path,
                   hint: str = "evaluate RUN/final for the model training ended with") -> str | None:
    """One line when ``spec`` loads the run's best model and that model is its untrained start (best/eval.json
    says step 0: no evaluation during training beat the initial policy), None otherwise; ``hint`` ends it."""
    path = Path(spec).resolve()
    best = (run_dir / "best").resolve()
    if path not in (run_dir.resolve(), best, best / "model.zip"):
        return None
    try:
        step = json.loads((best / "eval.json").read_text()).get("step")
    except (OSError, ValueError, AttributeError):
        return None
    if step != 0:
        return None
    return (f"note: {run_dir}'s best model is its untrained start (step 0: no evaluation during training beat "
            f"it); {hint}")


def trained_elsewhere(run_dir: Path, profile: str) -> str | None:
    """One line when the run trained on other planner settings or other runtime code than this checkout's
    (``train.planner_changes``; the runtime/ files that differ from the run's recorded git commit, where this
    is a git checkout that has that commit), None when nothing differs or nothing can be told."""
    import subprocess

    from mhhtof.trainer.run_folder import git_state, read_json
    from mhhtof.trainer.train import planner_changes

    try:
        record = read_json(run_dir / "config.json")
    except (OSError, ValueError):
        return None
    changes = planner_changes(record, profile)
    commit = (record.get("git") or {}).get("commit")
    changed_code: list[str] = []
    if commit and git_state().get("commit") not in (None, commit):
        root = Path(__file__).resolve().parents[2]
        try:
            done = subprocess.run(["git", "-C", str(root), "diff", "--name-only", commit, "--", "runtime"],
                                  capture_output=True, text=True, timeout=20)
            if done.returncode == 0:
                changed_code = [line for line in done.stdout.splitlines() if line.endswith(".py")]
        except (OSError, subprocess.SubprocessError):
            pass
    if not changes and not changed_code:
        return None
    parts = []
    if changes:
        parts.append(f"planner settings {'; '.join(changes)}")
    if changed_code:
        names = ", ".join(changed_code) if len(changed_code) <= 4 else f"{len(changed_code)} files"
        parts.append(f"runtime code changed since its commit {commit[:9]}: {names}")
    return (f"note: {run_dir} trained on another planner or runtime ({'; '.join(parts)}); it is evaluated on "
            "this checkout's")


@app.command("evaluate")
def evaluate(
    scenarios: list[Path] = typer.Option(None, "--scenarios", help="Scenario XML files or folders (several "
                                         "may follow one --scenarios). Default: the bundled assistive "
                                         "scenarios."),
    more: list[Path] = typer.Argument(None, hidden=True, help="Further scenario paths after --scenarios."),
    policy: list[str] = typer.Option(["fixed"], "--policy", help="'fixed' (the fixed-weight planner), 'bundled' "
                                     "(this build's default model of the profile), 'weights=AE,JM,VO,OPP,RFP,SC' "
                                     "(constant weights, e.g. weights=1,1,5,1,1,1), an exported .onnx policy, or a "
                                     "training run folder / checkpoint (run by the trainer's torch policy); repeat "
                                     "it (e.g. one model per training seed) to get each run in OUT/run-K and their "
                                     "mean ± std in OUT/summary.json, OUT/runs.md."),
    profile: str = typer.Option(None, "--profile", help="vehicle or pedestrian (default: pedestrian for the "
                                "bundled scenarios, vehicle otherwise)."),
    out: Path = typer.Option(Path("mhhtof-eval"), "--out", file_okay=False, help="Output folder."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Write the per-scenario figures."),
    max_steps: int = typer.Option(None, "--max-steps", min=1, help="Cap each episode at this many cycles."),
) -> None:
    """Run POLICY on every scenario; write OUT/metrics.csv, OUT/metrics.md and OUT/<scenario>/*.png.

    avg_cost is the chosen trajectories' cost at the default weights (comparable across policies),
    avg_cost_current_weights the cost under the policy's own weights. With several --policy values each run goes
    to OUT/run-K/ and OUT/summary.json holds the runs and their mean ± std. The exit status is 1 when some
    scenario could not be evaluated (its row says why), 0 otherwise.
    """
    from mhhtof.cli.extras import SCENARIO_MODULES, require_train_extra

    require_train_extra("mhhtof evaluate", modules=SCENARIO_MODULES)
    silence_native_leak_report()
    from tqdm import tqdm

    from mhhtof.trainer.env import scenario_files
    from mhhtof.trainer.evaluation import evaluate as run_evaluation
    from mhhtof.trainer.evaluation import write_runs_summary

    paths = list(scenarios or []) + list(more or [])
    if not paths:
        from mhhtof.trainer.bundled import bundled_scenarios
        paths = bundled_scenarios()
        profile = profile or "pedestrian"
    profile = profile or "vehicle"
    if profile not in ("vehicle", "pedestrian"):
        raise typer.BadParameter(f"unknown profile {profile!r}; choose vehicle or pedestrian", param_hint="--profile")
    try:
        files = scenario_files(paths)
    except ValueError as error:
        raise typer.BadParameter(str(error), param_hint="--scenarios") from None

    policies = list(policy or ["fixed"])
    folders = [out] if len(policies) == 1 else [out / f"run-{k}" for k in range(len(policies))]
    bar = tqdm(total=len(files) * len(policies), desc="evaluate", unit="scenario", file=sys.stderr, disable=None)

    def progress(name: str) -> None:
        bar.set_postfix_str(name[:40])
        bar.update(1)

    for spec in policies:
        run_dir = run_folder_of(spec)
        for note in ((trained_elsewhere(run_dir, profile), untrained_best(spec, run_dir))
                     if run_dir is not None else ()):
            if note:
                typer.echo(note, err=True)
    reports = []
    for spec, folder in zip(policies, folders):
        try:
            reports.append(run_evaluation(files, spec, profile, out_dir=folder, plots=plots, max_steps=max_steps,
                                          progress=progress))
        except ValueError as error:  # an unusable policy (the message names it): nothing was evaluated
            bar.close()
            typer.echo(f"error: {error}", err=True)
            raise typer.Exit(2) from None
    bar.close()
    if len(reports) == 1:
        summary = reports[0].as_json()
        text = (out / "metrics.md").read_text()
        wrote = f"wrote {out / 'metrics.csv'}, {out / 'metrics.md'} and the per-scenario plots"
    else:
        summary = write_runs_summary(reports, folders, out)
        text = (out / "runs.md").read_text()
        wrote = f"wrote {out / 'summary.json'}, {out / 'runs.md'} and one folder per run ({folders[0].name}, ...)"
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
    else:
        typer.echo(text)
        typer.echo(wrote)
    if any(r.n_errors for r in reports):
        raise typer.Exit(1)
