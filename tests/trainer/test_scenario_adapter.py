"""Scenario adapter: the real CommonRoad files (63 in ../shared/scenarios), the pitfalls NOTES.md records, bad
files, XML round trip."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mhhtof.runtime.world_model import ObstacleSet
from mhhtof.trainer.recording_writer import recording_from_world
from mhhtof.trainer.scenario_adapter import BEHIND_EGO_M, ScenarioError, ScenarioWorld, load_scenario

TIME_ONLY = {"BEL_Putte-8_2_T-1", "DEU_Guetersloh-32_1_T-1", "DEU_Moelln-10_2_T-1", "DEU_Muehlhausen-5_1_T-1",
             "ESP_Ceuta-5_2_T-1", "FRA_Anglet-1_1_T-1", "ITA_Empoli-7_2_T-1"}
OFF_MAP = "DEU_TestIntersectionInteract-3_1_T-1"
#: Bends the curvature limit cannot bring under the bound: the lanes leave no room to shift the path.
NARROW_BENDS = {"USA_Peach-2_1_T-1": "its second bend lies in a 2.5 m lane",
                "USA_Peach-3_1_T-1": "a 0.30 1/m kink of the centre line 3 m ahead of the ego's start, lane 2.75 m"}
#: Goal poses the path does not reach and no rule handles yet (open; seen since the second round of files).
OPEN_GOAL_POSES = {"USA_Peach-3_1_T-1": "the goal rectangle lies 2.2 m left of the route's centre line and asks "
                                        "for a 1.46 rad right turn within 13.6 m of a standing start; "
                                        "path_shaping.fit_goal_pose's bend is rejected"}


@pytest.fixture(scope="module")
def real_worlds(scenarios_dir) -> dict[str, ScenarioWorld | ScenarioError]:
    """Every real file loaded once for the vehicle profile (or the ScenarioError it raised)."""
    out: dict[str, ScenarioWorld | ScenarioError] = {}
    for path in sorted(scenarios_dir.glob("*.xml")):
        try:
            out[path.stem] = load_scenario(path, "vehicle")
        except ScenarioError as exc:
            out[path.stem] = exc
    return out


def test_all_real_files_load_except_the_off_map_one(real_worlds):
    assert len(real_worlds) >= 33
    failed = {name: str(err) for name, err in real_worlds.items() if isinstance(err, ScenarioError)}
    assert set(failed) == {OFF_MAP}
    assert "off the map" in failed[OFF_MAP] and "57.0 m" in failed[OFF_MAP]


def test_real_worlds_are_consistent(real_worlds):
    for name, w in real_worlds.items():
        if isinstance(w, ScenarioError):
            continue
        ref, c = w.reference_path, w.corridor
        assert w.name == name
        s, d = ref.project(w.initial_state.x_m, w.initial_state.y_m)
        # the path starts BEHIND_EGO_M behind the ego's projection and goes on far enough
        assert s == pytest.approx(BEHIND_EGO_M, abs=0.6), name
        assert ref.length_m - s >= 13.9 * 3.0 + 10.0 - 0.5, name
        lo, hi = c.bounds_at(s)
        assert hi < d < lo, name
        assert np.all(c.d_left_m > 0) and np.all(c.d_right_m < 0), name
        k, t = w.obstacle_states.shape[:2]
        assert w.obstacle_valid.shape == (k, t) and len(w.obstacle_ids) == k and t == w.n_total_steps
        assert np.isfinite(w.obstacle_states).all()
        assert np.all(w.obstacle_length_m > 0) and np.all(w.obstacle_width_m > 0)
        assert not w.obstacle_states.flags.writeable
        obs = w.obstacles_at(0, 31, 0.1)
        assert isinstance(obs, ObstacleSet) and len(obs) == k and obs.n_steps == 31
        assert 0.0 < w.v_desired_mps <= 13.9
        assert w.route_source in ("route-planner", "route-planner-survival"), name
        if w.has_position_goal:
            assert w.goal_center_xy is not None and w.goal_s_m is not None and w.goal_s_m > 0
        lo_t, hi_t = w.goal_time_steps
        assert 0 <= lo_t <= hi_t


def test_ego_duplicates_are_dropped(real_worlds):
    osc = real_worlds["OSC_PedestrianCollision-1_1_T-1"]
    assert [i for i, _ in osc.dropped_obstacles] == [34]
    assert 34 not in osc.obstacle_ids and "ego" in osc.dropped_obstacles[0][1]
    # DEU_AAH1-2: obstacle 10066 appears at step 55 exactly at the ego's initial state (its own log); the
    # other inD recordings carry the ego's own track from step 0
    duplicates = {"OSC_PedestrianCollision-1_1_T-1": [34], "DEU_AAH1-2_76900_T-7049": [10066],
                  "DEU_AAH1-2_7900_T-1049": [10023], "DEU_AachenAseag-1_80_T-99": [10009],
                  "DEU_AachenBendplatz-1_162280_T-2299": [10178], "DEU_AachenFrankenburg-1_2120_T-39": [10000]}
    for name, w in real_worlds.items():
        if isinstance(w, ScenarioError):
            continue
        expected = duplicates.get(name, [])
        assert [i for i, _ in w.dropped_obstacles] == expected, name
        assert all("the ego recorded as an obstacle" in reason for _, reason in w.dropped_obstacles), name
        # no kept obstacle sits on the ego at step 0
        states, valid = w.obstacle_arrays(0, 1, w.dt_s)
        dist = np.hypot(states[:, 0, 0] - w.initial_state.x_m, states[:, 0, 1] - w.initial_state.y_m)
        assert not np.any(valid[:, 0] & (dist < 1.0)), name


def test_time_only_goals(real_worlds):
    for name in TIME_ONLY:
        w = real_worlds[name]
        assert not w.has_position_goal and w.goal_center_xy is None and w.goal_s_m is None
        assert w.goal_time_steps == (33, 33)
        assert w.route_source == "route-planner-survival"
        # usable: the path covers what the ego can reach by step 33 at v_max plus a horizon
        s, _ = w.reference_path.project(w.initial_state.x_m, w.initial_state.y_m)
        assert w.reference_path.length_m - s >= 13.9 * (3.3 + 3.0)
        x, y, th, v = w.initial_state.x_m, w.initial_state.y_m, w.initial_state.theta_rad, w.initial_state.v_mps
        assert w.goal_reached(x, y, th, v, 33) and not w.goal_reached(x, y, th, v, 32)


def test_goal_checks_follow_commonroad(real_worlds):
    # GRC_NeaSmyrni-87_1 starts inside its goal rectangle: reached once the window (149-150) opens
    w = real_worlds["GRC_NeaSmyrni-87_1_T-1"]
    e = w.initial_state
    assert not w.goal_reached(e.x_m, e.y_m, e.theta_rad, e.v_mps, 0)
    assert w.goal_reached(e.x_m, e.y_m, e.theta_rad, e.v_mps, 149)
    # the recording's numpy goal check agrees with commonroad's on random states near each goal
    rng = np.random.default_rng(0)
    for name in ("GRC_NeaSmyrni-87_1_T-1", "USA_Lanker-1_2_T-1", "ZAM_Tjunction-1_119_T-1", "BEL_Leuven-19_1_T-1"):
        w = real_worlds[name]
        rec = recording_from_world(w)
        lo, hi = w.goal_time_steps
        hits = 0
        for _ in range(150):
            x, y = w.goal_center_xy + rng.normal(0.0, 2.0, 2)
            th, v, t = rng.uniform(-math.pi, math.pi), rng.uniform(0, 14), int(rng.integers(lo - 1, hi + 2))
            a = w.goal_reached(x, y, th, v, t)
            assert a == rec.goal_reached(x, y, th, v, t), (name, x, y, th, v, t)
            hits += a
        assert hits > 0, name


def test_scenario_dt_004_is_resampled(real_worlds):
    w = real_worlds["DEU_AAH1-2_76900_T-7049"]
    assert w.dt_s == pytest.approx(0.04) and w.last_obstacle_step == 149
    states, valid = w.obstacle_arrays(10, 31, 0.1)
    # planner step k is at scenario index 10 + 2.5 k: even k on a step, odd k halfway
    for k in range(0, 31, 2):
        i = 10 + int(2.5 * k)
        assert np.array_equal(valid[:, k], w.obstacle_valid[:, i])
        assert np.allclose(states[valid[:, k], k], w.obstacle_states[valid[:, k], i])
    both = w.obstacle_valid[:, 12] & w.obstacle_valid[:, 13]
    assert np.allclose(states[both, 1, :2], 0.5 * (w.obstacle_states[both, 12, :2] + w.obstacle_states[both, 13, :2]))
    # beyond the data (index > 149) nothing is valid
    _, valid = w.obstacle_arrays(140, 31, 0.1)
    assert valid[:, 4:].sum() == 0 and valid[:, :4].any()


def test_truncated_and_garbage_xml_raise_scenario_error(scenarios_dir, tmp_path):
    text = (scenarios_dir / "ZAM_Tjunction-1_1_T-1.xml").read_bytes()
    cut = tmp_path / "truncated.xml"
    cut.write_bytes(text[: len(text) // 2])
    with pytest.raises(ScenarioError, match="unreadable CommonRoad XML"):
        load_scenario(cut, "vehicle")
    junk = tmp_path / "junk.xml"
    junk.write_text("this is not xml")
    with pytest.raises(ScenarioError, match="unreadable"):
        load_scenario(junk, "vehicle")
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "missing.xml", "vehicle")
    assert issubclass(ScenarioError, ValueError)


def test_file_without_planning_problem(tmp_path):
    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
    from commonroad.planning.planning_problem import PlanningProblemSet
    from commonroad.scenario.scenario import Location, Tag

    from mhhtof.trainer.scenario_generator import generate_scenario
    scenario, _ = generate_scenario("sidewalk", 0)
    path = tmp_path / "no_problem.xml"
    CommonRoadFileWriter(scenario, PlanningProblemSet([]), author="t", affiliation="t", source="t",
                         tags={Tag.URBAN}, location=Location()).write_to_file(str(path), OverwriteExistingFile.ALWAYS)
    with pytest.raises(ScenarioError, match="no planning problem"):
        load_scenario(path, "pedestrian")


def test_generated_scenario_round_trips_through_xml(tmp_path):
    from commonroad.common.file_reader import CommonRoadFileReader

    from mhhtof.trainer.scenario_generator import generate_scenario, write_scenario
    scenario, problems = generate_scenario("t_junction", 4)
    path = write_scenario("t_junction", 4, tmp_path)
    back, back_problems = CommonRoadFileReader(str(path)).open()
    assert str(back.scenario_id) == path.stem == str(scenario.scenario_id)
    assert back.dt == scenario.dt
    for a in scenario.lanelet_network.lanelets:
        b = back.lanelet_network.find_lanelet_by_id(a.lanelet_id)
        assert np.allclose(a.left_vertices, b.left_vertices, atol=1e-4)
        assert np.allclose(a.right_vertices, b.right_vertices, atol=1e-4)
        assert a.successor == b.successor and a.lanelet_type == b.lanelet_type
    assert sorted(o.obstacle_id for o in scenario.obstacles) == sorted(o.obstacle_id for o in back.obstacles)
    for a in scenario.dynamic_obstacles:
        b = back.obstacle_by_id(a.obstacle_id)
        assert a.obstacle_type == b.obstacle_type
        pa = np.array([s.position for s in a.prediction.trajectory.state_list])
        pb = np.array([s.position for s in b.prediction.trajectory.state_list])
        assert np.allclose(pa, pb, atol=1e-4)
    pa, pb = (list(p.planning_problem_dict.values())[0] for p in (problems, back_problems))
    assert np.allclose(pa.initial_state.position, pb.initial_state.position, atol=1e-4)
    assert pa.goal.state_list[0].time_step.end == pb.goal.state_list[0].time_step.end
    # and the written file loads through the adapter like any other
    w = load_scenario(path, "pedestrian")
    assert w.has_position_goal and w.route_source == "route-planner"
    assert w.route_lanelet_ids[:3] == (100, 101, 102)


def test_loading_is_cached_and_profile_specific(scenarios_dir):
    path = scenarios_dir / "ZAM_Tjunction-1_1_T-1.xml"
    a = load_scenario(path, "vehicle")
    assert load_scenario(path, "vehicle") is a
    p = load_scenario(path, "pedestrian")
    assert p is not a and p.profile == "pedestrian"
    # the pedestrian's path only needs what a walker reaches (v_max 1.8 m/s): much shorter
    assert p.reference_path.length_m < a.reference_path.length_m
    assert p.v_desired_mps <= 1.8


def test_unroutable_goal_falls_back_to_successors(tmp_path):
    """A goal on a lanelet the ego cannot reach (the road beside a crosswalk): the route planner finds no
    route, the adapter follows the ego lanelet's successors instead and says so."""
    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
    from commonroad.common.util import Interval
    from commonroad.geometry.shape import Rectangle
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
    from commonroad.scenario.scenario import Location, Tag
    from commonroad.scenario.state import CustomState

    from mhhtof.trainer.scenario_generator import generate_scenario
    scenario, problems = generate_scenario("crosswalk", 0)
    problem = list(problems.planning_problem_dict.values())[0]
    road = scenario.lanelet_network.find_lanelet_by_id(110)  # the eastbound lane, not reachable on foot
    goal = GoalRegion([CustomState(position=Rectangle(3.0, 3.0, road.center_vertices[-2].copy(), 0.0),
                                   time_step=Interval(0, 100))])
    path = tmp_path / "ZAM_Unroutable-1_1_T-1.xml"
    CommonRoadFileWriter(scenario, PlanningProblemSet([PlanningProblem(1, problem.initial_state, goal)]),
                         author="t", affiliation="t", source="t", tags={Tag.URBAN},
                         location=Location()).write_to_file(str(path), OverwriteExistingFile.ALWAYS)
    w = load_scenario(path, "pedestrian")
    assert w.route_source == "successor-fallback"
    assert w.route_lanelet_ids == (100, 101, 102)
    s, d = w.reference_path.project(w.initial_state.x_m, w.initial_state.y_m)
    lo, hi = w.corridor.bounds_at(s)
    assert hi < d < lo


