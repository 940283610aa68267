"""The default training and validation scenarios of each profile, and the generated-scenario cache.

Vehicle: the CommonRoad files of ``../shared/scenarios/`` (or ``MHHTOF_SCENARIOS``), split by ``env.split_of``:
a SHA-256 of the file name decides, ``val_fraction`` (0.2) of the files are validation. Stable across machines
and folder moves, and a new file never moves an old one to the other side. The paper's per-scenario scenarios
(Table 10: ``REPORT_SCENARIOS``) are held out of both: no default vehicle model trains or is selected on them, so
the reproduction report (issue 12) evaluates learned policies on them as unseen scenarios.

Pedestrian: the scenario generator (``trainer/scenario_generator.py``), by seed, all nine families (the
original four and the five everyday ones of ``trainer/scenario_families/``). Validation = seeds
0 .. ``pedestrian_val_seeds``-1 of every family (45 scenarios; seeds 0 and 1 of the original four are the bundled
scenarios, the main job's evaluation set, so the default models never train on them; the everyday families are
not bundled, their validation files are generated like the training files); training =
``pedestrian_train_scenarios`` scenarios (450 by default: 50 per family), spread evenly over the families, from
seed ``pedestrian_train_seed_start`` (1000) upward; the seeds between the two (5 .. 9 of every family) are the
test set of the reproduction report (``pedestrian_test_pairs``). A seed's difficulty level is ``seed % 3`` in the
everyday families, so both sets hold every level. The two seed ranges are disjoint by construction, and the family set
is the generator's ``FAMILIES``, so families added to the generator join both sets. Generated files are cached
outside the repository (``--scenario-cache``, else ``$MHHTOF_CACHE/scenarios``, else
``$XDG_CACHE_HOME/mhhtof/scenarios``, else ``~/.cache/mhhtof/scenarios``), in a folder named by a hash of the
generator's source (``generator_fingerprint``: the generator, the family modules and jupedsim's version), so a
changed generator never serves stale files; a missing file is generated (0.05-0.3 s for the original families,
up to about 2 s for a 40-walker crowd on this loaded machine).
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from mhhtof.trainer.train_config import TrainConfig


@dataclass(frozen=True)
class ScenarioSets:
    """Training and validation files of a run and where they came from."""

    train: tuple[Path, ...]
    val: tuple[Path, ...]
    source: str
    """One line: the rule that made the sets."""

    def as_record(self) -> dict:
        return {"source": self.source, "train": [str(p) for p in self.train], "val": [str(p) for p in self.val]}


#: The paper's Table 10 scenarios (DEU_Salzwedel-80_1_T-2 stands in for DEU_Lengede-21_1_T-15, which is not
#: available), held out of the default vehicle training and validation sets.
REPORT_SCENARIOS: tuple[str, ...] = ("ZAM_Tjunction-1_119_T-1", "USA_Lanker-1_7_T-1", "DEU_Salzwedel-80_1_T-2")


class NoScenariosError(RuntimeError):
    """The default scenarios of a profile are not on this machine (the message says where they were looked for)."""


def default_cache_dir() -> Path:
    """Where generated scenarios are cached (module docstring)."""
    if os.environ.get("MHHTOF_CACHE"):
        return Path(os.environ["MHHTOF_CACHE"]) / "scenarios"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "mhhtof" / "scenarios"


def generator_fingerprint() -> str:
    """First 12 hex digits of the SHA-256 of the generator's source (the cache key): ``scenario_generator.py``,
    every module of ``scenario_families/`` (the everyday families), and the installed jupedsim's version (its
    simulation moves the crowds)."""
    from importlib import metadata

    from mhhtof.trainer import scenario_generator
    generator = Path(scenario_generator.__file__)
    digest = hashlib.sha256(generator.read_bytes())
    for module in sorted((generator.parent / "scenario_families").glob("*.py")):
        digest.update(module.name.encode() + b"\0" + module.read_bytes())
    try:
        digest.update(b"jupedsim " + metadata.version("jupedsim").encode())
    except metadata.PackageNotFoundError:
        digest.update(b"jupedsim none")
    return digest.hexdigest()[:12]


def generated_scenarios(pairs: Sequence[tuple[str, int]], cache_dir: Path | None = None,
                        progress: Callable[[int, int], None] | None = None) -> list[Path]:
    """The files of (family, seed) ``pairs`` in the cache, generating the missing ones (order kept).

    Files are written to a temporary name and renamed, so a crashed or parallel run never leaves half a file.
    """
    from mhhtof.trainer.scenario_generator import scenario_name, write_scenario

    folder = Path(cache_dir or default_cache_dir()) / f"pedestrian-{generator_fingerprint()}"
    folder.mkdir(parents=True, exist_ok=True)
    paths = [folder / f"{scenario_name(family, seed)}.xml" for family, seed in pairs]
    missing = [(pair, path) for pair, path in zip(pairs, paths) if not path.is_file()]
    for done, ((family, seed), path) in enumerate(missing):
        with tempfile.TemporaryDirectory(dir=folder) as tmp:
            written = write_scenario(family, seed, tmp)
            os.replace(written, path)
        if progress is not None:
            progress(done + 1, len(missing))
    return paths


def pedestrian_pairs(config: TrainConfig) -> tuple[list[tuple[str, int]], list[tuple[str, int]]]:
    """(train, val) (family, seed) pairs of the pedestrian sets (module docstring)."""
    from mhhtof.trainer.scenario_generator import FAMILIES

    per_family = math.ceil(config.pedestrian_train_scenarios / len(FAMILIES))
    start = config.pedestrian_train_seed_start
    train = [(f, start + k) for k in range(per_family) for f in FAMILIES][:config.pedestrian_train_scenarios]
    val = [(f, k) for f in FAMILIES for k in range(config.pedestrian_val_seeds)]
    if {s for _, s in train} & {s for _, s in val}:  # guarded by TrainConfig too
        raise ValueError("pedestrian training and validation seeds overlap")
    return train, val


#: Generator seeds per family of the pedestrian test set (``pedestrian_test_pairs``) [-].
PEDESTRIAN_TEST_SEEDS = 5


def pedestrian_test_pairs(config: TrainConfig, n_seeds: int = PEDESTRIAN_TEST_SEEDS) -> list[tuple[str, int]]:
    """(family, seed) pairs of the pedestrian test set: seeds ``pedestrian_val_seeds`` .. ``pedestrian_val_seeds``
    + ``n_seeds`` - 1 of every family (5..9 by default, 45 scenarios). No run trains on them (training starts at
    ``pedestrian_train_seed_start``) and none chooses its best model or its early stop on them (validation is
    seeds 0 .. ``pedestrian_val_seeds`` - 1), so a policy's figures on them carry no selection bias: the
    reproduction report judges the pedestrian policies there."""
    from mhhtof.trainer.scenario_generator import FAMILIES

    first = config.pedestrian_val_seeds
    if n_seeds < 1 or first + n_seeds > config.pedestrian_train_seed_start:
        raise ValueError(f"pedestrian test seeds {first}..{first + n_seeds - 1} must be at least one and stay below "
                         f"pedestrian_train_seed_start ({config.pedestrian_train_seed_start})")
    return [(f, k) for f in FAMILIES for k in range(first, first + n_seeds)]


def pedestrian_sets(config: TrainConfig, cache_dir: Path | None = None,
                    progress: Callable[[int, int], None] | None = None) -> ScenarioSets:
    """The generated pedestrian sets; the validation files of bundled seeds are the bundled files."""
    from mhhtof.trainer.bundled import bundled_scenarios
    from mhhtof.trainer.scenario_generator import scenario_name

    train_pairs, val_pairs = pedestrian_pairs(config)
    bundled = {p.stem: p for p in bundled_scenarios()}
    to_generate = train_pairs + [pair for pair in val_pairs if scenario_name(*pair) not in bundled]
    generated = dict(zip(to_generate, generated_scenarios(to_generate, cache_dir, progress)))
    val = [bundled.get(scenario_name(*pair)) or generated[pair] for pair in val_pairs]
    train = [generated[pair] for pair in train_pairs]
    source = (f"scenario_generator {generator_fingerprint()}: train {len(train)} scenarios, seeds "
              f"{config.pedestrian_train_seed_start}+ of each family; val seeds 0..{config.pedestrian_val_seeds - 1}"
              " of each family (0 and 1 of the bundled families bundled)")
    return ScenarioSets(tuple(train), tuple(val), source)


def vehicle_sets(config: TrainConfig, folder: Path | None = None) -> ScenarioSets:
    """``../shared/scenarios`` (or ``folder``) split by the file-name hash; NoScenariosError when absent."""
    from mhhtof.benchmarks.scenario_paths import shared_scenarios_dir, shared_scenarios_folder
    from mhhtof.trainer.env import scenario_files, select_split

    root = folder if folder is not None else shared_scenarios_dir()
    if root is None or not Path(root).is_dir():
        raise NoScenariosError(f"no vehicle scenarios: {shared_scenarios_folder()} does not exist or holds no "
                               "*.xml (set MHHTOF_SCENARIOS, or pass --scenarios)")
    files = [p for p in scenario_files(Path(root)) if p.stem not in REPORT_SCENARIOS]
    train = select_split(files, "train", config.val_fraction)
    val = select_split(files, "val", config.val_fraction)
    if not train or not val:
        raise NoScenariosError(f"{root}: the split leaves {len(train)} training and {len(val)} validation files")
    return ScenarioSets(tuple(train), tuple(val),
                        f"{Path(root).resolve()}: split_of(name, val_fraction={config.val_fraction}); held out: "
                        + ", ".join(REPORT_SCENARIOS))


def explicit_sets(train: Sequence[Path], val: Sequence[Path] | None, config: TrainConfig) -> ScenarioSets:
    """Sets from given paths: ``val`` as given, or, without it, the hash split of ``train``."""
    from mhhtof.trainer.env import scenario_files, select_split

    files = scenario_files(list(train))
    if val:
        val_files = scenario_files(list(val))
        overlap = {p.name for p in files} & {p.name for p in val_files}
        if overlap:
            raise ValueError(f"training and validation scenarios overlap: {sorted(overlap)[:5]}")
        return ScenarioSets(tuple(files), tuple(val_files), "given training and validation files")
    train_files = select_split(files, "train", config.val_fraction)
    val_files = select_split(files, "val", config.val_fraction)
    if not train_files or not val_files:
        raise ValueError(f"the hash split of {len(files)} files leaves {len(train_files)} for training and "
                         f"{len(val_files)} for validation; pass --val-scenarios")
    return ScenarioSets(tuple(train_files), tuple(val_files),
                        f"given files, split_of(name, val_fraction={config.val_fraction})")


def default_sets(config: TrainConfig, cache_dir: Path | None = None,
                 progress: Callable[[int, int], None] | None = None) -> ScenarioSets:
    """The profile's default sets (module docstring)."""
    if config.profile == "vehicle":
        return vehicle_sets(config)
    return pedestrian_sets(config, cache_dir, progress)


def shards(files: Sequence[Path], n: int, enabled: bool = True) -> list[tuple[Path, ...]]:
    """``files`` dealt round-robin to ``n`` environments (all files to each when disabled or too few)."""
    files = tuple(files)
    if not enabled or len(files) < n:
        return [files] * n
    return [files[k::n] for k in range(n)]


def clear_cache(cache_dir: Path | None = None) -> None:
    """Delete the generated-scenario cache."""
    shutil.rmtree(Path(cache_dir or default_cache_dir()), ignore_errors=True)


__all__ = ["ScenarioSets", "NoScenariosError", "REPORT_SCENARIOS", "default_sets", "vehicle_sets", "pedestrian_sets",
           "explicit_sets", "pedestrian_pairs", "pedestrian_test_pairs", "PEDESTRIAN_TEST_SEEDS", "generated_scenarios",
           "default_cache_dir", "generator_fingerprint", "shards", "clear_cache"]
