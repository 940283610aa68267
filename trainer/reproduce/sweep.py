"""The sweep of ``mhhtof reproduce``: which runs a budget asks for, what state each run folder is in, and the two
kinds of task the executors run (trainer/reproduce/executors.py): training a run and evaluating a policy.

Runs are ``RUNS/<profile>-<variant>-s<seed>/``, run folders of ``mhhtof train`` (trainer/run_folder.py). The state
of a folder decides what its training task does, so an interrupted sweep goes on where it stopped:

    missing        no config.json: a fresh run with the budget's settings
    finished       summary.json says it trained up to its recorded total (or stopped early): never retrained
    resumable      config.json and a checkpoint, not finished: ``resume_run`` up to its recorded total
    no checkpoint  config.json but no checkpoint (stopped within its first checkpoint interval): the folder
                   is moved aside to ``<name>.partial-N`` (nothing is deleted) and the run starts afresh
    busy           locked by another sweep (an flock on ``RUNS/.<name>.lock``), or, in a folder of runs the
                   sweep did not make (``--runs``), some file in it changed less than ``BUSY_AFTER_S`` ago:
                   another process may be training it (a training queue), so it is left alone and reported
                   as it is

Evaluations are cached in ``OUT/eval/<profile>/<label>/`` beside a ``fingerprint.json``: the policy's model
files (SHA-256 of best/model.zip and vecnormalize.pkl), the scenario files (name and SHA-256), the EnvConfig,
the episode cap and the code that computes the numbers (``code_fingerprint``: SHA-256 of the package's Python
sources, the report's own writers excepted, so that a commit to the README, the tests or the report's layout
does not throw away hours of evaluation, and any change to the planner, environment or policy code does). A
cached evaluation whose fingerprint matches is not run again; a run that was trained further (a new best model)
or a changed scenario is evaluated again. The fingerprint is written last, so an evaluation interrupted half-way
runs again.

Both tasks are top-level functions of picklable dataclasses, so a process pool and Ray run the same code with the
same seeds and give the same results.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from mhhtof.trainer.reproduce.budgets import Budget

#: A run folder with a file younger than this is taken to be trained by another process [s].
BUSY_AFTER_S = 600.0
#: What a run folder's state is called in the sweep's log and the report.
MISSING, FINISHED, RESUMABLE, NO_CHECKPOINT, BUSY = "missing", "finished", "resumable", "no checkpoint", "busy"
FIXED = "fixed"
"""The label and policy spec of the fixed-weight planner."""


@dataclass(frozen=True)
class RunSpec:
    """One run of the sweep."""

    profile: str
    variant: str
    seed: int

    @property
    def name(self) -> str:
        """The run folder's name: ``<profile>-<variant>-s<seed>`` (the lead engineer's runs use the same)."""
        return f"{self.profile}-{self.variant}-s{self.seed}"


def plan_runs(budget: Budget) -> list[RunSpec]:
    """Every profile x variant x seed of ``budget``, profile-major."""
    return [RunSpec(p, v, s) for p in budget.profiles for v in budget.variants for s in range(budget.seeds)]


def run_state(run_dir: Path, now: float | None = None, busy_after_s: float = 0.0) -> tuple[str, str]:
    """(state, one line of detail) of a run folder (module docstring); the "busy" test by modification time
    only with ``busy_after_s`` > 0 [s]."""
    from mhhtof.trainer.run_folder import RunPaths, read_json

    paths = RunPaths(run_dir)
    if not paths.config.is_file():
        return MISSING, "no run folder" if not paths.root.exists() else "no config.json"
    total = int(read_json(paths.config)["train"]["total_steps"])
    if paths.summary.is_file():
        summary = read_json(paths.summary)
        steps = int(summary.get("steps", 0))
        if steps >= total or summary.get("stopped_early"):
            why = f"stopped early at {steps:,} steps ({summary.get('stop_reason', '')})" \
                if summary.get("stopped_early") and steps < total else f"{steps:,} of {total:,} steps"
            return FINISHED, why
    if busy_after_s > 0:
        newest = _newest_mtime(paths.root)
        now = time.time() if now is None else now
        if newest is not None and now - newest < busy_after_s:
            return BUSY, f"changed {now - newest:.0f} s ago: another process may be training it"
    latest = paths.latest_checkpoint()
    if latest is None:
        return NO_CHECKPOINT, f"no checkpoint yet (of {total:,} steps)"
    return RESUMABLE, f"checkpoint at {latest[0]:,} of {total:,} steps"


def _newest_mtime(root: Path) -> float | None:
    newest = None
    for dirpath, _, files in os.walk(root):
        for name in files:
            try:
                mtime = os.stat(os.path.join(dirpath, name)).st_mtime
            except OSError:
                continue
            newest = mtime if newest is None else max(newest, mtime)
    return newest


# ------------------------------------------------------------------------------------------------ training
@dataclass(frozen=True)
class TrainTask:
    """Train (or resume, or skip) one run of the sweep."""

    spec: RunSpec
    run_dir: str
    budget: Budget
    scenario_cache: str | None = None
    busy_after_s: float = 0.0
    """A folder changed less than this long ago is busy (0: never; the sweep's own folders are locked) [s]."""


def budget_configs(budget: Budget, spec: RunSpec):
    """(TrainConfig, PPOConfig, EnvConfig) of one run of ``budget``."""
    from dataclasses import replace

    from mhhtof.trainer.env_config import EnvConfig
    from mhhtof.trainer.train_config import PPOConfig, TrainConfig

    config = TrainConfig(variant=spec.variant, profile=spec.profile, seed=spec.seed, total_steps=budget.steps,
                         eval_every_steps=budget.eval_every_steps)
    return (replace(config, **budget.train_settings), replace(PPOConfig(), **budget.ppo_settings),
            EnvConfig.for_profile(spec.profile, **budget.env_settings))


def budget_sets(budget: Budget, config, cache_dir: Path | None = None):
    """The profile's default scenario sets (trainer/training_data.py), cut to the budget's scenario counts."""
    from mhhtof.trainer.training_data import ScenarioSets, default_sets

    sets = default_sets(config, cache_dir)
    if budget.max_train_scenarios is None and budget.max_val_scenarios is None:
        return sets
    train = sets.train[:budget.max_train_scenarios] if budget.max_train_scenarios else sets.train
    val = sets.val[:budget.max_val_scenarios] if budget.max_val_scenarios else sets.val
    return ScenarioSets(train, val, f"{sets.source}; budget {budget.name}: the first {len(train)} training and "
                                    f"{len(val)} validation files")


def execute_train(task: TrainTask) -> dict[str, Any]:
    """The training task (module docstring); a record of what it did (``action``, ``state``, ``detail``,
    ``error``). Exceptions become ``error``: one failed run does not stop the sweep."""
    from mhhtof.trainer.train import resume_run, train

    run_dir = Path(task.run_dir)
    record: dict[str, Any] = {"run": task.spec.name, "run_dir": str(run_dir), "error": None}
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    with _RunLock(run_dir) as lock:
        if not lock.acquired:
            return {**record, "state": BUSY, "action": "skipped", "detail": "locked by another sweep"}
        state, detail = run_state(run_dir, busy_after_s=task.busy_after_s)
        record.update(state=state, detail=detail)
        try:
            if state in (FINISHED, BUSY):
                return {**record, "action": "skipped"}
            if state == RESUMABLE:
                result = resume_run(run_dir, None, progress=False, log=_quiet)
                action = f"resumed from step {result.start_step:,} to {result.steps:,}"
            else:
                if state == NO_CHECKPOINT:
                    aside = _move_aside(run_dir)
                    record["detail"] = f"{detail}; the partial folder moved to {aside.name}"
                config, ppo, env_config = budget_configs(task.budget, task.spec)
                cache = Path(task.scenario_cache) if task.scenario_cache else None
                sets = budget_sets(task.budget, config, cache)
                result = train(config, ppo, run_dir, sets, env_config=env_config, progress=False, log=_quiet)
                action = f"trained {result.steps:,} steps"
        except Exception as error:  # reported in the sweep's summary and the report; the others go on
            return {**record, "action": "failed", "error": f"{type(error).__name__}: {error}",
                    "wall_s": time.perf_counter() - started}
    return {**record, "action": action, "wall_s": time.perf_counter() - started, "steps": result.steps}


class _RunLock:
    """An exclusive, non-blocking flock on ``RUNS/.<name>.lock`` while a task works on a run folder."""

    def __init__(self, run_dir: Path) -> None:
        self.path = run_dir.parent / f".{run_dir.name}.lock"
        self.acquired = False
        self._fd: int | None = None

    def __enter__(self) -> "_RunLock":
        self._fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            self.acquired = True
        except BlockingIOError:
            self.acquired = False
        return self

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            if self.acquired:
                fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)


