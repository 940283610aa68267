"""The default training and validation sets: disjoint seeds and files, the generated-scenario cache, shards."""

from __future__ import annotations

from pathlib import Path

import pytest

from mhhtof.trainer.bundled import bundled_scenarios
from mhhtof.trainer.env import split_of
from mhhtof.trainer.scenario_generator import BUNDLED_FAMILIES, FAMILIES
from mhhtof.trainer.train_config import TrainConfig
from mhhtof.trainer.training_data import (NoScenariosError, explicit_sets, pedestrian_pairs, pedestrian_sets,
                                          shards, vehicle_sets, REPORT_SCENARIOS)


def test_default_pedestrian_pairs_are_450_training_seeds_disjoint_from_validation():
    train, val = pedestrian_pairs(TrainConfig(profile="pedestrian"))
    assert len(train) == 450 and len(set(train)) == 450
    assert {f for f, _ in train} == set(FAMILIES) == {f for f, _ in val}
    assert all(sum(f == g for g, _ in train) == 50 for f in FAMILIES)  # 50 of each of the nine families
    assert {s % 3 for f, s in train if f == "crowd"} == {0, 1, 2}  # every difficulty level
    assert min(s for _, s in train) >= 1000 and max(s for _, s in val) < 1000
    assert sorted({s for _, s in val}) == [0, 1, 2, 3, 4]


def test_pedestrian_sets_generate_into_the_cache_once(tmp_path):
    config = TrainConfig(profile="pedestrian", pedestrian_train_scenarios=5, pedestrian_val_seeds=3)
    calls: list[tuple[int, int]] = []
    sets = pedestrian_sets(config, cache_dir=tmp_path, progress=lambda done, total: calls.append((done, total)))
    assert len(sets.train) == 5 and len(sets.val) == 3 * len(FAMILIES)
    assert all(p.is_file() and p.is_relative_to(tmp_path) for p in sets.train)
    bundled = {p.resolve() for p in bundled_scenarios()}
    val_bundled = [p for p in sets.val if p.resolve() in bundled]
    assert len(val_bundled) == 2 * len(BUNDLED_FAMILIES)  # seeds 0 and 1 of the bundled families
    assert not {p.name for p in sets.train} & {p.name for p in sets.val}
    # train + the validation seeds that are not bundled: seed 2 of the bundled families, 0-2 of the others
    generated = 5 + 3 * len(FAMILIES) - 2 * len(BUNDLED_FAMILIES)
    assert calls[-1] == (generated, generated)
    calls.clear()
    assert pedestrian_sets(config, cache_dir=tmp_path, progress=lambda d, t: calls.append((d, t))) == sets
    assert calls == []  # all cached


def test_vehicle_sets_follow_the_file_name_hash(scenarios_dir):
    sets = vehicle_sets(TrainConfig(profile="vehicle"), scenarios_dir)
    assert sets.train and sets.val and not set(sets.train) & set(sets.val)
    assert all(split_of(p, 0.2) == "val" for p in sets.val)
    assert all(split_of(p, 0.2) == "train" for p in sets.train)
    # the paper's Table 10 scenarios are in neither set, and every other file is in one of them
    used = {p.stem for p in sets.train + sets.val}
    assert not used & set(REPORT_SCENARIOS)
    present = {p.stem for p in scenarios_dir.glob("*.xml")}
    assert used == present - set(REPORT_SCENARIOS)


def test_vehicle_sets_without_scenarios_say_where_they_looked(tmp_path):
    with pytest.raises(NoScenariosError, match="no vehicle scenarios"):
        vehicle_sets(TrainConfig(profile="vehicle"), tmp_path / "absent")


def test_explicit_sets_refuse_overlap():
    files = bundled_scenarios()
    with pytest.raises(ValueError, match="overlap"):
        explicit_sets(files[:2], files[1:3], TrainConfig())
    sets = explicit_sets(files[:2], files[2:3], TrainConfig())
    assert sets.train == tuple(files[:2]) and sets.val == (files[2],)


def test_shards_deal_files_round_robin():
    files = [Path(f"f{k}.xml") for k in range(5)]
    assert shards(files, 2) == [tuple(files[0::2]), tuple(files[1::2])]
    assert shards(files[:1], 2) == [tuple(files[:1])] * 2  # too few: every environment gets all
    assert shards(files, 2, enabled=False) == [tuple(files)] * 2
