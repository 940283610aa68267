"""The planner on roads it has never seen (issue 8): lateral acceleration, following, emergency answers, the
anytime choice under a real deadline, the terminal manifold's end offsets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.kernels import candidates as ck
from mhhtof.runtime.kernels import cycle as cy
from mhhtof.runtime.kernels import layout as L
from mhhtof.runtime.kernels.feasibility import OK, V_LATERAL, limits_vector
from mhhtof.runtime.planner import Planner, PlanStatus
from mhhtof.runtime.profiles import VEHICLE
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ObstacleType, ReferencePath


def _lane(half_width_m: float = 1.75, length_m: float = 400.0):
    path = ReferencePath.from_points([[0.0, 0.0], [length_m, 0.0]])
    return path, Corridor.constant(path, half_width_m, -half_width_m)


def _standing_car(x: float, n: int = 31) -> ObstacleSet:
    st = np.zeros((1, n, 4))
    st[0, :, 0] = x
    return ObstacleSet.from_arrays(st, [4.5], [1.8], [int(ObstacleType.CAR)])


def test_lane_change_at_8_mps_with_too_much_lateral_acceleration_is_rejected():
    # a 3.5 m lane change over the arc of 1.1 s at 8 m/s: yaw rate and curvature stay within their limits, the
    # lateral acceleration v * yaw rate does not (the yaw-rate bound alone let such a candidate through)
    path, cor = _lane(6.0)
    refa = cor.kernel_array()
    n, dt = 31, 0.1
    lon = np.zeros((1, n, ck.N_LON))
    info = np.zeros((1, ck.N_LON_INFO))
    cand = np.zeros((1, L.N_FIELDS, n))
    start = np.array([10.0, 8.0, 0.0, 0.0, 0.0, 0.0])
    ck.generate_lon(lon, info, 0, ck.KIND_VELOCITY, 1.1, 8.0, 0.0, start, refa, path.ds_m, dt, n, 0.1, 0.1, 1.0, 8.0,
                    np.zeros(L.N_REF_FIELDS))
    p = VEHICLE
    lax = limits_vector(p.v_max_mps, 100.0, 1000.0, 1.0, 100.0, p.half_width_m)           # no lateral limit
    code, _ = ck.generate_candidate(cand, 0, lon, 0, info[0, ck.LI_ARC], 3.5, start, dt, n, lax, True)
    assert code == OK
    a_lat = np.abs(cand[0, L.F_V] * cand[0, L.F_YAW_RATE])
    assert a_lat.max() > p.a_lat_max_mps2 and np.allclose(cand[0, L.F_A_LAT], cand[0, L.F_V] * cand[0, L.F_YAW_RATE])
    strict = limits_vector(p.v_max_mps, 100.0, 1000.0, 1.0, 100.0, p.half_width_m, a_lat_max=p.a_lat_max_mps2)
    code, _ = ck.generate_candidate(cand, 0, lon, 0, info[0, ck.LI_ARC], 3.5, start, dt, n, strict, True)
    assert code == V_LATERAL
    # and the planner never returns one: its chosen trajectories stay within a_lat_max
    planner = Planner(PlannerConfig.for_profile("vehicle"), path, cor)
    res = planner.new_result()
    assert planner.plan(EgoState(10.0, 0.0, 0.0, 8.0), ObstacleSet.empty(31), np.ones(6), res) == PlanStatus.OK
    assert np.abs(res.trajectory[:, 4] * res.trajectory[:, 7]).max() <= p.a_lat_max_mps2 + 1e-9


def test_a_stopped_car_ahead_is_followed_to_a_stop():
    # closed loop on a single lane (no room to pass): 12 m/s, a car standing 70 m ahead. The following speed cap
    # slows the ego early enough that a comfort candidate always exists: it stops behind the car, never hits it
    # and never needs an emergency answer
    path, cor = _lane(1.75)
    cfg = PlannerConfig.for_profile("vehicle")
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    ego = EgoState(10.0, 0.0, 0.0, 12.0)
    car_x = 80.0
    statuses = []
    for _ in range(150):
        statuses.append(planner.plan(ego, _standing_car(car_x), np.ones(6), res, v_desired_mps=12.0))
        tr = res.trajectory[1]
        ego = EgoState(tr[1], tr[2], tr[3], tr[4], tr[5], tr[7])
        gap = car_x - 2.25 - (ego.x_m + 2.254)
        assert gap > 0.0
    assert set(statuses) <= {PlanStatus.OK}, set(statuses)
    assert ego.v_mps < 0.2 and 0.0 < car_x - 2.25 - (ego.x_m + 2.254) < 6.0     # stopped close behind it


def test_emergency_brake_when_every_comfort_candidate_collides():
    # 12 m/s and a car standing 20 m ahead in a single lane: comfort braking (3 m/s^2) needs 24 m, braking at the
    # physical limit (8 m/s^2) about 10 m: no comfort candidate is collision-free, a physical one is
    path, cor = _lane(1.75)
    cfg = PlannerConfig.for_profile("vehicle")
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    status = planner.plan(EgoState(10.0, 0.0, 0.0, 12.0), _standing_car(10.0 + 2.254 + 20.0 + 2.25), np.ones(6),
                          res)
    assert status == PlanStatus.EMERGENCY_BRAKE and res.emergency and res.has_answer and not res.ok
    assert res.n_collision_free == 0 and res.n_emergency_feasible > 0
    assert res.min_clearance_m > 0.0
    a = res.trajectory[1:, 5]
    assert a.min() < -cfg.profile.a_max_mps2 and a.min() >= -cfg.profile.a_max_phys_mps2 - 1e-9
    assert abs(res.trajectory[:, 2]).max() < 0.5                                 # it stays in its lane
    # without the emergency answers the same cycle has nothing collision-free to offer
    plain = Planner(cfg.with_overrides(emergency_answers=False), path, cor)
    res2 = plain.new_result()
    assert plain.plan(EgoState(10.0, 0.0, 0.0, 12.0), _standing_car(10.0 + 2.254 + 20.0 + 2.25), np.ones(6),
                      res2) == PlanStatus.NO_FEASIBLE


def test_least_harm_for_traffic_closing_from_behind():
    # a car closes from behind at 15 m/s on a single lane while a car stands 30 m ahead: every candidate is hit
    # (from behind or on the car ahead); the answer is the latest, least harmful contact
    path, cor = _lane(1.75)
    cfg = PlannerConfig.for_profile("vehicle")
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    n = cfg.n_steps
    st = np.zeros((2, n, 4))
    t = np.arange(n) * cfg.dt_s
    st[0, :, 0] = 100.0 - 8.0 + 15.0 * t      # behind the ego (at 100 m), closing at 15 m/s
    st[0, :, 3] = 15.0
    st[1, :, 0] = 100.0 + 30.0                 # standing ahead
    obs = ObstacleSet.from_arrays(st, [4.5, 4.5], [1.8, 1.8], [int(ObstacleType.CAR)] * 2)
    status = planner.plan(EgoState(100.0, 0.0, 0.0, 3.0), obs, np.ones(6), res)
    assert status == PlanStatus.LEAST_HARM and res.emergency and res.min_clearance_m <= 0.0
    # it speeds up to delay the rear contact and lower the impact speed (the car ahead leaves room for it)
    assert res.trajectory[-1, 4] > 3.0


def test_under_a_real_deadline_the_choice_is_the_j2_minimum_of_the_visited_j1_prefix():
    path, cor = _lane(3.5)
    cfg = PlannerConfig.for_profile("vehicle", n_t=16, n_v=25, n_d=25, stage2_chunk=8)
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    st = np.zeros((30, cfg.n_steps, 4))
    st[:, :, 0] = np.linspace(30.0, 120.0, 30)[:, None]
    st[:, :, 1] = np.tile([-2.5, 2.5], 15)[:, None]
    obs = ObstacleSet.from_arrays(st, np.full(30, 4.0), np.full(30, 1.8), np.full(30, int(ObstacleType.CAR)))
    ego = EgoState(10.0, 0.0, 0.0, 8.0)
    # a budget that cuts stage 2 part-way: 2 ms on an idle core; on a loaded one stage 1 alone may not fit in
    # 2 ms (it then shrinks the cluster and nothing is left waiting), so the budget doubles until a cycle is cut
    # inside stage 2 (a timing-independent property is checked on that cycle)
    for budget_ms in (2.0, 4.0, 8.0, 16.0, 32.0, 64.0):
        for _ in range(3):             # the first cycles teach the planner its costs
            planner.reset()
            planner.plan(ego, obs, np.ones(6), res, budget_ms=budget_ms)
        planner.reset()
        status = planner.plan(ego, obs, np.ones(6), res, budget_ms=budget_ms)
        info = planner._cand_info
        flags = info[:, cy.CI_FLAG]
        visited = (flags == cy.FLAG_EVALUATED) | (flags == cy.FLAG_COLLISION)
        waiting = flags == cy.FLAG_FEASIBLE                   # feasible, still in the heap
        if status == PlanStatus.OK_DEADLINE and visited.any() and waiting.any():
            break
    assert status == PlanStatus.OK_DEADLINE and visited.any() and waiting.any(), budget_ms
    assert info[visited, cy.CI_J1].max() <= info[waiting, cy.CI_J1].min()     # the visited set is a J1 prefix
    evaluated = flags == cy.FLAG_EVALUATED
    best = int(planner._ist[cy.I_BEST])
    assert info[best, cy.CI_J2] == info[evaluated, cy.CI_J2].min() and res.j2 == pytest.approx(info[best, cy.CI_J2])


def test_end_offsets_of_a_real_cycle_are_alpha_p_delta0_apart():
    # SPEC §3's terminal manifold: adjacent end offsets of a profile are alpha_p * Delta_0 apart (inside the
    # corridor; the clipped ones are generated once)
    path, cor = _lane(6.0)
    cfg = PlannerConfig.for_profile("vehicle")
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    planner.plan(EgoState(10.0, 0.0, 0.0, 8.0), _standing_car(60.0), np.ones(6), res)
    spacing = res.alpha_p * cfg.lateral_spacing_m
    assert 0.8 <= res.alpha_p <= 1.2
    info = planner._cand_info
    checked = 0
    for l in range(int(planner._ist[cy.I_N_LON])):
        rows = info[l * cfg.n_d:(l + 1) * cfg.n_d]
        live = rows[rows[:, cy.CI_FLAG] != cy.FLAG_DUPLICATE]
        d_end = np.sort(live[:, cy.CI_D_END])
        if len(d_end) == cfg.n_d:
            np.testing.assert_allclose(np.diff(d_end), spacing, rtol=1e-12, atol=1e-12)
            checked += 1
    assert checked > 0


def test_a_start_above_v_max_is_planned_down_not_refused():
    # a scenario's initial speed above the profile's v_max (C-DEU_B471 starts at 17 m/s): the ego may stay as far
    # beyond the limit as it starts while it slows down, so comfort candidates exist
    path, cor = _lane(1.75)
    cfg = PlannerConfig.for_profile("vehicle")
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    v0 = cfg.profile.v_max_mps + 3.0
    assert planner.plan(EgoState(10.0, 0.0, 0.0, v0), ObstacleSet.empty(31), np.ones(6), res) == PlanStatus.OK
    v = res.trajectory[:, 4]
    assert v[1:].max() <= v0 + 1e-9 and v[-1] < v0
    assert math.isfinite(res.j2)


def test_the_bend_cap_is_never_below_the_bend_speed_itself():
    # a straight 50 m, then a bend of radius 10 m: sqrt(a_lat / kappa) there; far ahead the cap is higher, and
    # inside the bend (nothing left to react to) it is the bend speed, not less
    from mhhtof.runtime.kernels.prepare import curve_speed_cap

    phi = np.linspace(0.0, 0.5 * math.pi, 60)
    pts = np.vstack([np.column_stack([np.linspace(0.0, 50.0, 51), np.zeros(51)])[:-1],
                     np.column_stack([50.0 + 10.0 * np.sin(phi), 10.0 - 10.0 * np.cos(phi)])])
    path = ReferencePath.from_points(pts)
    cor = Corridor.constant(path, 3.0, -3.0)
    planner = Planner(PlannerConfig.for_profile("vehicle"), path, cor)
    ref, prm = cor.kernel_array(), planner._prm.copy()
    a_lat = PlannerConfig.for_profile("vehicle").curve_speed_share * VEHICLE.a_lat_max_mps2
    kappa_in = float(np.abs(path.kappa[(path.s > 55.0) & (path.s < 62.0)]).max())
    caps = [curve_speed_cap(ref, path.ds_m, np.array([s0, 0, 0, 0, 0, 0.0]), prm) for s0 in (5.0, 30.0, 45.0, 58.0)]
    assert caps[0] > caps[1] > caps[2] >= caps[3]
    assert caps[3] == pytest.approx(math.sqrt(a_lat / kappa_in), rel=0.05)


def test_a_walker_is_not_guided_past_a_person_closer_than_0_3_m():
    # a person (0.5 m x 0.5 m) stands 0.85 m left of the path 3 m ahead, and the walkway's right edge is 0.35 m
    # right of it: the walker's disc (r = 0.35 m) can pass at no more than 0.6 - 0.35 = 0.25 m. With the
    # pedestrian profile's personal space the planner does not pass (it waits: >= 0.3 m); without it, it does.
    path = ReferencePath.from_points([[0.0, 0.0], [200.0, 0.0]])
    cor = Corridor.constant(path, 1.5, -0.35)
    cfg = PlannerConfig.for_profile("pedestrian")
    n = cfg.n_steps
    st = np.zeros((1, n, 4))
    st[0, :, 0], st[0, :, 1] = 13.0, 0.85
    person = ObstacleSet.from_arrays(st, [0.5], [0.5], [int(ObstacleType.PEDESTRIAN)])

    def closest(config):
        planner = Planner(config, path, cor)
        res = planner.new_result()
        ego = EgoState(10.0, 0.0, 0.0, 1.2)
        gaps = []
        for _ in range(40):                                    # 4 s closed loop at 0.1 s
            assert planner.plan(ego, person, np.ones(6), res) >= 0
            x, y, th, v = res.trajectory[1, 1:5]
            ego = EgoState(float(x), float(y), float(th), float(v))
            dx, dy = max(abs(x - 13.0) - 0.25, 0.0), max(abs(y - 0.85) - 0.25, 0.0)
            gaps.append(math.hypot(dx, dy) - 0.35)
        return min(gaps), ego.x_m

    gap, x_end = closest(cfg)
    assert gap >= 0.3 and x_end < 13.0 and cfg.person_clearance_m >= 0.3
    gap0, x_end0 = closest(cfg.with_overrides(person_clearance_m=0.0))
    assert gap0 < 0.3 and x_end0 > 13.0                         # the case does test the margin: it passes


def _walker_head_on(n: int, dt: float, x0: float, y: float, v: float, steps: int) -> list[ObstacleSet]:
    """Per cycle, the constant-velocity prediction of a walker (0.5 m x 0.5 m) walking in -x at ``y`` who does
    not yield: cycle c sees it at x0 - v c dt."""
    sets = []
    for c in range(steps):
        st = np.zeros((1, n, 4))
        st[0, :, 0] = x0 - v * (c + np.arange(n)) * dt
        st[0, :, 1] = y
        st[0, :, 2] = math.pi
        st[0, :, 3] = v
        sets.append(ObstacleSet.from_arrays(st, [0.5], [0.5], [int(ObstacleType.PEDESTRIAN)]))
    return sets


def test_a_walker_who_does_not_yield_on_a_narrow_sidewalk_is_let_past_at_the_edge():
    # a 2.4 m sidewalk, the user at rest on the centre line, a walker 6 m ahead walking straight at the user at
    # 1.2 m/s (every candidate enters the walker's personal space: its band is 2 x (0.25 + 0.35 + 0.35) = 1.9 m
    # of 2.4 m). The least-harm answer steps to the edge and lets the walker pass without contact; it used to
    # stand on the centre line (the latest, softest contact) and was walked into.
    path = ReferencePath.from_points([[0.0, 0.0], [200.0, 0.0]])
    cor = Corridor.constant(path, 1.2, -1.2)
    cfg = PlannerConfig.for_profile("pedestrian")
    n, dt = cfg.n_steps, cfg.dt_s
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    ego = EgoState(10.0, 0.0, 0.0, 0.0)
    gaps, statuses = [], []
    for c, walker in enumerate(_walker_head_on(n, dt, 16.0, 0.0, 1.2, 80)):    # 8 s: the walker passes
        statuses.append(planner.plan(ego, walker, np.ones(6), res))
        assert statuses[-1] >= 0
        x, y, th, v = res.trajectory[1, 1:5]
        ego = EgoState(float(x), float(y), float(th), float(v))
        wx = 16.0 - 1.2 * (c + 1) * dt
        dx, dy = max(abs(x - wx) - 0.25, 0.0), max(abs(y) - 0.25, 0.0)
        gaps.append(math.hypot(dx, dy) - 0.35)
    assert PlanStatus.LEAST_HARM in statuses                   # the case needs the least-harm answer
    assert min(gaps) > 0.1                                     # no contact: it stepped aside
    assert abs(ego.y_m) <= 1.2 - 0.35 + 1e-6                   # within the sidewalk


def test_a_walker_at_the_mouth_of_a_passage_steps_back_out_of_a_person_s_way():
    # a 1.0 m passage from s = 10 m on (a 3 m sidewalk before it), the user at rest 0.4 m inside it, a walker in
    # the passage walking straight at the user at 1.2 m/s and on along the centre line. Inside the passage no
    # forward candidate keeps clear (0.15 m of room either side) and the Frenet grid never moves back, so the user
    # stood there and was walked into; the back-step profile (config.back_step_mps) walks back into the wide
    # part and aside.
    path = ReferencePath.from_points([[0.0, 0.0], [200.0, 0.0]])
    s = path.s
    half = np.where(s >= 10.0, 0.5, 1.5)
    cor = Corridor(path, half, -half)
    cfg = PlannerConfig.for_profile("pedestrian")
    n, dt = cfg.n_steps, cfg.dt_s

    def run(config):
        planner = Planner(config, path, cor)
        res = planner.new_result()
        ego = EgoState(10.4, 0.0, 0.0, 0.0)
        gaps, statuses, xs = [], [], []
        for c, walker in enumerate(_walker_head_on(n, dt, 15.0, 0.0, 1.2, 70)):
            statuses.append(planner.plan(ego, walker, np.ones(6), res))
            x, y, th, v, a = res.trajectory[1, 1:6]
            ego = EgoState(float(x), float(y), float(th), float(v), float(a), float(res.trajectory[1, 7]))
            wx = 15.0 - 1.2 * (c + 1) * dt
            dx, dy = max(abs(x - wx) - 0.25, 0.0), max(abs(y) - 0.25, 0.0)
            gaps.append(math.hypot(dx, dy) - 0.35)
            xs.append(x)
        return min(gaps), min(xs), statuses

    gap, x_min, statuses = run(cfg)
    assert gap > 0.0 and x_min < 10.0 - 0.35                   # no contact: it left the passage backwards
    assert statuses[0] in (PlanStatus.EMERGENCY_EVASIVE, PlanStatus.LEAST_HARM)   # an emergency answer began it
    gap0, x_min0, _ = run(cfg.with_overrides(back_step_mps=0.0))
    assert gap0 <= 0.0 and x_min0 >= 10.4 - 1e-6                # the case needs the back-step: without, contact


def test_a_speed_limit_bounds_the_chosen_end_speed():
    path, cor = _lane()
    planner = Planner(PlannerConfig.for_profile("vehicle"), path, cor)
    res = planner.new_result()
    ego = EgoState(10.0, 0.0, 0.0, 8.0)
    assert planner.plan(ego, ObstacleSet.empty(31), np.ones(6), res, v_desired_mps=13.0) == PlanStatus.OK
    assert res.trajectory[-1, 4] > 8.5                                   # free: it speeds up
    assert planner.plan(ego, ObstacleSet.empty(31), np.ones(6), res, v_desired_mps=13.0,
                        v_limit_mps=6.0) == PlanStatus.OK
    assert res.trajectory[-1, 4] <= 6.0 + 1e-6 and np.all(np.diff(res.trajectory[:, 4]) <= 1e-6)
    for bad in (math.nan, -1.0):
        assert planner.plan(ego, ObstacleSet.empty(31), np.ones(6), res, v_limit_mps=bad) == PlanStatus.ERROR_INPUT
    with pytest.raises(ValueError, match="v_limit_mps"):
        planner.plan(ego, ObstacleSet.empty(31), np.ones(6), res, v_limit_mps="5")


def test_an_emergency_stop_just_short_of_a_truck_is_taken_not_counted_as_contact():
    # 17 m/s, a parked truck (6 m x 3 m) whose rear is 0.2 m beyond where a full physical stop puts the ego's
    # front bumper (the stop takes 20.96 m): the covering circles (2.6 m ahead of the centre instead of 2.25)
    # touch it, the rectangle does not. The planner must brake (EMERGENCY_BRAKE), not pick a least-harm contact (C-DEU_B471-1_3).
    path, cor = _lane()
    planner = Planner(PlannerConfig.for_profile("vehicle"), path, cor)
    res = planner.new_result()
    n = planner.n_steps
    st = np.zeros((1, n, 4))
    st[0, :, 0] = 10.0 + 20.96 + VEHICLE.half_length_m + 0.2 + 3.0
    truck = ObstacleSet.from_arrays(st, [6.0], [3.0], [int(ObstacleType.STATIC)])
    status = planner.plan(EgoState(10.0, 0.0, 0.0, 17.0), truck, np.ones(6), res)
    assert status == PlanStatus.EMERGENCY_BRAKE, status
    x_end = res.trajectory[-1, 1]
    assert res.trajectory[-1, 4] < 1e-6 and x_end + VEHICLE.half_length_m < st[0, 0, 0] - 3.0
    assert x_end + 1.503 + 1.1 > st[0, 0, 0] - 3.0      # its front covering circle does reach into the truck