def _move_aside(run_dir: Path) -> Path:
    k = 1
    while (aside := run_dir.with_name(f"{run_dir.name}.partial-{k}")).exists():
        k += 1
    os.replace(run_dir, aside)
    return aside


def _quiet(message: str) -> None:
    """The trainer's log lines (resume notes, scenario generation) are not the sweep's."""


# ------------------------------------------------------------------------------------------------ evaluation
@dataclass(frozen=True)
class EvalTask:
    """Evaluate one policy (a run's best model, or the fixed-weight planner) on the held-out scenarios."""

    label: str
    """The run's name, or ``fixed``."""
    policy: str
    """``fixed`` or the run folder."""
    profile: str
    scenarios: tuple[str, ...]
    env_config: dict[str, Any]
    out_dir: str
    log_scenarios: tuple[str, ...] = ()
    """Scenario names whose episode logs are kept (``logs/<name>.json``) for the per-scenario figures."""
    max_steps: int | None = None
    """Cap on an episode's cycles besides the EnvConfig's own max_episode_steps (None: none)."""
    plots: bool = False
    """evaluate's own per-scenario figures for every scenario (slow; the report draws its own)."""
    extra: dict[str, Any] = field(default_factory=dict)


#: Modules of this package that only lay out results (tables, sentences, figures, the report, the budgets'
#: table): editing them cannot change an evaluation, so they stay out of ``code_fingerprint``.
REPORT_ONLY_MODULES = ("trainer/reproduce/report.py", "trainer/reproduce/tables.py",
                       "trainer/reproduce/findings.py", "trainer/reproduce/figures.py",
                       "trainer/reproduce/paper.py", "trainer/reproduce/results.py")


