"""TrackPredictor (runtime/scenario_tracks.py) gives ``ObstacleTracks.obstacle_set`` bit for bit: its windowed
fast path on synthetic tracks with every kind of gap, and the cases it hands to ``obstacle_set`` itself. (Real
scenarios: tests/trainer/test_obstacle_tracks.py.)"""

from __future__ import annotations

import numpy as np
import pytest

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.scenario_tracks import ObstacleTracks, TrackPredictor

CFG = PlannerConfig.for_profile("vehicle")
SIGMAS = dict(sigma0_m=CFG.sigma0_m, sigma_rate_lon_mps=CFG.sigma_rate_lon_mps,
              sigma_rate_lat_mps=CFG.sigma_rate_lat_mps)


def _tracks(dt_s: float = 0.1, n_track: int = 60, seed: int = 0, scale: float = 1.0) -> ObstacleTracks:
    """Five obstacles: always present; appearing late; leaving early; with a gap; static (invalid after step
    0, standing there throughout). Absent steps hold non-zero values, as loaded data may."""
    rng = np.random.default_rng(seed)
    k = 5
    states = rng.normal(0.0, 10.0, (k, n_track, 4)) * scale
    states[:, :, 2] = rng.uniform(-np.pi, np.pi, (k, n_track))
    valid = np.ones((k, n_track), dtype=bool)
    valid[1, :20] = False
    valid[2, 35:] = False
    valid[3, 10:18] = False
    valid[4, 1:] = False
    static = np.array([False, False, False, False, True])
    return ObstacleTracks(states=states, valid=valid, static=static, length_m=rng.uniform(0.5, 5.0, k),
                          width_m=rng.uniform(0.5, 2.0, k), types=np.array([1, 6, 5, 2, 7]), dt_s=dt_s)


def _assert_same(a, b) -> None:
    for name in ("states", "cov", "geom", "valid", "types"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x.flags.c_contiguous and x.flags.writeable, name  # what the planner's kernels were compiled for
        assert x.tobytes() == y.tobytes(), name
    assert a.dt_s == b.dt_s and type(a.dt_s) is type(b.dt_s)


def test_windows_equal_obstacle_set_at_every_whole_step():
    tracks = _tracks()
    predictor = TrackPredictor(tracks, CFG.n_steps, CFG.dt_s, **SIGMAS)
    for step in [*range(0, 100), 7, 7.0, np.int64(12), np.float64(40.0), 0]:  # past the data and repeated
        got = predictor.obstacle_set(step)
        _assert_same(got, tracks.obstacle_set(step, CFG.n_steps, CFG.dt_s, **SIGMAS))
    assert predictor._padded is not None  # the windows were used, not only the fallback


def test_outputs_are_fresh_arrays():
    tracks = _tracks()
    predictor = TrackPredictor(tracks, CFG.n_steps, CFG.dt_s, **SIGMAS)
    predictor.obstacle_set(0)
    first = predictor.obstacle_set(3)
    first.states[:] = 1e6
    first.geom[:] = -1.0
    first.valid[:] = False
    _assert_same(predictor.obstacle_set(3), tracks.obstacle_set(3, CFG.n_steps, CFG.dt_s, **SIGMAS))


@pytest.mark.parametrize("track_dt_s, steps", [(0.04, [0, 1, 5, 33]), (0.2, [0, 3, 19, 25]), (0.1, [2.5, 7.3, 0.5])])
def test_other_time_grids_are_obstacle_set_itself(track_dt_s, steps):
    tracks = _tracks(dt_s=track_dt_s)
    predictor = TrackPredictor(tracks, CFG.n_steps, CFG.dt_s, **SIGMAS)
    for step in steps:
        _assert_same(predictor.obstacle_set(step), tracks.obstacle_set(step, CFG.n_steps, CFG.dt_s, **SIGMAS))


def test_no_obstacles_and_bad_values_behave_as_obstacle_set():
    empty = ObstacleTracks.empty(0.1)
    _assert_same(TrackPredictor(empty, CFG.n_steps, CFG.dt_s).obstacle_set(4), empty.obstacle_set(4, CFG.n_steps,
                                                                                                     CFG.dt_s))
    huge = _tracks(scale=1e9)  # beyond MAX_OBSTACLE_ABS at valid steps: from_arrays refuses them
    predictor = TrackPredictor(huge, CFG.n_steps, CFG.dt_s, **SIGMAS)
    for _ in range(2):
        with pytest.raises(ValueError, match="within"):
            predictor.obstacle_set(3)
    with pytest.raises(ValueError, match="time_step|t0_s"):
        TrackPredictor(_tracks(), CFG.n_steps, CFG.dt_s).obstacle_set(float("nan"))


def test_the_fast_path_memo_stays_bounded():
    tracks = _tracks(n_track=20)
    predictor = TrackPredictor(tracks, CFG.n_steps, CFG.dt_s, **SIGMAS)
    for step in range(0, 9000, 1):
        predictor.obstacle_set(step)
    assert len(predictor._window_start) <= 4096
    _assert_same(predictor.obstacle_set(8999), tracks.obstacle_set(8999, CFG.n_steps, CFG.dt_s, **SIGMAS))
