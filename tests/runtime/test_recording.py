"""Recording (runtime side, numpy only): save/load round trip, refusal of bad files, track sampling."""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest

from mhhtof.runtime.recording import (FORMAT_VERSION, Recording, demo_recording, demo_recording_path,
                                      point_in_polygon, sample_tracks)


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
    s = np.linspace(0.0, 30.0, 61)
    return Recording(
        name="synthetic", profile="pedestrian", dt_s=0.1,
        reference_points=np.column_stack((np.linspace(0, 30, 7), np.zeros(7))), reference_ds_m=0.5,
        corridor_s_m=s, corridor_d_left_m=np.full(61, 1.5), corridor_d_right_m=np.full(61, -1.5),
        obstacle_ids=np.arange(k + 1, dtype=np.int64), obstacle_states=states, obstacle_valid=valid,
        obstacle_static=np.array([False] * k + [True]), obstacle_length_m=np.full(k + 1, 0.6),
        obstacle_width_m=np.full(k + 1, 0.6), obstacle_types=np.array([6] * k + [7], dtype=np.int64),
        initial_state=np.array([1.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
        goal_time_steps=np.array([[0, 300]], dtype=np.int64),
        goal_velocity_mps=np.full((1, 2), math.nan), goal_orientation_rad=np.full((1, 2), math.nan),
        goal_polygon_vertices=np.array([[27.0, -1.5], [29.0, -1.5], [29.0, 1.5], [27.0, 1.5]]),
        goal_polygon_offsets=np.array([0, 4], dtype=np.int64), goal_polygon_state=np.array([0], dtype=np.int64),
        goal_circles=np.zeros((0, 4)), has_position_goal=True, goal_center_xy=np.array([28.0, 0.0]),
        goal_s_m=28.0, v_desired_mps=1.2, dropped_ids=np.array([9], dtype=np.int64),
        dropped_reasons=np.array(["the ego recorded as an obstacle"]),
    )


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
    # the rebuilt world is the same as the original's
    ref = back.reference_path()
    assert ref.length_m == pytest.approx(30.0)
    corridor = back.corridor(ref)
    assert np.allclose(corridor.d_left_m, 1.5) and np.allclose(corridor.d_right_m, -1.5)
    obs = back.obstacles_at(0, 31, 0.1)
    assert len(obs) == 3 and obs.n_steps == 31
    assert back.ego_state().x_m == 1.0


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
    data = {name: getattr(rec, name) for name in ("reference_points", "corridor_s_m")}
    path = tmp_path / "partial.npz"
    with open(path, "wb") as fh:
        np.savez(fh, format_version=np.asarray(FORMAT_VERSION), **data)
    with pytest.raises(ValueError, match="corridor_d_left_m|is missing"):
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
        np.savez(fh, **{**data, "corridor_d_left_m": -data["corridor_d_left_m"]})
    with pytest.raises(ValueError, match="corridor_d_left_m"):
        Recording.load(bad)
    with open(bad, "wb") as fh:
        np.savez(fh, **{**data, "obstacle_valid": data["obstacle_valid"][:, :-1]})
    with pytest.raises(ValueError, match="obstacle_valid"):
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
    obs = rec.obstacles_at(0, 31, 0.1)
    assert len(obs) == rec.obstacle_ids.size
    assert rec.has_position_goal and not rec.goal_reached(ego.x_m, ego.y_m, ego.theta_rad, ego.v_mps, 0)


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
    from mhhtof.runtime.planner import Planner, PlanStatus
    from mhhtof.runtime.world_model import EgoState
    rec = demo_recording()
    ref, corridor, ego = rec.to_world()
    cfg = PlannerConfig.for_profile(rec.profile)
    planner = Planner(cfg, ref, corridor)
    result = planner.new_result()
    weights = np.array(cfg.lambda_default, dtype=np.float64)
    for k in range(10):
        status = planner.plan(ego, rec.obstacles_at(k, cfg.n_steps, cfg.dt_s), weights, result,
                              t_s=k * cfg.dt_s, v_desired_mps=rec.v_desired_mps)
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
    with pytest.raises(ValueError, match="goal_polygon_vertices"):
        Recording.load(path)