def code_fingerprint() -> str:
    """SHA-256 over the Python sources of mhhtof.{runtime,trainer,export} (relative path and bytes, sorted),
    without ``REPORT_ONLY_MODULES``: the code an evaluation's numbers come from."""
    import mhhtof.export
    import mhhtof.runtime
    import mhhtof.trainer

    digest = hashlib.sha256()
    for package in (mhhtof.runtime, mhhtof.trainer, mhhtof.export):
        root = Path(package.__file__).resolve().parent
        for path in sorted(root.rglob("*.py")):
            rel = f"{root.name}/{path.relative_to(root).as_posix()}"
            if rel in REPORT_ONLY_MODULES or "__pycache__" in path.parts:
                continue
            digest.update(rel.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:24]


def fingerprint(task: EvalTask) -> dict[str, Any]:
    """What an evaluation's result depends on (module docstring)."""
    from mhhtof.trainer.run_folder import MODEL_FILE, VECNORM_FILE, RunPaths

    if task.policy == FIXED:
        model: dict[str, str | None] = {"policy": FIXED}
    else:
        best = RunPaths(task.policy).best
        model = {name: _sha256(best / name) for name in (MODEL_FILE, VECNORM_FILE)}
    return {"label": task.label, "profile": task.profile, "model": model,
            "scenarios": [[Path(p).name, _sha256(Path(p))] for p in task.scenarios],
            "env_config": task.env_config, "max_steps": task.max_steps, "log_scenarios": list(task.log_scenarios),
            "code": {"sources": code_fingerprint()}}


