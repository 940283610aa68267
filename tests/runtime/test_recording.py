"""Recording (runtime side, numpy only): save/load round trip, refusal of bad files, track sampling."""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest

from mhhtof.runtime.goal_region import GoalRegion, point_in_polygon
from mhhtof.runtime.planning_context import CorridorShaping, PlanningContext
from mhhtof.runtime.profiles import get_profile
from mhhtof.runtime.recording import FORMAT_VERSION, Recording, demo_recording, demo_recording_path
from mhhtof.runtime.scenario_tracks import ObstacleTracks, sample_tracks
from mhhtof.runtime.world_model import Corridor, EgoState, ReferencePath


def _synthetic(k: int = 2, t: int = 12) -> Recording:
    """A straight 30 m path along +x, obstacles moving along +x at 1 m/s, one static, a rectangle goal."""
    rng = np.random.default_rng(3)
    states = np.zeros((k + 1, t, 4))
    valid = np.zeros((k + 1, t), dtype=bool)
    for j in range(k):
        states[j, :, 0] = 5.0 + j + 0.1 * np.arange(t)
        states[j, :, 1] = rng.uniform(-1, 1)
        states[j, :, 3] = 1.0
        valid[j, j:] = True  # obstacle j appears at step j
    states[k, :, :2] = (12.0, 1.0)
    valid[k] = True
    points = np.column_stack((np.linspace(0, 30, 7), np.zeros(7)))
    ref = ReferencePath.from_points(points, ds_m=0.5)
    goal = GoalRegion(time_steps=np.array([[0, 300]], dtype=np.int64), velocity_mps=np.full((1, 2), math.nan),
                      orientation_rad=np.full((1, 2), math.nan),
                      polygon_vertices=np.array([[27.0, -1.5], [29.0, -1.5], [29.0, 1.5], [27.0, 1.5]]),
                      polygon_offsets=np.array([0, 4], dtype=np.int64), polygon_state=np.array([0], dtype=np.int64),
                      circles=np.zeros((0, 4)), center_xy=np.array([28.0, 0.0]))
    tracks = ObstacleTracks(states=states, valid=valid, static=np.array([False] * k + [True]),
                            length_m=np.full(k + 1, 0.6), width_m=np.full(k + 1, 0.6),
                            types=np.array([6] * k + [7], dtype=np.int64), dt_s=0.1)
    context = PlanningContext.build(
        name="synthetic", profile=get_profile("pedestrian"), dt_s=0.1, reference_path=ref,
        lane_corridor=Corridor.constant(ref, 1.5, -1.5), goal=goal, goal_s_m=28.0, v_desired_mps=1.2,
        tracks=tracks, initial_state=EgoState(1.0, 0.0, 0.0, 1.0), shaping=CorridorShaping())
    return Recording.from_context(context, reference_points=points, reference_ds_m=0.5,
                                  obstacle_ids=np.arange(k + 1, dtype=np.int64),
                                  dropped_ids=np.array([9], dtype=np.int64),
                                  dropped_reasons=np.array(["the ego recorded as an obstacle"]))


def _bytes(a) -> bytes:
    return np.ascontiguousarray(a).tobytes()