def _arc_corner(radius_m: float, ds_m: float = 0.5):
    """A uniformly sampled path: 30 m straight east, a 90 deg left arc of ``radius_m``, 30 m straight north.
    Returns (x, y, theta, kappa) (n,)."""
    pts = [np.column_stack((np.arange(-30.0, 0.0, ds_m), np.zeros(int(30 / ds_m))))]
    phi = np.arange(0.0, math.pi / 2, ds_m / radius_m)
    pts.append(np.column_stack((radius_m * np.sin(phi), radius_m * (1 - np.cos(phi)))))
    pts.append(np.column_stack((np.full(int(30 / ds_m), radius_m), radius_m + np.arange(0.0, 30.0, ds_m))))
    from mhhtof.runtime.world_model import ReferencePath
    ref = ReferencePath.from_points(np.vstack(pts), ds_m=ds_m, smoothing_m=0.0)
    return ref


def test_sharp_corner_is_smoothed_within_the_corridor():
    from mhhtof.runtime.profiles import get_profile
    from mhhtof.trainer import route_geometry as rg
    from mhhtof.trainer.path_shaping import KAPPA_BOUND_FRACTION, limit_path_curvature
    ref = _arc_corner(3.0)  # kappa 0.33 1/m in the bend
    assert np.max(np.abs(ref.kappa)) > 0.3
    # lane edges 3.5 m either side of the centre line, as boundary segments the corridor rays hit
    half = 3.5
    edges = [np.column_stack((ref.x - side * half * np.sin(ref.theta), ref.y + side * half * np.cos(ref.theta)))
             for side in (1.0, -1.0)]
    segs = np.vstack([np.column_stack((e[:-1], e[1:])) for e in edges])

    def offsets(path):
        return rg.corridor_offsets(path.x, path.y, path.theta, segs, 15.0, 1.61)[:2]

    prof = get_profile("vehicle")
    new, points, before = limit_path_curvature(ref, np.column_stack((ref.x, ref.y)), offsets, prof, 0.5)
    assert before == pytest.approx(np.max(np.abs(ref.kappa)))
    assert np.max(np.abs(new.kappa)) <= KAPPA_BOUND_FRACTION * prof.kappa_max_per_m * 1.02
    # the new path stays inside the lanes with the ego's half width to spare
    d_left, d_right = offsets(new)
    assert np.all(d_left >= prof.half_width_m) and np.all(d_right <= -prof.half_width_m)
    # away from the bend it keeps to the centre line
    for x, y in ((-25.0, 0.0), (3.0, 28.0)):
        assert abs(new.project(x, y)[1]) < 1e-3
    # a bend within the bound is not touched; a lane with no room leaves the sharp bend as it was
    gentle = _arc_corner(8.0)
    assert limit_path_curvature(gentle, np.column_stack((gentle.x, gentle.y)), offsets, prof, 0.5)[2] is None
    room = np.zeros(ref.s.size)
    assert np.abs(rg.limit_curvature(ref.x, ref.y, ref.theta, ref.kappa, room, room, 0.18, ref.ds_m)).max() < 1e-6