def cached_evaluation(task: EvalTask) -> bool:
    """True when ``task.out_dir`` holds a complete evaluation with the task's fingerprint."""
    out = Path(task.out_dir)
    stored = out / "fingerprint.json"
    if not (stored.is_file() and (out / "summary.json").is_file() and (out / "metrics.csv").is_file()):
        return False
    try:
        return json.loads(stored.read_text()) == json.loads(json.dumps(fingerprint(task)))
    except (OSError, ValueError):
        return False


def execute_eval(task: EvalTask) -> dict[str, Any]:
    """The evaluation task: ``evaluate`` (trainer/evaluation.py) into ``task.out_dir``, unless cached; a record
    (``action``: cached / evaluated / failed, ``error``)."""
    import shutil

    from mhhtof.trainer.env_config import EnvConfig
    from mhhtof.trainer.evaluation import evaluate
    from mhhtof.trainer.run_folder import write_json

    record: dict[str, Any] = {"label": task.label, "profile": task.profile, "out_dir": task.out_dir, "error": None}
    if cached_evaluation(task):
        return {**record, "action": "cached"}
    out = Path(task.out_dir)
    shutil.rmtree(out, ignore_errors=True)
    (out / "logs").mkdir(parents=True)
    keep = set(task.log_scenarios)

    def keep_log(log, world, metrics) -> None:
        if log.name in keep:
            write_json(out / "logs" / f"{log.name}.json", log.to_record())

    started = time.perf_counter()
    try:
        report = evaluate([Path(p) for p in task.scenarios], task.policy, task.profile, out_dir=out,
                          plots=task.plots, max_steps=task.max_steps,
                          env_config=EnvConfig.from_dict(task.env_config), on_episode=keep_log)
    except Exception as error:  # an unusable policy: reported, the sweep goes on
        return {**record, "action": "failed", "error": f"{type(error).__name__}: {error}"}
    write_json(out / "fingerprint.json", fingerprint(task))
    return {**record, "action": "evaluated", "wall_s": time.perf_counter() - started,
            "n_errors": report.n_errors}


def _sha256(path: Path) -> str | None:
    if not path.is_file():
        return None
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


# ------------------------------------------------------------------------------------------------ held out
@dataclass(frozen=True)
class HeldOut:
    """The scenarios of one profile that the evaluation runs on, none of them in any run's training files: the
    runs' validation files (they chose each run's best model), (vehicle) the paper's Table 10 scenarios, and
    (pedestrian) a test set of generated scenarios that no run trained on or chose a model on
    (``training_data.pedestrian_test_pairs``)."""

    profile: str
    val: tuple[Path, ...]
    report: tuple[Path, ...]
    env_config: dict[str, Any]
    notes: tuple[str, ...] = ()
    n_train: int = 0
    """Training files of the runs (the largest count among them) [-]."""
    test: tuple[Path, ...] = ()
    """(pedestrian) The test scenes: generated seeds no run trained on or chose its best model on (the report's
    "Table 8 (pedestrian, test)", where the findings judge the pedestrian); empty for the vehicle."""

    @property
    def files(self) -> tuple[Path, ...]:
        return self.val + self.report + self.test