def test_save_load_round_trip(tmp_path):
    rec = _synthetic()
    path = rec.save(tmp_path / "rec.npz")
    back = Recording.load(path)
    for name in rec.__dataclass_fields__:
        a, b = getattr(rec, name), getattr(back, name)
        if isinstance(a, np.ndarray):
            assert a.dtype.kind == b.dtype.kind and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name
        else:
            assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), name
    # the reloaded context is the original's, bit for bit
    a, b = rec.context(), back.context()
    for name in ("s", "x", "y", "theta", "kappa", "dkappa"):
        assert _bytes(getattr(a.reference_path, name)) == _bytes(getattr(b.reference_path, name)), name
    assert b.reference_path.ds_m == a.reference_path.ds_m and b.reference_path.length_m == pytest.approx(30.0)
    for name in ("lane_corridor", "planner_corridor"):
        assert _bytes(getattr(a, name).kernel_array()) == _bytes(getattr(b, name).kernel_array()), name
    assert np.allclose(b.lane_corridor.d_left_m, 1.5) and np.allclose(b.lane_corridor.d_right_m, -1.5)
    assert b.goal_span == a.goal_span and b.goal_window == a.goal_window and b.goal_s_m == 28.0
    assert b.shaping == a.shaping and b.initial_state == a.initial_state and b.v_desired_mps == 1.2
    assert _bytes(b.speed_limit_mps) == _bytes(a.speed_limit_mps)
    ref, corridor, ego = back.to_world()
    assert corridor is b.planner_corridor and ego.x_m == 1.0
    assert back.corridor() is b.lane_corridor and back.lane_corridor() is b.lane_corridor
    # the planner corridor is the lane's less the 0.1 m margin (the straight lane leaves room for it)
    assert np.allclose(corridor.d_left_m[ref.s < 20.0], 1.4)
    obs = back.obstacles_at(0, 31, 0.1)
    assert len(obs) == 3 and obs.n_steps == 31


def test_obstacles_follow_the_planners_dt_and_past_the_data_only_static_ones_remain():
    rec = _synthetic()  # tracks of 12 steps of 0.1 s; obstacle 2 static
    obs = rec.obstacles_at(4, 16, 0.2)  # a planner at 0.2 s: was handed dt_s 0.1 (its check refused the set)
    assert obs.dt_s == pytest.approx(0.2) and obs.n_steps == 16
    states, valid = rec.obstacle_arrays(20, 31, 0.1)  # step 20: past the last step (11)
    assert not valid[:2].any() and valid[2].all() and np.isfinite(states).all()
    assert np.allclose(states[2, :, :2], (12.0, 1.0))
    assert rec.last_obstacle_step == 11


def test_save_keeps_the_given_file_name(tmp_path):
    path = _synthetic().save(tmp_path / "demo.rec")
    assert path.exists() and not (tmp_path / "demo.rec.npz").exists()


def test_no_pickle_in_the_file(tmp_path):
    path = _synthetic().save(tmp_path / "rec.npz")
    with np.load(path, allow_pickle=False) as archive:
        for name in archive.files:
            assert archive[name].dtype.kind != "O", name


@pytest.mark.parametrize("content", [b"", b"not a zip at all", b"PK\x03\x04garbage"])
def test_garbage_file_is_a_value_error(tmp_path, content):
    path = tmp_path / "bad.npz"
    path.write_bytes(content)
    with pytest.raises(ValueError, match="not a recording|unreadable|format"):
        Recording.load(path)


def test_missing_field_is_named(tmp_path):
    rec = _synthetic()
    data = {name: getattr(rec, name) for name in ("reference_points", "path_s_m")}
    path = tmp_path / "partial.npz"
    with open(path, "wb") as fh:
        np.savez(fh, format_version=np.asarray(FORMAT_VERSION), **data)
    with pytest.raises(ValueError, match="is missing"):
        Recording.load(path)


def test_wrong_version_and_object_arrays_are_refused(tmp_path):
    path = _synthetic().save(tmp_path / "rec.npz")
    with np.load(path) as archive:
        data = {name: archive[name] for name in archive.files}
    bumped = tmp_path / "v99.npz"
    with open(bumped, "wb") as fh:
        np.savez(fh, **{**data, "format_version": np.asarray(99)})
    with pytest.raises(ValueError, match="version 99"):
        Recording.load(bumped)
    pickled = tmp_path / "pickled.npz"
    with open(pickled, "wb") as fh:
        np.savez(fh, **{**data, "name": np.array([{"evil": 1}], dtype=object)})
    with pytest.raises(ValueError, match="name"):
        Recording.load(pickled)