def test_real_reference_paths_respect_the_curvature_bound_where_lanes_allow(real_worlds):
    from mhhtof.trainer.scenario_adapter import KAPPA_BOUND_FRACTION
    bound = KAPPA_BOUND_FRACTION * 0.2  # vehicle kappa_max
    moved = {}
    for name, w in real_worlds.items():
        if isinstance(w, ScenarioError):
            continue
        k = float(np.max(np.abs(w.reference_path.kappa)))
        raw = w.centre_line_kappa_max_per_m
        if w.goal_pose_fitted:  # bent towards the goal pose (test_goal_pose_is_reachable_along_the_path)
            assert k <= max(raw, bound), name
        elif raw <= bound:
            assert k == pytest.approx(raw), name  # untouched
        else:
            moved[name] = (raw, k)
            assert k < raw - 0.01, name
            if name not in NARROW_BENDS:
                assert k <= bound * 1.04, name
            # the corridor is measured from the new path: the ego's start and the path lie inside it
            c = w.corridor
            assert np.all(c.d_left_m > 0) and np.all(c.d_right_m < 0), name
    assert set(moved) >= {"USA_Peach-2_1_T-1", "BEL_Leuven-19_1_T-1", "ESP_Vigo-63_4_T-1"}
    # the sharp first bend of USA_Peach-2_1 (0.28 1/m on the centre line) is within the bound now
    peach = real_worlds["USA_Peach-2_1_T-1"].reference_path
    assert np.max(np.abs(peach.kappa[peach.s < 40.0])) <= bound * 1.04


