"""Obstacle tracks (trainer/obstacle_tracks.py): gaps in a trajectory's time steps interpolated or, past an
implausible gap, extrapolated at constant velocity; set-based predictions as one track of occupancy centres; the
collision checker sees the same obstacles; bad obstacle data dropped with a reason. Crafted scenarios, then the
real Pedestrian Simulator and set-based files when they are present."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crafted_scenarios import (add_pedestrian_track, add_set_based_pedestrian, planning_problem, straight_scenario,
                               write_scenario)
from mhhtof.runtime.profiles import VEHICLE
from mhhtof.runtime.world_model import EgoState
from mhhtof.trainer.obstacle_tracks import obstacle_tracks
from mhhtof.trainer.scenario_adapter import load_scenario
from mhhtof.trainer.termination import EpisodeChecker

FAR_EGO = EgoState(-500.0, -500.0, 0.0, 0.0)  # matches no obstacle


def _checker(world) -> EpisodeChecker:
    return EpisodeChecker(world.scenario, VEHICLE, world.goal_reached, world.goal_time_steps,
                          exclude_obstacle_ids=[i for i, _ in world.dropped_obstacles], check_road_boundary=False)


def test_plausible_gap_is_interpolated(tmp_path):
    """Walking 1.5 m/s along +y at x = 60, states at steps 0-3 and 10-12: the gap implies the same 1.5 m/s."""
    scenario = straight_scenario("ZAM_GapWalk-1_1_T-1")
    steps = [0, 1, 2, 3, 10, 11, 12]
    positions = [[60.0, -3.0 + 0.15 * k] for k in steps]
    add_pedestrian_track(scenario, steps, positions, v_mps=1.5, orientation_rad=math.pi / 2)
    world = load_scenario(write_scenario(tmp_path / "gap_walk.xml", scenario, planning_problem(150.0, (0, 40))),
                          "vehicle")
    row = world.obstacle_ids.index(400)
    assert world.obstacle_valid[row, :13].all() and not world.obstacle_valid[row, 13:].any()
    np.testing.assert_allclose(world.obstacle_states[row, :13, 1], -3.0 + 0.15 * np.arange(13), atol=1e-6)
    np.testing.assert_allclose(world.obstacle_states[row, :13, 3], 1.5)
    (oid, note), = world.track_repairs
    assert oid == 400 and "steps 4-9 interpolated" in note and "1.5 m/s" in note
    # the collision checker follows the repaired trajectory: the walker is at y = -2.1 + 0.15 k ...
    checker = _checker(world)
    assert checker.collides_with_obstacle(checker.footprint(60.0, -3.0 + 0.15 * 6, 0.0), 6)
    # ... not where commonroad's consecutive reading puts the step-10 state (at step 4) ...
    assert not checker.collides_with_obstacle(checker.footprint(60.0, -3.0 + 0.15 * 10 + 2.5, 0.0), 4)
    # ... and is absent after its last state
    assert not checker.collides_with_obstacle(checker.footprint(60.0, -3.0 + 0.15 * 12, 0.0), 13)


def test_implausible_gap_is_extrapolated_to_the_goal_end(tmp_path):
    """The Pedestrian Simulator pattern: steps 0, 1 and a 'destination' at step 20, 110 m away."""
    scenario = straight_scenario("ZAM_GapJump-1_1_T-1")
    add_pedestrian_track(scenario, [0, 1, 20], [[60.0, 5.0], [60.0, 4.88], [-30.0, -60.0]], v_mps=1.2,
                         orientation_rad=-math.pi / 2)
    world = load_scenario(write_scenario(tmp_path / "gap_jump.xml", scenario, planning_problem(150.0, (0, 60))),
                          "vehicle")
    assert world.n_total_steps == 61  # the arrays now reach the goal's last step
    row = world.obstacle_ids.index(400)
    assert world.obstacle_valid[row].all()
    k = np.arange(61)
    # (the XML keeps 4 decimals of the heading: -1.5708)
    np.testing.assert_allclose(world.obstacle_states[row, :, 0], 60.0, atol=1e-3)
    np.testing.assert_allclose(world.obstacle_states[row, 1:, 1], 4.88 - 0.12 * (k[1:] - 1), atol=1e-6)
    np.testing.assert_allclose(world.obstacle_states[row, 1:, 2:], [[-math.pi / 2, 1.2]] * 60, atol=1e-4)
    steps_moved = np.hypot(*np.diff(world.obstacle_states[row, :, :2], axis=0).T)
    assert steps_moved.max() < 0.13  # no jump anywhere
    (oid, note), = world.track_repairs
    assert oid == 400 and "from step 20 on are unusable" in note and "constant velocity from step 1" in note
    assert "to step 60" in note
    checker = _checker(world)
    # walking down through the lane: at step 41 it is at y = 0.08, in the ego's way
    assert checker.collides_with_obstacle(checker.footprint(60.0, 4.88 - 0.12 * 40, 0.0), 41)
    # commonroad-drivability-checker alone would have put the destination at step 2
    assert not checker.collides_with_obstacle(checker.footprint(-30.0, -60.0, 0.0), 2)
    # the planner's predictions agree: valid and at the extrapolated place 3 s ahead of step 20
    states, valid = world.obstacle_arrays(20, 31, 0.1)
    assert valid[row].all() and states[row, 30, 1] == pytest.approx(4.88 - 0.12 * 49)


def test_gap_without_a_measured_speed_uses_the_type_bound():
    """A lone initial state and a later one 3 m away 1 s later: no speed on either side, 3 m/s is within the
    pedestrian's 7 m/s bound, so the gap is interpolated; 10 m in 1 s is not."""
    for distance, interpolated in ((3.0, True), (10.0, False)):
        scenario = straight_scenario()
        add_pedestrian_track(scenario, [0, 10], [[60.0, 5.0], [60.0 + distance, 5.0]], v_mps=None)
        tracks = obstacle_tracks(scenario, FAR_EGO, 30)
        (oid, note), = tracks.repairs
        assert ("interpolated" in note) is interpolated, note
        assert "no speed measured" in note and "limit 7.0 m/s" in note
        if interpolated:
            np.testing.assert_allclose(tracks.states[0, :11, 0], 60.0 + distance * np.arange(11) / 10)
            assert not tracks.valid[0, 11:].any()
        else:  # unknown speed: it stands where it was last seen
            assert tracks.valid[0].all() and np.allclose(tracks.states[0, :, :2], [60.0, 5.0])


