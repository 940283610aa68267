"""The run folder of ``mhhtof train``: its layout, the recorded configuration and provenance, the series.

    OUT/config.json              TrainConfig, PPOConfig, EnvConfig, variant, scenario lists, the planner's
                                 settings, versions, git commit, command line, seed; a "resumes" list grows
                                 with each --resume
    OUT/env_config.json          the EnvConfig alone (EnvConfig.load_json)
    OUT/eval.csv, OUT/eval.json  the evaluation series (one row per evaluation; the JSON adds per-scenario rows)
    OUT/summary.json             written at the end: steps, best step and reward, early stop, steps/s
    OUT/best/                    model.zip + vecnormalize.pkl + eval.json of the best evaluation so far
    OUT/final/                   model.zip + vecnormalize.pkl at the end of training
    OUT/checkpoints/step_N/      model.zip + vecnormalize.pkl + state.json (resumable)
    OUT/tb/                      TensorBoard events and SB3's progress CSV (one file per session)
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

CONFIG_FILE = "config.json"
EVAL_CSV = "eval.csv"
EVAL_JSON = "eval.json"
SUMMARY_FILE = "summary.json"
MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.pkl"
STATE_FILE = "state.json"
#: Version of the run folder's layout and config.json schema.
RUN_SCHEMA = 1


class RunPaths:
    """Paths inside one run folder."""

    def __init__(self, root: Path | str) -> None:
        self.root = Path(root)

    @property
    def config(self) -> Path:
        return self.root / CONFIG_FILE

    @property
    def eval_csv(self) -> Path:
        return self.root / EVAL_CSV

    @property
    def eval_json(self) -> Path:
        return self.root / EVAL_JSON

    @property
    def summary(self) -> Path:
        return self.root / SUMMARY_FILE

    @property
    def best(self) -> Path:
        return self.root / "best"

    @property
    def final(self) -> Path:
        return self.root / "final"

    @property
    def checkpoints(self) -> Path:
        return self.root / "checkpoints"

    @property
    def tensorboard(self) -> Path:
        return self.root / "tb"

    def checkpoint(self, step: int) -> Path:
        return self.checkpoints / f"step_{step:010d}"

    def list_checkpoints(self) -> list[tuple[int, Path]]:
        """(step, folder) of the complete checkpoints, oldest first."""
        out = []
        if self.checkpoints.is_dir():
            for p in self.checkpoints.iterdir():
                if p.name.startswith("step_") and (p / STATE_FILE).is_file() and (p / MODEL_FILE).is_file():
                    try:
                        out.append((int(p.name[5:]), p))
                    except ValueError:
                        continue
        return sorted(out)

    def latest_checkpoint(self) -> tuple[int, Path] | None:
        found = self.list_checkpoints()
        return found[-1] if found else None


def jsonable(value: Any) -> Any:
    """Dataclasses, paths, numpy values, tuples, classes and non-finite floats made JSON-safe."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, type):
        return f"{value.__module__}.{value.__qualname__}"
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return repr(value)


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as JSON atomically (temporary file, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(jsonable(data), indent=2) + "\n")
    os.replace(tmp, path)


def read_json(path: Path) -> Any:
    return json.loads(Path(path).read_text())


def versions() -> dict[str, str | None]:
    """Versions of Python and the packages a run depends on."""
    from importlib import metadata

    out: dict[str, str | None] = {"python": platform.python_version(), "platform": platform.platform()}
    for name in ("mhhtof", "torch", "stable-baselines3", "sb3-contrib", "gymnasium", "numpy", "numba",
                 "commonroad-io", "commonroad-drivability-checker", "commonroad-route-planner"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_state() -> dict[str, Any]:
    """Commit and dirty flag of the checkout the trainer runs from (None outside a git checkout)."""
    repo = Path(__file__).resolve().parents[1]

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def env_record(env: Any) -> dict[str, Any]:
    """What the environment was built with besides its EnvConfig (which config.json keeps as "env_config"):
    the planner's settings, the observation layout, the spaces."""
    record: dict[str, Any] = {}
    for name, key in (("config", "planner_config"), ("obs_config", "obs_config")):
        value = getattr(env, name, None)
        if value is not None:
            record[key] = jsonable(value)
    record["observation_dim"] = int(env.observation_space.shape[0])
    record["action_dim"] = int(env.action_space.shape[0])
    return record


def changed_fields(recorded: Any, current: Any, prefix: str = "") -> list[str]:
    """"path: recorded -> current" for every leaf of two JSON-like values (dicts compared key by key) that differs;
    a key on one side only counts as changed (missing: None)."""
    if isinstance(recorded, dict) and isinstance(current, dict):
        out: list[str] = []
        for key in sorted(set(recorded) | set(current), key=str):
            name = f"{prefix}.{key}" if prefix else str(key)
            out += changed_fields(recorded.get(key), current.get(key), name)
        return out
    return [] if recorded == current else [f"{prefix or '(value)'}: {recorded!r} -> {current!r}"]


def command_line() -> str:
    return " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])


def now_iso() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


EVAL_COLUMNS = ("step", "mean_reward", "std_reward", "mean_length", "goal_rate", "collision_rate",
                "mean_cost_default", "episodes", "wall_s")


def write_series(paths: RunPaths, records: list[dict[str, Any]]) -> None:
    """eval.csv (the rows) and eval.json (rows with per-scenario results)."""
    paths.root.mkdir(parents=True, exist_ok=True)
    tmp = paths.eval_csv.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=EVAL_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for rec in records:
            writer.writerow({k: ("" if rec.get(k) is None else rec.get(k)) for k in EVAL_COLUMNS})
    os.replace(tmp, paths.eval_csv)
    write_json(paths.eval_json, {"schema": RUN_SCHEMA, "evaluations": records})


def read_series(run_dir: Path | str) -> list[dict[str, Any]]:
    """The evaluation rows of a run folder (from eval.json, else eval.csv), sorted by step."""
    paths = RunPaths(run_dir)
    if paths.eval_json.is_file():
        rows = read_json(paths.eval_json)["evaluations"]
    elif paths.eval_csv.is_file():
        with paths.eval_csv.open() as fh:
            rows = [{k: (float(v) if v not in ("", None) else math.nan) for k, v in r.items()}
                    for r in csv.DictReader(fh)]
    else:
        raise FileNotFoundError(f"{run_dir}: no {EVAL_JSON} or {EVAL_CSV} (not a training run folder?)")
    for r in rows:
        for k, v in list(r.items()):
            if v is None and k != "per_scenario":
                r[k] = math.nan
    return sorted(rows, key=lambda r: r["step"])


def save_model(folder: Path, model: Any, vec_normalize: Any) -> None:
    """model.zip and vecnormalize.pkl into ``folder`` (written beside, then moved, so a crash keeps the old)."""
    tmp = folder.with_name(folder.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    model.save(tmp / MODEL_FILE)
    if vec_normalize is not None:
        vec_normalize.save(str(tmp / VECNORM_FILE))
    old = folder.with_name(folder.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if folder.exists():
        os.replace(folder, old)
    os.replace(tmp, folder)
    shutil.rmtree(old, ignore_errors=True)


__all__ = ["RunPaths", "jsonable", "write_json", "read_json", "versions", "git_state", "env_record",
           "write_series", "read_series", "save_model", "command_line", "now_iso", "RUN_SCHEMA", "MODEL_FILE",
           "VECNORM_FILE", "STATE_FILE", "EVAL_COLUMNS"]