def test_goal_pose_is_reachable_along_the_path(real_worlds):
    """Where a goal fixes position and heading, the path crosses the region with an accepted heading, unless
    the vehicle cannot turn that sharply."""
    fitted, unreachable = set(), set()
    for name, w in real_worlds.items():
        if isinstance(w, ScenarioError):
            continue
        if w.goal_pose_fitted:
            fitted.add(name)
        for gs in w.planning_problem.goal.state_list:
            if getattr(gs, "position", None) is None or getattr(gs, "orientation", None) is None:
                continue
            lo, hi = float(gs.orientation.start), float(gs.orientation.end)
            if hi - lo >= 2 * math.pi - 1e-6:
                continue
            r = w.reference_path
            dth = np.abs((r.theta - 0.5 * (lo + hi) + math.pi) % (2 * math.pi) - math.pi) <= 0.5 * (hi - lo)
            inside = np.array([gs.position.contains_point(np.array([x, y])) for x, y in zip(r.x, r.y)])
            if np.any(dth & inside):
                continue
            # ... unless no vehicle path gets there: the turn to the accepted heading over the distance to the
            # region is sharper than kappa_max (USA_Lanker-1_4: 0.84 rad within 2.7 m, 0.31 1/m)
            e = w.initial_state
            centre = np.asarray(gs.position.center)
            turn = abs((lo - e.theta_rad + math.pi) % (2 * math.pi) - math.pi)
            turn = min(turn, abs((hi - e.theta_rad + math.pi) % (2 * math.pi) - math.pi))
            assert name in OPEN_GOAL_POSES or turn / np.hypot(*(centre - (e.x_m, e.y_m))) > 0.2, name
            unreachable.add(name)
    # USA_Lanker-1_8: the centre line heads 1.75-1.85 rad through a goal asking 1.915-2.089 rad
    assert fitted == {"USA_Lanker-1_8_T-1"} and unreachable == {"USA_Lanker-1_4_T-1", *OPEN_GOAL_POSES}
    w = real_worlds["USA_Lanker-1_8_T-1"]
    s, d = w.reference_path.project(w.initial_state.x_m, w.initial_state.y_m)
    assert abs(d) < 0.1  # the bent path starts at the ego (which starts 0.72 m left of the centre line)
    assert np.max(np.abs(w.reference_path.kappa)) <= 0.9 * 0.2