def test_set_based_prediction_is_one_track_of_occupancy_centres(tmp_path):
    scenario = straight_scenario("ZAM_SetBased-1_1_T-1")
    add_set_based_pedestrian(scenario, 80.0, -4.0, 1.0, 20)  # circles r = 0.35 + 0.02 k about (80, -4 + 0.1 k)
    world = load_scenario(write_scenario(tmp_path / "set_based.xml", scenario, planning_problem(150.0, (0, 40))),
                          "vehicle")
    row = world.obstacle_ids.index(500)
    assert world.obstacle_valid[row, :21].all() and not world.obstacle_valid[row, 21:].any()
    np.testing.assert_allclose(world.obstacle_states[row, :21, :2],
                               np.column_stack((np.full(21, 80.0), -4.0 + 0.1 * np.arange(21))), atol=2e-4)
    np.testing.assert_allclose(world.obstacle_states[row, :21, 2], math.pi / 2, atol=1e-4)
    np.testing.assert_allclose(world.obstacle_states[row, :21, 3], 1.0, atol=2e-3)
    # the footprint is the largest occupancy (r = 0.75 m at step 20), slightly overestimated (a circumscribed 64-gon)
    assert 1.5 <= world.obstacle_length_m[row] < 1.51 and 1.5 <= world.obstacle_width_m[row] < 1.51
    (oid, note), = world.track_repairs
    assert oid == 500 and "set-based prediction (20 occupancies" in note
    # commonroad-drivability-checker reads the occupancies itself: the circle of step k at step k only
    checker = _checker(world)
    for k in (0, 5, 20):
        assert checker.collides_with_obstacle(checker.footprint(80.0, -4.0 + 0.1 * k, 0.0), k)
    assert not checker.collides_with_obstacle(checker.footprint(80.0, -4.0 + 0.1 * 20, 0.0), 0)
    assert not checker.collides_with_obstacle(checker.footprint(80.0, -4.0 + 0.1 * 20, 0.0), 21)


