"""The bundled scenarios and the runtime's demo recording are exactly what the generator makes (no drift)."""

from __future__ import annotations

import numpy as np
import pytest

from mhhtof.trainer import bundled_scenarios
from mhhtof.trainer.scenario_generator import BUNDLED_FAMILIES, BUNDLED_SEEDS, scenario_name, write_scenario

#: The writer rounds to 4 decimals; values are compared with a tolerance above that, so only real drift fails.
ATOL = 1e-3


def _summary(path) -> dict[str, np.ndarray | str | float]:
    """Parsed content of a CommonRoad file, as comparable arrays (no dates, no formatting)."""
    from commonroad.common.file_reader import CommonRoadFileReader
    scenario, problems = CommonRoadFileReader(str(path)).open()
    out: dict = {"id": str(scenario.scenario_id), "dt": float(scenario.dt)}
    for ll in sorted(scenario.lanelet_network.lanelets, key=lambda x: x.lanelet_id):
        key = f"lanelet{ll.lanelet_id}"
        out[key] = np.vstack((ll.left_vertices, ll.center_vertices, ll.right_vertices))
        out[key + "links"] = repr((sorted(ll.predecessor), sorted(ll.successor), ll.adj_left, ll.adj_right,
                                   sorted(t.name for t in ll.lanelet_type)))
    for o in sorted(scenario.obstacles, key=lambda x: x.obstacle_id):
        key = f"obstacle{o.obstacle_id}"
        out[key + "kind"] = repr((o.obstacle_type.name, type(o.obstacle_shape).__name__, o.obstacle_role.name))
        pred = getattr(o, "prediction", None)
        states = [o.initial_state] + (list(pred.trajectory.state_list) if pred is not None else [])
        out[key] = np.array([[s.time_step, *s.position, s.orientation, s.velocity] for s in states])
    for pid, p in sorted(problems.planning_problem_dict.items()):
        i = p.initial_state
        out[f"problem{pid}init"] = np.array([i.time_step, *i.position, i.orientation, i.velocity])
        for g, gs in enumerate(p.goal.state_list):
            out[f"problem{pid}goal{g}"] = np.array([gs.time_step.start, gs.time_step.end, *gs.position.center,
                                                     gs.position.length, gs.position.width,
                                                     gs.position.orientation])
    return out


def test_bundled_scenarios_are_what_the_generator_makes(tmp_path):
    bundled = {p.stem: p for p in bundled_scenarios()}
    expected = {scenario_name(f, s): (f, s) for f in BUNDLED_FAMILIES for s in BUNDLED_SEEDS}
    assert set(bundled) == set(expected)
    for stem, (family, seed) in expected.items():
        fresh = write_scenario(family, seed, tmp_path)
        a, b = _summary(bundled[stem]), _summary(fresh)
        assert a.keys() == b.keys(), stem
        for key in a:
            if isinstance(a[key], np.ndarray):
                assert a[key].shape == b[key].shape and np.allclose(a[key], b[key], atol=ATOL), (stem, key)
            else:
                assert a[key] == b[key], (stem, key)


def test_demo_recording_is_the_bundled_crosswalk():
    from mhhtof.runtime.recording import demo_recording
    from mhhtof.trainer.recording_writer import recording_from_world
    from mhhtof.trainer.scenario_adapter import load_scenario
    demo = demo_recording()
    path = next(p for p in bundled_scenarios() if p.stem == scenario_name("crosswalk", 0))
    fresh = recording_from_world(load_scenario(path, "pedestrian"))
    assert demo.name == fresh.name and demo.profile == "pedestrian"
    for name in fresh.__dataclass_fields__:
        a, b = getattr(demo, name), getattr(fresh, name)
        if isinstance(a, np.ndarray) and a.dtype.kind == "f":
            assert a.shape == b.shape and np.allclose(a, b, atol=1e-9, equal_nan=True), name
        elif isinstance(a, np.ndarray):
            assert np.array_equal(a, b), name
        else:
            assert a == b or a != a and b != b, name


@pytest.mark.parametrize("family", BUNDLED_FAMILIES)
def test_bundled_defaults_cover_every_bundled_family(family):
    names = {p.stem for p in bundled_scenarios()}
    assert all(scenario_name(family, s) in names for s in BUNDLED_SEEDS)