def test_inconsistent_arrays_are_refused(tmp_path):
    path = _synthetic().save(tmp_path / "rec.npz")
    with np.load(path) as archive:
        data = {name: archive[name] for name in archive.files}
    bad = tmp_path / "bad.npz"
    with open(bad, "wb") as fh:
        np.savez(fh, **{**data, "lane_d_left_m": -data["lane_d_left_m"]})
    with pytest.raises(ValueError, match="d_left_m"):
        Recording.load(bad)
    with open(bad, "wb") as fh:
        np.savez(fh, **{**data, "planner_d_right_m": data["planner_d_right_m"][:-1]})
    with pytest.raises(ValueError, match="planner_d_right_m"):
        Recording.load(bad)
    with open(bad, "wb") as fh:
        np.savez(fh, **{**data, "obstacle_valid": data["obstacle_valid"][:, :-1]})
    with pytest.raises(ValueError, match="valid"):
        Recording.load(bad)
    with open(bad, "wb") as fh:
        np.savez(fh, **{**data, "goal_window": np.r_[data["goal_window"][:4], np.nan, data["goal_window"][5:]]})
    with pytest.raises(ValueError, match="goal_window"):
        Recording.load(bad)
    assert zipfile.is_zipfile(bad)


def test_sample_tracks_same_dt_is_exact_indexing():
    rec = _synthetic()
    states, valid = sample_tracks(rec.obstacle_states, rec.obstacle_valid, rec.obstacle_static, 0.1, 0.3, 5, 0.1)
    assert np.array_equal(states[:2], rec.obstacle_states[:2, 3:8])
    assert np.array_equal(valid[:2], rec.obstacle_valid[:2, 3:8])
    # past the data: invalid, finite
    states, valid = sample_tracks(rec.obstacle_states, rec.obstacle_valid, rec.obstacle_static, 0.1, 1.0, 5, 0.1)
    assert valid[0, :2].all() and not valid[0, 2:].any()
    assert np.isfinite(states).all()
    # the static obstacle stands everywhere, also past the data
    assert valid[2].all() and np.allclose(states[2, :, :2], (12.0, 1.0))


def test_sample_tracks_interpolates_between_steps():
    # one obstacle moving 1 m per 0.04 s step along x, heading crossing +-pi
    t = 20
    states = np.zeros((1, t, 4))
    states[0, :, 0] = np.arange(t)
    states[0, :, 2] = np.where(np.arange(t) % 2 == 0, math.pi - 0.05, -math.pi + 0.05)
    valid = np.ones((1, t), dtype=bool)
    out, ok = sample_tracks(states, valid, np.zeros(1, dtype=bool), 0.04, 0.0, 8, 0.1)
    # planner step k is at scenario index 2.5 k
    assert np.allclose(out[0, :, 0], 2.5 * np.arange(8))
    assert ok[0, :8].all()
    # interpolation along the short arc through pi, not through 0
    odd = out[0, 1::2, 2]
    assert np.all(np.abs(np.abs(odd) - math.pi) < 1e-9)
    # index 2.5 * 7 = 17.5 <= 19: valid; a start past the end: invalid
    out, ok = sample_tracks(states, valid, np.zeros(1, dtype=bool), 0.04, 0.7, 3, 0.1)
    assert ok[0].tolist() == [True, False, False]  # 17.5, 20, 22.5


def test_sample_tracks_rejects_bad_shapes():
    with pytest.raises(ValueError, match="states"):
        sample_tracks(np.zeros((2, 3)), np.zeros((2, 3), bool), np.zeros(2, bool), 0.1, 0.0, 3, 0.1)
    with pytest.raises(ValueError, match="valid"):
        sample_tracks(np.zeros((2, 3, 4)), np.zeros((2, 4), bool), np.zeros(2, bool), 0.1, 0.0, 3, 0.1)
    with pytest.raises(ValueError, match="dt"):
        sample_tracks(np.zeros((2, 3, 4)), np.zeros((2, 3), bool), np.zeros(2, bool), 0.0, 0.0, 3, 0.1)


def test_version_1_is_refused_with_one_line(tmp_path):
    path = _synthetic().save(tmp_path / "old.npz")
    with np.load(path) as archive:
        data = {name: archive[name] for name in archive.files}
    with open(path, "wb") as fh:
        np.savez(fh, **{**data, "format_version": np.asarray(1)})
    with pytest.raises(ValueError, match="format version 1 .* record it again") as info:
        Recording.load(path)
    assert "\n" not in str(info.value)


