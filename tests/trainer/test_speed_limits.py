"""Speed limits from CommonRoad traffic signs along the reference path, and the reward's over-speed term that
uses them (issue 9: it compared with the profile's v_max, which feasibility already enforces, so it never fired)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crafted_scenarios import (add_moving_car, add_speed_limit_sign, planning_problem, split_straight_scenario,
                               straight_scenario, write_scenario)
from mhhtof.runtime.profiles import VEHICLE
from mhhtof.trainer.env import MhhtofEnv
from mhhtof.trainer.scenario_adapter import load_scenario
from mhhtof.trainer.speed_limits import lanelet_speed_limit, path_sign_speed_limits


def _file(folder: Path, name: str, scenario, v0: float = 5.0) -> Path:
    add_moving_car(scenario, 195.0, 0.5, 100)
    return write_scenario(folder / f"{name}.xml", scenario, planning_problem(150.0, (80, 90), v0_mps=v0))


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("limits")
    signed = straight_scenario("ZAM_Signed-1_1_T-1")
    add_speed_limit_sign(signed, 3.0)
    fast = straight_scenario("ZAM_SignedFast-1_1_T-1")
    add_speed_limit_sign(fast, 3.0)
    split = split_straight_scenario("ZAM_SplitSigned-1_1_T-1")
    add_speed_limit_sign(split, 5.0, lanelet_ids=(101,), x_m=100.0)
    two = straight_scenario("ZAM_TwoSigns-1_1_T-1")  # two signs on one lanelet: the smaller holds
    add_speed_limit_sign(two, 7.0, sign_id=901)
    add_speed_limit_sign(two, 4.0, sign_id=902)
    return {
        "signed": _file(folder, "ZAM_Signed-1_1_T-1", signed),
        "signed_fast": _file(folder, "ZAM_SignedFast-1_1_T-1", fast, v0=6.0),
        "unsigned": _file(folder, "ZAM_Unsigned-1_1_T-1", straight_scenario("ZAM_Unsigned-1_1_T-1")),
        "unsigned_fast": _file(folder, "ZAM_UnsignedFast-1_1_T-1", straight_scenario("ZAM_UnsignedFast-1_1_T-1"),
                               v0=11.0),
        "split": _file(folder, "ZAM_SplitSigned-1_1_T-1", split),
        "two": _file(folder, "ZAM_TwoSigns-1_1_T-1", two),
    }


def test_the_sign_gives_the_limit_along_the_path(files):
    world = load_scenario(files["signed"], "vehicle")
    assert world.speed_limit_mps.shape == world.reference_path.s.shape
    np.testing.assert_array_equal(world.speed_limit_mps, 3.0)
    assert world.speed_limit_from_sign.all()
    assert world.speed_limit_at(50.0) == 3.0 and world.speed_limit_at(-5.0) == 3.0 and world.speed_limit_at(1e4) == 3.0
    assert not world.speed_limit_mps.flags.writeable


def test_without_a_sign_the_comfort_speed_is_the_limit(files):
    world = load_scenario(files["unsigned"], "vehicle")
    np.testing.assert_array_equal(world.speed_limit_mps, VEHICLE.v_desired_mps)
    assert not world.speed_limit_from_sign.any() and world.speed_limit_at(50.0) == VEHICLE.v_desired_mps == 8.0
    pedestrian = load_scenario(files["unsigned"], "pedestrian")
    assert pedestrian.speed_limit_at(50.0) == pytest.approx(1.2)  # the pedestrian's comfort speed


def test_a_sign_holds_on_the_lanelets_that_reference_it(files):
    """Sign on the second lanelet (x >= 100 m) only: 8 m/s (comfort) before, 5 m/s after, a step at the join."""
    world = load_scenario(files["split"], "vehicle")
    ref = world.reference_path
    x = ref.x
    assert world.speed_limit_at(float(ref.project(50.0, 0.0)[0])) == 8.0
    assert world.speed_limit_at(float(ref.project(150.0, 0.0)[0])) == 5.0
    assert np.all(world.speed_limit_mps[x < 99.5] == 8.0) and np.all(world.speed_limit_mps[x > 100.5] == 5.0)
    assert np.all(world.speed_limit_from_sign == (world.speed_limit_mps == 5.0))


def test_the_smaller_of_two_signs_and_odd_values(files):
    world = load_scenario(files["two"], "vehicle")
    np.testing.assert_array_equal(world.speed_limit_mps, 4.0)
    network = world.scenario.lanelet_network
    assert lanelet_speed_limit(network, network.find_lanelet_by_id(100)) == 4.0
    # samples off every route lanelet (the straight extension beyond the map) take the nearest covered value
    out = path_sign_speed_limits(network, [100], np.array([50.0, 150.0, 250.0, 260.0]), np.zeros(4))
    np.testing.assert_array_equal(out, 4.0)
    assert np.isnan(path_sign_speed_limits(network, [100], np.array([250.0]), np.zeros(1))).all()  # nothing on it
    split = load_scenario(files["split"], "vehicle").scenario.lanelet_network
    out = path_sign_speed_limits(split, [100, 101], np.array([-20.0, 50.0, 150.0, 230.0]), np.zeros(4))
    assert np.isnan(out[0]) and np.isnan(out[1]) and out[2] == 5.0 and out[3] == 5.0


def _first_overspeed(path: Path) -> tuple[float, dict]:
    env = MhhtofEnv([path], split="all", seed=0)
    env.reset(options={"scenario": 0})
    _, _, _, _, info = env.step(np.zeros(6, dtype=np.float32))
    return info["reward_terms"]["risk/overspeed"], info


def test_overspeed_term_fires_above_the_sign_not_below_the_comfort_speed(files):
    """Through step(): -1 per m/s above the limit. 6 m/s under a 3 m/s sign costs about 3 per step; 5 m/s on a road
    without a sign (limit: 8 m/s comfort) costs nothing, 11 m/s there about 3 — v_max (13.9) never was exceeded."""
    term, info = _first_overspeed(files["signed_fast"])
    assert term == pytest.approx(-(info["v"] - 3.0)) and term < -2.0
    term, info = _first_overspeed(files["unsigned"])
    assert term == 0.0 and info["v"] < 8.0
    term, info = _first_overspeed(files["unsigned_fast"])
    assert term == pytest.approx(-(info["v"] - 8.0)) and term < -2.0 and info["v"] < VEHICLE.v_max_mps


def test_real_files_with_and_without_signs(scenarios_dir):
    """ZAM_Tjunction-1_119: 14 m/s signs on every lanelet of the route; USA_Lanker-1_3: 13.41 m/s (30 mph);
    GRC_NeaSmyrni-87_1: no sign, the comfort speed."""
    tjunction = load_scenario(scenarios_dir / "ZAM_Tjunction-1_119_T-1.xml", "vehicle")
    assert tjunction.speed_limit_from_sign.all() and np.all(tjunction.speed_limit_mps == 14.0)
    lanker = load_scenario(scenarios_dir / "USA_Lanker-1_3_T-1.xml", "vehicle")
    assert lanker.speed_limit_from_sign.all() and np.allclose(lanker.speed_limit_mps, 13.4112)
    greek = load_scenario(scenarios_dir / "GRC_NeaSmyrni-87_1_T-1.xml", "vehicle")
    assert not greek.speed_limit_from_sign.any() and np.all(greek.speed_limit_mps == 8.0)