def held_out(profile: str, run_dirs: Sequence[Path], budget: Budget, cache_dir: Path | None = None) -> HeldOut:
    """The held-out set of ``profile`` from the recorded scenario lists of its runs (config.json); the budget's
    default sets where no run has a config yet. Scenarios some run trained on are dropped, with a note. The
    pedestrian test set follows the first run's validation seeds (generated into ``cache_dir`` when missing)."""
    from mhhtof.benchmarks.scenario_paths import shared_scenarios_dir
    from mhhtof.trainer.run_folder import RunPaths, read_json
    from mhhtof.trainer.train_config import TrainConfig
    from mhhtof.trainer.training_data import REPORT_SCENARIOS, generated_scenarios, pedestrian_test_pairs

    notes: list[str] = []
    records = [read_json(RunPaths(d).config) for d in run_dirs if RunPaths(d).config.is_file()]
    if records:
        vals = [tuple(Path(p) for p in r["scenarios"]["val"]) for r in records]
        val = vals[0]
        # by file name: the generated scenarios of two runs may sit in two caches (one per generator version),
        # and a name (family and seed) is what decides whether a run trained on it
        names = [tuple(p.name for p in v) for v in vals]
        if any(n != names[0] for n in names[1:]):
            common = set.intersection(*(set(n) for n in names))
            val = tuple(p for p in val if p.name in common)
            notes.append(f"the runs' validation lists differ; the {len(val)} files all of them share are used")
        envs = [r["env_config"] for r in records]
        env_config = envs[0]
        if any(e != env_config for e in envs[1:]):
            notes.append("the runs' EnvConfigs differ; each run is evaluated with its own, the fixed-weight planner "
                         "with the first run's")
        trained = {Path(p).name for r in records for p in r["scenarios"]["train"]}
        n_train = max(len(r["scenarios"]["train"]) for r in records)
        known = {f.name for f in fields(TrainConfig)}
        config = TrainConfig(**{k: v for k, v in records[0].get("train", {}).items() if k in known})
    else:
        spec = RunSpec(profile, budget.variants[0], 0)
        config, _, env = budget_configs(budget, spec)
        sets = budget_sets(budget, config, cache_dir)
        val, env_config, trained, n_train = sets.val, env.to_dict(), {p.name for p in sets.train}, len(sets.train)
    test: tuple[Path, ...] = ()
    if profile == "pedestrian":
        pairs = pedestrian_test_pairs(config)[:budget.max_test_scenarios]
        val_names = {v.name for v in val}
        test = tuple(p for p in generated_scenarios(pairs, cache_dir) if p.name not in val_names)
    report: tuple[Path, ...] = ()
    if profile == "vehicle":
        root = shared_scenarios_dir()
        found = [] if root is None else [Path(root) / f"{name}.xml" for name in REPORT_SCENARIOS]
        report = tuple(p for p in found if p.is_file() and p not in val)
        missing = [n for n in REPORT_SCENARIOS if n not in {p.stem for p in report}]
        if missing:
            notes.append("Table 10 scenarios not found: " + ", ".join(missing))
    leaked = sorted(p.name for p in (*val, *report, *test) if p.name in trained)
    if leaked:
        notes.append("dropped from the held-out set because a run trained on them: " + ", ".join(leaked))
        val = tuple(p for p in val if p.name not in trained)
        report = tuple(p for p in report if p.name not in trained)
        test = tuple(p for p in test if p.name not in trained)
    return HeldOut(profile, tuple(val), report, env_config, tuple(notes), n_train, test)


def eval_tasks(held: HeldOut, run_dirs: Sequence[Path], eval_root: Path) -> list[EvalTask]:
    """The fixed-weight planner and every run folder with a best model, on ``held``'s scenarios."""
    from mhhtof.trainer.run_folder import RunPaths, read_json

    scenarios = tuple(str(p) for p in held.files)
    logs = tuple(p.stem for p in held.report)
    tasks = [EvalTask(FIXED, FIXED, held.profile, scenarios, held.env_config, str(eval_root / held.profile / FIXED),
                      logs)]
    for run_dir in run_dirs:
        paths = RunPaths(run_dir)
        if not (paths.best / "model.zip").is_file():
            continue
        env_config = read_json(paths.config)["env_config"]
        tasks.append(EvalTask(paths.root.name, str(paths.root), held.profile, scenarios, env_config,
                              str(eval_root / held.profile / paths.root.name), logs))
    return tasks


__all__ = ["RunSpec", "plan_runs", "run_state", "TrainTask", "execute_train", "budget_configs", "budget_sets",
           "EvalTask", "execute_eval", "fingerprint", "code_fingerprint", "REPORT_ONLY_MODULES", "cached_evaluation",
           "HeldOut", "held_out", "eval_tasks",
           "MISSING", "FINISHED", "RESUMABLE", "NO_CHECKPOINT", "BUSY", "FIXED", "BUSY_AFTER_S"]
