"""Seeded mass-random planning (Ruckig style, SPEC §3-7): 10,000 random inputs over both profiles, random
paths, ego states, obstacles and weights. No NaN, only valid statuses, and every OK / OK_DEADLINE trajectory
re-checked with the NumPy reference: feasible (SPEC §5 limits, corridor) and collision-free."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference import ref_planner as ref  # noqa: E402

from mhhtof.runtime.config import PlannerConfig  # noqa: E402
from mhhtof.runtime.planner import Planner, PlanStatus  # noqa: E402
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ReferencePath  # noqa: E402

N_INPUTS = 10_000
VALID = {s.value for s in PlanStatus}


def _random_path(rng, profile):
    n = int(rng.integers(2, 40))
    step = rng.uniform(2.0, 6.0) if profile == "vehicle" else rng.uniform(0.5, 2.0)
    turn = rng.uniform(0.0, 0.1 if profile == "vehicle" else 0.3)        # mostly drivable, some too tight
    heading = rng.uniform(-np.pi, np.pi) + np.cumsum(rng.normal(0, turn, n))
    xy = np.column_stack((np.cumsum(step * np.cos(heading)), np.cumsum(step * np.sin(heading))))
    xy += rng.uniform(-500, 500, 2)
    try:
        return ReferencePath.from_points(xy)
    except ValueError:
        return ReferencePath.from_points(xy[[0, -1]])


def _scene_pool(rng, profile, count):
    pool = []
    for _ in range(count):
        path = _random_path(rng, profile)
        if profile == "vehicle":
            left, right = rng.uniform(0.7, 6.0), -rng.uniform(0.7, 6.0)
        else:
            left, right = rng.uniform(0.3, 2.0), -rng.uniform(0.3, 2.0)
        pool.append((path, Corridor.constant(path, left, right)))
    return pool


def _obstacles(rng, path, profile, n_steps, dt):
    k = int(rng.integers(0, 9))
    st = np.zeros((k, n_steps, 4))
    scale = 1.0 if profile == "vehicle" else 0.25
    for j in range(k):
        s0 = rng.uniform(-5, 60) * scale
        d0 = rng.uniform(-6, 6) * scale
        x, y = path.to_cartesian(s0, d0)
        th = rng.uniform(-np.pi, np.pi)
        v = rng.uniform(0, 12) * scale
        t = np.arange(n_steps) * dt
        st[j, :, 0] = x + v * math.cos(th) * t
        st[j, :, 1] = y + v * math.sin(th) * t
        st[j, :, 2] = th
        st[j, :, 3] = v
    length = rng.uniform(0.3, 8.0, k) * (1.0 if profile == "vehicle" else 0.3)
    width = rng.uniform(0.3, 2.5, k) * (1.0 if profile == "vehicle" else 0.4)
    valid = rng.random((k, n_steps)) > 0.05
    types = rng.integers(0, 8, k)
    return ObstacleSet.from_arrays(st, length, width, types, valid, dt_s=dt)


def _check_ok_result(res, planner, obstacles, profile, physical=False, collision_free=True):
    """The chosen trajectory within the limits (comfort, or physical for an emergency answer; the speed and
    acceleration bounds as far beyond as the start was), inside the corridor, and (unless LEAST_HARM) free."""
    traj = res.trajectory
    lim = dict(ref.limits_of(profile, physical=physical))
    lim["v_max"] = max(lim["v_max"], traj[0, 4], res.frenet[0, 1])
    lim["a_max"] = max(lim["a_max"], abs(traj[0, 5]), abs(res.frenet[0, 2]))
    broken = ref.trajectory_feasible(traj, lim, planner.config.dt_s, tol=1e-6,
                                     turn_free_below_mps=planner.config.low_speed_lateral_below_mps)
    assert not broken, broken
    cor = planner.corridor
    s, d = res.frenet[1:, 0], res.frenet[1:, 3]
    left = np.interp(s, cor.reference_path.s, cor.d_left_m)
    right = np.interp(s, cor.reference_path.s, cor.d_right_m)
    hw = profile.half_width_m
    # SPEC §5 corridor with the footprint's lateral extents (feasibility.corner_offsets; the corridors here are
    # constant, so where along the path each corner is does not matter): rectangle
    # hl |sin dtheta| + hw cos dtheta, plus the bend under it on the outer side, hl^2 k / (2 (1 + hw k)) with
    # k = |kappa_r| / (1 - kappa_r d); disc its radius; widened to the start footprint
    s_all = res.frenet[:, 0]
    d_all = res.frenet[:, 3]
    th_ref = np.interp(s_all, cor.reference_path.s, np.unwrap(cor.reference_path.theta))
    kap = np.interp(s_all, cor.reference_path.s, cor.reference_path.kappa)
    dth = res.trajectory[:, 3] - th_ref
    if profile.disc:
        ext_l = ext_r = np.full(dth.shape, hw)
    else:
        hl = profile.half_length_m
        ext = hl * np.abs(np.sin(dth)) + hw * np.cos(dth)
        k = np.abs(kap) / (1.0 - kap * d_all)
        bulge = 0.5 * hl * hl * k / (1.0 + hw * k)
        ext_l = ext + np.where(kap > 0, 0.0, bulge)
        ext_r = ext + np.where(kap > 0, bulge, 0.0)
    d0 = res.frenet[0, 3]
    room = left - right >= 2 * hw
    hi = np.where(room, np.maximum(left, d0 + ext_l[0]), left)
    lo = np.where(room, np.minimum(right, d0 - ext_r[0]), right)
    # the kernel samples the path's curvature per 0.5 m sample, the check here interpolates it; the bend term's
    # slope hl^2 / 2 ~ 2.5 m^2 turns a curvature difference of 0.002 1/m in a tightening bend into 5 mm (an
    # emergency stop on the corridor's edge in a bend differed by 3.3 mm): 5e-3 m
    assert (d + ext_l[1:] <= hi + 5e-3).all() and (d - ext_r[1:] >= lo - 5e-3).all()
    if collision_free:
        half = obstacles.geom[:, :2]
        if physical and not profile.disc:
            # emergency answers are judged by the exact rectangle (emergency.footprint_free), not the circles
            assert not _rectangle_collides(traj, obstacles, profile)
        else:
            assert not ref.trajectory_collides_vec(traj, obstacles.states, half, obstacles.valid,
                                                   profile.circle_offsets_m, profile.circle_radius_m)


def _rectangle_collides(traj: np.ndarray, obstacles: ObstacleSet, profile) -> bool:
    """Independent reference (shapely): does the ego rectangle along traj [t, x, y, theta, ...] overlap an
    obstacle rectangle at a step where the obstacle is present?"""
    from shapely.geometry import Polygon

    def box(x, y, th, hl, hw):
        c, s = math.cos(th), math.sin(th)
        return Polygon([(x + c * a - s * b, y + s * a + c * b) for a, b in ((hl, hw), (-hl, hw), (-hl, -hw),
                                                                             (hl, -hw))])

    for k in range(traj.shape[0]):
        ego = box(traj[k, 1], traj[k, 2], traj[k, 3], profile.half_length_m, profile.half_width_m)
        for j in range(len(obstacles)):
            if k < obstacles.valid.shape[1] and obstacles.valid[j, k]:
                o = obstacles.states[j, k]
                if ego.intersects(box(o[0], o[1], o[2], obstacles.geom[j, 0], obstacles.geom[j, 1])):
                    return True
    return False


def test_mass_random_planning_inputs():
    rng = np.random.default_rng(20261214)
    grids = [(3, 4, 4), (4, 5, 5), (8, 10, 10)]
    setups = []
    for profile in ("vehicle", "pedestrian"):
        pool = _scene_pool(rng, profile, 30)
        for g, grid in enumerate(grids):
            cfg = PlannerConfig.for_profile(profile, n_t=grid[0], n_v=grid[1], n_d=grid[2], stage2_chunk=16,
                                            refine_steps=2 if g == 1 else 0)
            planner = Planner(cfg, *pool[0])
            setups.append((cfg, pool, planner, planner.new_result()))
    counts = {s: 0 for s in VALID}
    for i in range(N_INPUTS):
        cfg, pool, planner, res = setups[int(rng.integers(0, len(setups)))]
        path, cor = pool[int(rng.integers(0, len(pool)))]
        planner.set_reference(path, cor)
        prof = cfg.profile
        s0 = rng.uniform(0, path.length_m)
        d0 = rng.uniform(-1.2, 1.2) * (cor.d_left_m[0] - cor.d_right_m[0]) / 2
        if rng.random() < 0.02:
            d0 = rng.choice([-1, 1]) * (cfg.off_path_max_m + rng.uniform(0.5, 20))     # far off the path
        x, y = path.to_cartesian(s0, d0)
        harsh = rng.random() < 0.3                       # a third of the egos are in awkward states
        th = float(np.interp(s0, path.s, path.theta)) + rng.normal(0, 0.15 if harsh else 0.03)
        a_frac = 1.0 if harsh else 0.3
        ego = EgoState(x, y, th, rng.uniform(0, prof.v_max_mps),
                       rng.uniform(-a_frac, a_frac) * prof.a_max_mps2, rng.normal(0, 0.1 if harsh else 0.01))
        obs = _obstacles(rng, path, prof.name, cfg.n_steps, cfg.dt_s)
        w = rng.uniform(0, 3, 6) * (rng.random(6) > 0.2)
        budget = None if rng.random() < 0.8 else float(rng.uniform(0.05, 3.0))
        status = planner.plan(ego, obs, w, res, budget_ms=budget, v_desired_mps=rng.uniform(0, prof.v_max_mps))
        assert status in VALID and status == res.status
        counts[status] += 1
        if status >= 0 or status == PlanStatus.NO_FEASIBLE:
            assert np.isfinite(res.trajectory).all() and np.isfinite(res.frenet).all()
            assert np.isfinite(res.phi).all() and math.isfinite(res.j2)
        if status in (PlanStatus.OK, PlanStatus.OK_DEADLINE):
            assert math.isfinite(res.j1) and res.n_collision_free >= 1 and not res.emergency
            _check_ok_result(res, planner, obs, prof)
        elif status in (PlanStatus.EMERGENCY_BRAKE, PlanStatus.EMERGENCY_EVASIVE, PlanStatus.LEAST_HARM):
            # an emergency answer: no comfort candidate was collision-free; within the physical limits
            assert res.emergency and res.n_collision_free == 0 and res.n_emergency_feasible >= 1
            _check_ok_result(res, planner, obs, prof, physical=True,
                             collision_free=status != PlanStatus.LEAST_HARM)
    # every outcome of a valid input occurs (the deadline one needs the anytime schedule to run out of time)
    assert counts[PlanStatus.OK] > N_INPUTS // 4, counts
    assert min(counts[PlanStatus.NO_FEASIBLE], counts[PlanStatus.ERROR_OFF_PATH]) > 0, counts
    assert counts[PlanStatus.LEAST_HARM] > 0 and counts[PlanStatus.EMERGENCY_BRAKE] + \
        counts[PlanStatus.EMERGENCY_EVASIVE] > 0, counts
    assert counts[PlanStatus.ERROR_INPUT] == counts[PlanStatus.ERROR_BUDGET] == 0, counts
    print(counts)