def test_oncoming_lane_joins_the_corridor_only_where_a_pedestrian_blocks_a_two_lane_road(scenarios_dir):
    osc = scenarios_dir / "OSC_PedestrianCollision-1_1_T-1.xml"
    narrow = load_scenario(osc, "vehicle", corridor_include_oncoming=False)
    wide = load_scenario(osc, "vehicle")
    assert np.array_equal(narrow.reference_path.x, wide.reference_path.x)
    # the oncoming lane (lanelet 1, 3.5 m) is added on the left; the right edge stays
    assert narrow.corridor.d_left_m.max() < 2.0 and wide.corridor.d_left_m.max() > 5.0
    assert np.allclose(narrow.corridor.d_right_m, wide.corridor.d_right_m)
    # where the pedestrian stands (s ~ 62 m) the corridor spans both lanes
    s_ped = wide.reference_path.project(*wide.obstacle_states[0, -1, :2])[0]
    assert wide.corridor.bounds_at(s_ped)[0] > 5.0
    with pytest.raises(ValueError, match="corridor_include_oncoming"):
        load_scenario(osc, "vehicle", corridor_include_oncoming="yes")


def test_stopped_cars_do_not_open_the_oncoming_lane(real_worlds, scenarios_dir):
    # DEU_Arnstadt-46_1: a car stops ahead of the ego in its lane (a queue, not a blockage)
    path = scenarios_dir / "DEU_Arnstadt-46_1_T-1.xml"
    narrow = load_scenario(path, "vehicle", corridor_include_oncoming=False)
    assert np.array_equal(real_worlds["DEU_Arnstadt-46_1_T-1"].corridor.d_left_m, narrow.corridor.d_left_m)