def test_goal_reached_checks_region_and_time():
    rec = _synthetic()
    assert rec.goal_reached(28.0, 0.0, 0.0, 1.0, 10)
    assert rec.goal_reached(27.0, 1.5, 0.0, 1.0, 10)  # on the edge counts (commonroad: shapely intersects)
    assert not rec.goal_reached(26.9, 0.0, 0.0, 1.0, 10)
    assert not rec.goal_reached(28.0, 0.0, 0.0, 1.0, 301)


def test_point_in_polygon_concave():
    poly = np.array([[0, 0], [4, 0], [4, 4], [2, 1], [0, 4]], dtype=float)
    assert point_in_polygon(1.0, 0.5, poly)
    assert not point_in_polygon(2.0, 3.0, poly)


def test_demo_recording_loads_and_builds_a_world():
    assert demo_recording_path().is_file()
    rec = demo_recording()
    ref, corridor, ego = rec.to_world()
    s, d = ref.project(ego.x_m, ego.y_m)
    lo, hi = corridor.bounds_at(s)
    assert hi < d < lo
    # the planner corridor is the shaped one, not the lane's: narrower by the margin at the start
    lane_lo, lane_hi = rec.lane_corridor().bounds_at(s)
    assert lo == pytest.approx(lane_lo - rec.corridor_margin_m) and hi == pytest.approx(lane_hi + rec.corridor_margin_m)
    obs = rec.obstacles_at(0, 31, 0.1)
    assert len(obs) == rec.obstacle_ids.size
    assert rec.has_position_goal and not rec.goal_reached(ego.x_m, ego.y_m, ego.theta_rad, ego.v_mps, 0)
    context = rec.context()
    assert context.goal_span is not None and context.goal_window is not None and context.profile == "pedestrian"


def test_recording_module_imports_no_commonroad():
    import subprocess
    import sys
    code = ("import sys, mhhtof.runtime.recording as r; r.demo_recording().obstacles_at(0, 31); "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('commonroad', 'torch', 'gymnasium')]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_planner_runs_on_the_demo_recording():
    """The runtime can plan from a recording alone (no commonroad): a few closed-loop cycles."""
    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.runtime.cycle_inputs import CycleInputs
    from mhhtof.runtime.planner import Planner, PlanStatus
    rec = demo_recording()
    ref, corridor, ego = rec.to_world()
    cfg = PlannerConfig.for_profile(rec.profile)
    cycle = CycleInputs(rec.context(), cfg)
    planner = Planner(cfg, ref, corridor)
    result = planner.new_result()
    weights = np.array(cfg.lambda_default, dtype=np.float64)
    for k in range(10):
        status = planner.plan(weights=weights, result=result, **cycle.planner_inputs(ego, k).plan_kwargs())
        assert status in (PlanStatus.OK, PlanStatus.OK_DEADLINE, PlanStatus.NO_FEASIBLE)
        x, y, th, v, a, w = (float(result.trajectory[1, i]) for i in (1, 2, 3, 4, 5, 7))
        ego = EgoState(x, y, th, v, a, w)
    assert ref.project(ego.x_m, ego.y_m)[0] > ref.project(*rec.initial_state[:2])[0]


def test_load_of_a_single_npy_array_is_a_value_error(tmp_path):
    # np.load returns a plain array for .npy: it used to fail with TypeError (no context manager)
    path = tmp_path / "array.npy"
    np.save(path, np.zeros(3))
    with pytest.raises(ValueError, match="single array"):
        Recording.load(path)


def test_non_finite_goal_region_is_rejected(tmp_path):
    # NaN goal polygon vertices used to load and make the goal unreachable without a word
    with np.load(demo_recording_path(), allow_pickle=False) as archive:
        data = {name: archive[name] for name in archive.files}
    if data["goal_polygon_vertices"].size == 0:
        pytest.skip("the demo recording has no goal polygon")
    data["goal_polygon_vertices"] = np.full_like(data["goal_polygon_vertices"], np.nan)
    path = tmp_path / "nan_goal.npz"
    np.savez(path, **data)
    with pytest.raises(ValueError, match="polygon_vertices"):
        Recording.load(path)