def test_unreadable_obstacle_data_is_dropped_with_a_reason_and_repeated_steps_are_resolved():
    from commonroad.geometry.shape import Rectangle
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.state import CustomState, InitialState
    from commonroad.scenario.trajectory import Trajectory

    scenario = straight_scenario()
    init = InitialState(time_step=0, position=np.array([50.0, 0.0]), orientation=0.0, velocity=1.0,
                        acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    no_position = [CustomState(time_step=1, position=np.array([50.1, 0.0])),
                   CustomState(time_step=2, position=np.array([np.nan, 0.0]))]
    twice = [CustomState(time_step=1, position=np.array([50.1, 0.0])),
             CustomState(time_step=1, position=np.array([50.2, 0.0]))]
    for oid, states in ((401, no_position), (402, twice)):
        scenario.add_objects(DynamicObstacle(oid, ObstacleType.PEDESTRIAN, Rectangle(0.5, 1.0), init,
                                             TrajectoryPrediction(Trajectory(1, states), Rectangle(0.5, 1.0))))
    tracks = obstacle_tracks(scenario, FAR_EGO, 30)
    reasons = dict(tracks.dropped)
    assert tracks.ids == [402] and set(reasons) == {401}
    assert "time step 2 has no finite (x, y) position" in reasons[401]
    # a step listed twice: the last state listed for it is kept, and said so
    assert tracks.states[0, 1, 0] == pytest.approx(50.2) and not tracks.valid[0, 2:].any()
    assert "time step(s) 1 listed more than once" in dict(tracks.repairs)[402]


def test_real_pedestrian_simulator_file(scenarios_dir):
    """ZAM_Tjunction-1_100_P-77685: 100 pedestrians with states at steps 0, 1 and 20 only."""
    world = load_scenario(scenarios_dir / "ZAM_Tjunction-1_100_P-77685.xml", "vehicle")
    goal_end = world.goal_time_steps[1]
    repaired = dict(world.track_repairs)
    assert len(repaired) == 100 == len(world.obstacle_ids)
    extrapolated = [i for i, note in repaired.items() if "constant velocity" in note]
    assert len(extrapolated) >= 95 and all("interpolated" in repaired[i] for i in set(repaired) - set(extrapolated))
    assert world.n_total_steps == goal_end + 1
    for row, oid in enumerate(world.obstacle_ids):
        valid = world.obstacle_valid[row]
        moved = np.hypot(*np.diff(world.obstacle_states[row, valid, :2], axis=0).T)
        assert moved.max() <= 4.2 * world.dt_s + 1e-9, oid  # no step faster than the plausibility limit
        if oid in extrapolated:
            assert valid.all(), oid  # walks on until the goal's last step
    # the collision checker's objects follow the repaired trajectories: one state per step, no jump
    for oid in extrapolated[:5]:
        traj = world.scenario.obstacle_by_id(oid).prediction.trajectory
        assert [s.time_step for s in traj.state_list] == list(range(1, goal_end + 1))


def test_real_set_based_file(scenarios_dir):
    """ZAM_Urban-4_1_S-1: its pedestrian is a set-based prediction of 20 occupancies (dt 0.25 s)."""
    world = load_scenario(scenarios_dir / "ZAM_Urban-4_1_S-1.xml", "vehicle")
    assert world.dt_s == 0.25 and world.obstacle_ids == [666]
    assert world.obstacle_valid[0, :21].all() and world.n_total_steps == 21
    obstacle = world.scenario.obstacle_by_id(666)
    checker = _checker(world)
    for occ in obstacle.prediction.occupancy_set:
        k = occ.time_step
        centre = np.array(occ.shape.shapely_object.centroid.coords[0])
        np.testing.assert_allclose(world.obstacle_states[0, k, :2], centre, atol=1e-9)
        # the box about the centre holds the whole occupancy
        c, s = math.cos(world.obstacle_states[0, k, 2]), math.sin(world.obstacle_states[0, k, 2])
        rel = np.asarray(occ.shape.vertices) - centre
        assert np.all(np.abs(rel @ [c, s]) <= 0.5 * world.obstacle_length_m[0] + 1e-9)
        assert np.all(np.abs(rel @ [-s, c]) <= 0.5 * world.obstacle_width_m[0] + 1e-9)
        assert checker.collides_with_obstacle(checker.footprint(*centre, 0.0), k)
    assert 1.4 < world.obstacle_states[0, 5, 3] < 1.6  # it walks 1.5 m/s at first
    assert not checker.collides_with_obstacle(checker.footprint(*world.obstacle_states[0, 10, :2], 0.0), 21)


@pytest.mark.parametrize("name", ["ZAM_Tjunction-1_119_T-1", "ZAM_Tjunction-1_315_P--4312", "DEU_Ffb-1_44_P--4415",
                                  "DEU_AAH1-2_7900_T-1049", "DEU_AachenFrankenburg-1_2120_T-39",
                                  "ZAM_Urban-4_1_S-1", "C-DEU_B471-1_3_T-1"])
def test_track_predictor_is_obstacle_set_on_real_scenarios(scenarios_dir, name):
    """Every whole step of the episode and beyond the data: the environment's predictions (TrackPredictor's
    windows, or obstacle_set itself where the time grids differ) equal ObstacleTracks.obstacle_set bit for bit."""
    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.runtime.scenario_tracks import TrackPredictor
    from mhhtof.trainer.env_config import EnvConfig
    from mhhtof.trainer.planning_context import context_from_world

    cfg = PlannerConfig.for_profile("vehicle")
    world = load_scenario(scenarios_dir / f"{name}.xml", "vehicle", cfg)
    tracks = context_from_world(world, EnvConfig(), cfg.profile).tracks
    sigmas = dict(sigma0_m=cfg.sigma0_m, sigma_rate_lon_mps=cfg.sigma_rate_lon_mps,
                  sigma_rate_lat_mps=cfg.sigma_rate_lat_mps)
    predictor = TrackPredictor(tracks, cfg.n_steps, cfg.dt_s, **sigmas)
    last = min(max(tracks.n_track_steps, world.goal_time_steps[1]) + 40, 400)
    for step in range(last):
        got = predictor.obstacle_set(step)
        want = tracks.obstacle_set(step, cfg.n_steps, cfg.dt_s, **sigmas)
        for field in ("states", "cov", "geom", "valid", "types"):
            assert getattr(got, field).tobytes() == getattr(want, field).tobytes(), (step, field)
            assert getattr(got, field).dtype == getattr(want, field).dtype
        assert got.dt_s == want.dt_s
    assert (predictor._padded is not None) == (world.dt_s == cfg.dt_s)
