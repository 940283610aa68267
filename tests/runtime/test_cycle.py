"""Cycle kernels (SPEC §3, §5, §7): candidate generation and feasibility against the NumPy reference, the
fused and anytime schedules agree, J1 order, and a run with NUMBA_DISABLE_JIT=1 for coverage."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference import ref_planner as ref  # noqa: E402

from mhhtof.runtime.config import PlannerConfig  # noqa: E402
from mhhtof.runtime.kernels import candidates as ck  # noqa: E402
from mhhtof.runtime.kernels import cycle as cy  # noqa: E402
from mhhtof.runtime.kernels.feasibility import OK, limits_vector  # noqa: E402
from mhhtof.runtime.planner import Planner, PlanStatus  # noqa: E402
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ReferencePath  # noqa: E402

from mhhtof.runtime.kernels import layout as L  # noqa: E402
REPO = Path(__file__).resolve().parents[2]

FIELD_MAP = {"s": L.F_S, "s_d": L.F_S_D, "s_dd": L.F_S_DD, "s_ddd": L.F_S_DDD, "d": L.F_D, "d_d": L.F_D_D,
             "d_dd": L.F_D_DD, "d_p": L.F_D_P, "d_pp": L.F_D_PP, "d_ppp": L.F_D_PPP, "x": L.F_X, "y": L.F_Y,
             "theta": L.F_THETA, "v": L.F_V, "a": L.F_A, "kappa": L.F_KAPPA, "yaw_rate": L.F_YAW_RATE,
             "jerk": L.F_JERK, "d_left": L.F_D_LEFT, "d_right": L.F_D_RIGHT}


def _random_path(rng):
    n = 60
    heading = np.cumsum(rng.normal(0, 0.04, n)) + rng.uniform(-np.pi, np.pi)
    step = 2.0
    xy = np.column_stack((np.cumsum(step * np.cos(heading)), np.cumsum(step * np.sin(heading))))
    return ReferencePath.from_points(xy)


@pytest.mark.parametrize("seed", range(4))
def test_generated_candidates_match_reference(seed):
    rng = np.random.default_rng(seed)
    path = _random_path(rng)
    refa = Corridor.constant(path, 3.0, -2.5).kernel_array()
    ds = path.ds_m
    n = 31
    dt = 0.1
    lon = np.zeros((1, n, ck.N_LON))
    info = np.zeros((1, ck.N_LON_INFO))
    cand = np.zeros((1, L.N_FIELDS, n))
    rbuf = np.zeros(L.N_REF_FIELDS)
    limits = limits_vector(100.0, 100.0, 1000.0, 100.0, 100.0, 0.5)
    for _ in range(25):
        start = np.array([rng.uniform(5, 20), rng.uniform(0, 10), rng.normal(0, 1), rng.uniform(-1.5, 1.5),
                          rng.normal(0, 0.1), rng.normal(0, 0.01)])
        T = rng.uniform(1.1, 3.0)
        v_end = rng.uniform(0, 12)
        d_end = rng.uniform(-2, 2.5)
        stop = rng.random() < 0.3
        s_stop = start[0] + rng.uniform(2, 20)
        ck.generate_lon(lon, info, 0, ck.KIND_STOP if stop else ck.KIND_VELOCITY, T, v_end, s_stop, start, refa,
                        ds, dt, n, 0.1, 0.1, 1.0, 8.0, rbuf)
        code, lat_jerk = ck.generate_candidate(cand, 0, lon, 0, info[0, ck.LI_ARC], d_end, start, dt, n, limits,
                                               False)
        assert code == OK
        expect = ref.candidate(refa, ds, start, T, v_end, d_end, dt, n, s_stop if stop else None)
        for name, f in FIELD_MAP.items():
            np.testing.assert_allclose(cand[0, f], expect[name], rtol=1e-7, atol=1e-7, err_msg=name)
        np.testing.assert_allclose(cand[0, L.F_COS_THETA], np.cos(expect["theta"]), atol=1e-9)
        np.testing.assert_allclose(cand[0, L.F_SIN_THETA], np.sin(expect["theta"]), atol=1e-9)
        if expect["arc"] >= 0.05:
            b = ref.quintic(start[3], start[4], start[5], d_end, 0, 0, expect["arc"])
            np.testing.assert_allclose(lat_jerk, ref.jerk_integral(b, expect["arc"]), rtol=1e-7)


def _vehicle_cases(seed: int, trials: int = 300):
    """Random vehicle candidates on random curved paths: yields (limits, reference limits dict, refa, path, start,
    T, v_end, d_end, lon, info) with lon row 0 generated for (T, v_end)."""
    rng = np.random.default_rng(seed)
    lim = ref.limits_of(PlannerConfig.for_profile("vehicle").profile)
    limits = limits_vector(lim["v_max"], lim["a_max"], lim["j_max"], lim["kappa_max"], lim["yaw_max"],
                           lim["half_width"], a_lat_max=lim["a_lat_max"])
    lon = np.zeros((1, 31, ck.N_LON))
    info = np.zeros((1, ck.N_LON_INFO))
    rbuf = np.zeros(L.N_REF_FIELDS)
    for trial in range(trials):
        path = _random_path(rng) if trial % 50 == 0 else path
        refa = Corridor.constant(path, 3.0, -2.5).kernel_array()
        start = np.array([rng.uniform(5, 20), rng.uniform(0, 12), rng.normal(0, 1), rng.uniform(-1.5, 1.5),
                          rng.normal(0, 0.05), 0.0])
        T, v_end, d_end = rng.uniform(1.1, 3.0), rng.uniform(0, 14), rng.uniform(-2.5, 3)
        ck.generate_lon(lon, info, 0, ck.KIND_VELOCITY, T, v_end, 0.0, start, refa, path.ds_m, 0.1, 31,
                        0.1, 0.1, 1.0, 8.0, rbuf)
        yield limits, lim, refa, path, start, T, v_end, d_end, lon, info


def test_feasibility_codes_agree_with_reference():
    n, dt = 31, 0.1
    cand = np.zeros((1, L.N_FIELDS, n))
    seen = set()
    for limits, lim, refa, path, start, T, v_end, d_end, lon, info in _vehicle_cases(42):
        code, _ = ck.generate_candidate(cand, 0, lon, 0, info[0, ck.LI_ARC], d_end, start, dt, n, limits, True)
        broken = ref.violations(ref.candidate(refa, path.ds_m, start, T, v_end, d_end, dt, n), lim, tol=1e-7)
        seen.add(code)
        assert (code == OK) == (not broken), (code, broken)
    assert OK in seen and len(seen) >= 3


def test_lean_rows_have_the_checks_and_fields_of_full_ones():
    """generate_candidate_fields(all_fields=False) (the fused cycle without MTO): the same feasibility code and
    the same LEAN_FIELDS values as the full generation."""
    n, dt = 31, 0.1
    full = np.zeros((1, L.N_FIELDS, n))
    lean = np.zeros((1, L.N_FIELDS, n))
    codes = set()
    for limits, _, _, _, start, _, _, d_end, lon, info in _vehicle_cases(7):
        arc = info[0, ck.LI_ARC]
        for check in (True, False):
            lean[:] = np.nan
            c_full, j_full = ck.generate_candidate_fields(full, 0, lon, 0, arc, d_end, start, dt, n, limits, check,
                                                          True)
            c_lean, j_lean = ck.generate_candidate_fields(lean, 0, lon, 0, arc, d_end, start, dt, n, limits, check,
                                                          False)
            assert (c_lean, j_lean) == (c_full, j_full)
            codes.add(c_full)
            if c_full == OK:
                for f in ck.LEAN_FIELDS:
                    np.testing.assert_allclose(lean[0, f], full[0, f], rtol=1e-12, atol=1e-12, err_msg=str(f))
    assert OK in codes and len(codes) >= 3


def _scene(profile="vehicle", n_obs=6, seed=0, **overrides):
    rng = np.random.default_rng(seed)
    cfg = PlannerConfig.for_profile(profile, **overrides)
    t = np.linspace(0, 1.2, 80)
    R = 70.0 if profile == "vehicle" else 15.0
    path = ReferencePath.from_points(np.column_stack((R * np.sin(t), R * (1 - np.cos(t)))))
    half = 3.5 if profile == "vehicle" else 1.5
    corridor = Corridor.constant(path, half, -half)
    n = cfg.n_steps
    st = np.zeros((n_obs, n, 4))
    for j in range(n_obs):
        s0 = rng.uniform(5, 40 if profile == "vehicle" else 10)
        v = rng.uniform(0, 5 if profile == "vehicle" else 1.5)
        s = s0 + v * np.arange(n) * cfg.dt_s
        d = rng.uniform(-half, half)
        x, y = path.to_cartesian(s, np.full(n, d))
        st[j, :, 0], st[j, :, 1] = x, y
        st[j, :, 2] = np.interp(s, path.s, path.theta)
        st[j, :, 3] = v
    size = 4.0 if profile == "vehicle" else 0.6
    obs = ObstacleSet.from_arrays(st, np.full(n_obs, size), np.full(n_obs, size / 2), np.ones(n_obs, int))
    v0 = 6.0 if profile == "vehicle" else 1.0
    return cfg, path, corridor, obs, EgoState(0.0, 0.0, 0.0, v0)


@pytest.mark.parametrize("use_mto", [True, False], ids=["mto", "lean-rows"])
@pytest.mark.parametrize("profile", ["vehicle", "pedestrian"])
def test_fused_and_anytime_schedules_choose_the_same(profile, use_mto):
    cfg, path, corridor, obs, ego = _scene(profile, use_mto=use_mto)
    planner = Planner(cfg, path, corridor)
    a, b = planner.new_result(), planner.new_result()
    w = np.array([0.5, 1.0, 1.0, 2.0, 1.0, 0.5])
    s1 = planner.plan(ego, obs, w, a)
    planner.reset()
    s2 = planner.plan(ego, obs, w, b, budget_ms=1e6)
    assert s1 == s2 == PlanStatus.OK
    np.testing.assert_allclose(a.trajectory, b.trajectory, atol=1e-12)
    np.testing.assert_allclose(a.frenet, b.frenet, atol=1e-12)   # (without MTO the fused row is regenerated)
    assert a.j2 == pytest.approx(b.j2) and a.j1 == pytest.approx(b.j1)
    assert (a.n_candidates, a.n_feasible, a.n_collision_free) == (b.n_candidates, b.n_feasible, b.n_collision_free)


def test_anytime_visits_in_j1_order():
    cfg, path, corridor, obs, ego = _scene("vehicle", stage2_chunk=7)
    planner = Planner(cfg, path, corridor)
    res = planner.new_result()
    planner.plan(ego, obs, np.ones(6), res, budget_ms=1e6)
    info = planner._cand_info
    feasible = np.nonzero(np.isin(info[:, cy.CI_FLAG], [cy.FLAG_FEASIBLE, cy.FLAG_COLLISION,
                                                          cy.FLAG_EVALUATED]))[0]
    assert feasible.size == res.n_feasible == res.n_evaluated
    # the chosen one is the argmin of J2 over the evaluated, collision-free candidates
    ev = info[:, cy.CI_FLAG] == cy.FLAG_EVALUATED
    assert res.j2 == pytest.approx(np.nanmin(info[ev, cy.CI_J2]))


def test_kernels_run_without_jit(tmp_path):
    """The cycle in pure Python (NUMBA_DISABLE_JIT=1), for coverage and as a cross-check of the JIT build."""
    code = (
        "import numpy as np\n"
        "from mhhtof.runtime.config import PlannerConfig\n"
        "from mhhtof.runtime.planner import Planner\n"
        "from mhhtof.runtime.world_model import *\n"
        "cfg = PlannerConfig.for_profile('vehicle', n_t=3, n_v=3, n_d=3)\n"
        "p = ReferencePath.from_points(np.array([[0.0, 0.0], [30.0, 0.0], [60.0, 6.0]]))\n"
        "st = np.zeros((1, 31, 4)); st[0, :, 0] = 25.0 + np.arange(31) * 0.2; st[0, :, 3] = 2.0\n"
        "o = ObstacleSet.from_arrays(st, [4.0], [2.0], [1])\n"
        "pl = Planner(cfg, p, Corridor.constant(p, 3.5, -3.5)); r = pl.new_result()\n"
        "out = []\n"
        "for b in (None, 60000.0):\n"   # the anytime path with a budget pure Python never runs out of (100 ms did,
                                          # under load, and counted fewer feasible candidates than the JIT build)
        "    pl.reset(); s = pl.plan(EgoState(0.0, 0.3, 0.0, 5.0), o, np.ones(6), r, budget_ms=b)\n"
        "    out.append((int(s), r.n_feasible, round(float(r.j2), 9)))\n"
        "print(out)\n"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    slow = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300,
                          cwd=REPO)
    assert slow.returncode == 0, slow.stderr
    env.pop("NUMBA_DISABLE_JIT")
    fast = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300,
                          cwd=REPO)
    assert fast.returncode == 0, fast.stderr
    assert slow.stdout == fast.stdout and "(0," in slow.stdout
