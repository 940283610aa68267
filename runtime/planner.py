"""The MHHTOF planner core: a validating wrapper around the cycle kernels (SPEC §3-8, §14).

    planner = Planner(config, reference_path, corridor)      # preallocates every buffer
    result = planner.new_result()                            # preallocated outputs
    status = planner.plan(ego, obstacles, weights, result)   # fills result, returns a PlanStatus

Steady-state cycles allocate no numpy arrays: inputs are copied into preallocated buffers, the kernels
fill preallocated outputs (only the obstacle buffers grow, once, when a cycle brings more obstacles than
ever before). Without a budget all candidates are evaluated in one fused pass (kernels/cycle.py); with a
budget stage 2 runs in chunks in J1 order and the clock is read between chunks (anytime, SPEC §7). At least
one chunk is always evaluated, so a feasible cluster yields a trajectory even under a tiny budget.

Choices where SPEC §3-7 leaves room (each documented at its kernel):
- state 0 of a candidate is the measured (or continued) state and is not feasibility-checked; the corridor
  check uses the footprint's lateral extent (rectangle: half_length |sin dtheta| + half_width cos dtheta,
  dtheta = heading relative to the path; disc: the radius), which for dtheta = 0 is SPEC §2's "edges minus
  the ego half-width"; it is widened to the start footprint when the ego starts outside
  (feasibility.corridor_footprint_ok);
- jerk is the backward difference of the tangential acceleration (candidates.py);
- end offsets clipped onto the same value are generated once (n_candidates counts distinct candidates);
- stopping candidates (quintic to a fixed s) are added per T for a caller's stop_s_m or a standing obstacle
  ahead (prepare.stop_target);
- start-state continuity interpolates the previous plan at t_s (default: previous t_s + dt);
- the Euler-Lagrange refinement is projected finite-difference backtracking on (T, s_dot_T, d_T)
  (refine.py), off by default;
- the emergency trajectory (SPEC §7 "comfortable braking") is jerk-limited from the current acceleration:
  ramp at j_max to -emergency_decel, hold, release so that a and v reach 0 together, then stand
  (cycle.brake_lon), along the current d.

Deviations from SPEC (documented):
- Low-speed lateral mode (SPEC §3 says d(s), and d constant when s(T) - s0 < 0.05 m, so a walker at rest
  could never step aside). For a holonomic profile (EgoProfile.holonomic, the pedestrian) whose start speed
  along the path is below config.low_speed_lateral_below_mps (pedestrian 0.5 m/s; 0 = off, required for the
  vehicle), every candidate of the cycle uses a lateral quintic in TIME, d(t) from (d0, d_dot0, d_ddot0) to
  (d_T, 0, 0) at T, the low-speed case of Werling et al. 2010; the full d_T grid is generated even for
  profiles that do not move. Cartesian states come from the path-frame velocity (u = s_dot (1 - kappa_r d),
  d_dot): heading theta_r + atan2(d_dot, u), kept at rest (v < 1e-3 m/s); speed, tangential acceleration,
  yaw rate and kappa from the exact derivatives (candidates.generate_candidate_time). Feasibility in this
  mode (feasibility.low_speed_ok): speed, tangential a and jerk as usual, plus |d_ddot| <= a_max; kappa and
  yaw rate are limited only at v >= low_speed_lateral_below_mps (a walker may turn on the spot; kappa =
  omega / v is meaningless as v -> 0). J_d's jerk term is then the time integral of the squared lateral
  jerk (all candidates of a cycle share one mode, so the ranking stays consistent). Start-state continuity
  carries (d_dot, d_ddot) from a d(t) plan and converts at a mode switch (d_dot = d' s_dot,
  d_ddot = d'' s_dot^2 + d' s_ddot).
- The pedestrian's default horizon is 5 s, not 3 s (config.for_profile: at walking pace 3 s sees an
  oncoming walker too late to wait before a narrow passage).
"""

from __future__ import annotations

import math
import numbers
import time
from enum import IntEnum

import numpy as np

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.kernels import cost_dcmm as _cd
from mhhtof.runtime.kernels import cycle as _cy
from mhhtof.runtime.kernels import prepare as _pp
from mhhtof.runtime.kernels import refine as _rf
from mhhtof.runtime.kernels.candidates import N_LON, N_LON_INFO
from mhhtof.runtime.kernels.collision import ego_reach
from mhhtof.runtime.kernels.cost_mto import MTO_V_DESIRED
from mhhtof.runtime.kernels.feasibility import (LIM_A_MAX, LIM_HALF_LENGTH, LIM_HALF_WIDTH, LIM_J_MAX, LIM_KAPPA_MAX,
                                                LIM_LAT_TIME, LIM_TURN_V_MIN, LIM_V_MAX, LIM_YAW_MAX, N_LIMITS)
from mhhtof.runtime.kernels.layout import FS_D_P, FS_D_PP, FS_S_D, FS_S_DD
from mhhtof.runtime.kernels.layout import N_FIELDS, N_OBS_CACHE, N_PHI, N_REF_FIELDS
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ReferencePath


class PlanStatus(IntEnum):
    """Outcome of one cycle (negative = error; Ruckig's Result style)."""

    OK = 0
    OK_DEADLINE = 1     # the deadline stopped stage 2; the best candidate visited so far is returned
    NO_FEASIBLE = -1    # no feasible, collision-free candidate: the emergency braking trajectory is returned
    ERROR_INPUT = -2    # non-finite ego state, weights or desired speed
    ERROR_OFF_PATH = -3  # the ego is farther than off_path_max_m from the reference path (or past its ends)
    ERROR_BUDGET = -4   # budget_ms <= 0 or not finite


class PlanResult:
    """Preallocated outputs of ``Planner.plan`` (create with ``Planner.new_result``).

    Timings [ms]: time_ms_generate = set-up (obstacle copy, start state, complexity, longitudinal profiles);
    anytime schedule (a budget): time_ms_stage1 = candidates + feasibility + J1 + heap, time_ms_stage2 = the
    stage-2 chunks (and the refinement); fused schedule (no budget): candidates, stage 1 and stage 2 run
    interleaved in one pass, all of it in time_ms_stage1, time_ms_stage2 = 0 (plus the refinement if on).
    """

    def __init__(self, n_steps: int) -> None:
        self.trajectory = np.zeros((n_steps, 8))
        """(n_steps, 8) [t, x, y, theta, v, a, kappa, yaw_rate]; step 1 is where the ego is one dt later."""
        self.frenet = np.zeros((n_steps, 6))
        """(n_steps, 6) [s, s_d, s_dd, d, d_d, d_dd] (time derivatives)."""
        self.phi = np.zeros(N_PHI)
        """(6,) stage-2 terms of the chosen trajectory (normalised), PHI_* order."""
        self.j1 = math.nan
        self.j2 = math.nan
        self.s_mto = math.nan
        self.ego_risk = math.nan
        self.obstacle_risk = math.nan
        self.min_clearance_m = math.inf
        self.max_abs_jerk = math.nan
        self.n_candidates = 0
        self.n_feasible = 0
        self.n_collision_free = 0
        self.n_evaluated = 0
        self.n_obstacles = 0
        self.j2_mean = math.nan
        self.j2_std = math.nan
        self.complexity = math.nan
        self.alpha_p = math.nan
        self.stop_s_m = math.nan
        """Stop position of this cycle's stopping candidates (goal end or behind a standing obstacle) [m]."""
        self.replanned = True
        self.emergency = False
        self.refine_gain = 0.0
        """J2 drop from the Euler-Lagrange backtracking refinement (0 when off or not accepted)."""
        self.time_ms_total = 0.0
        self.time_ms_generate = 0.0
        self.time_ms_stage1 = 0.0
        self.time_ms_stage2 = 0.0
        self.status = PlanStatus.ERROR_INPUT

    @property
    def ok(self) -> bool:
        """True for OK and OK_DEADLINE."""
        return self.status >= 0

    def cost_breakdown(self) -> dict:
        """phi, j1, j2, s_mto, risks as plain Python values (for JSON)."""
        return {"phi": [float(v) for v in self.phi], "j1": _num(self.j1), "j2": _num(self.j2),
                "s_mto": _num(self.s_mto), "ego_risk": _num(self.ego_risk),
                "obstacle_risk": _num(self.obstacle_risk), "min_clearance_m": _num(self.min_clearance_m),
                "max_abs_jerk": _num(self.max_abs_jerk)}


def _num(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


class Planner:
    """MHHTOF planner for one config; reuse it across cycles (and episodes, with ``reset``)."""

    def __init__(self, config: PlannerConfig, reference_path: ReferencePath, corridor: Corridor) -> None:
        if not isinstance(config, PlannerConfig):
            raise ValueError(f"config must be a PlannerConfig, got {type(config).__name__}")
        self.config = config
        prof = config.profile
        self.n_steps = n = config.n_steps
        self.n_lon_grid = config.n_t * (config.n_v + 1)                  # + 1 stop profile per T
        self.n_cap = self.n_lon_grid * config.n_d
        self._lon = np.zeros((self.n_lon_grid + 1, n, N_LON))             # + 1 row: emergency
        self._lon_info = np.zeros((self.n_lon_grid + 1, N_LON_INFO))
        self._cand_small = np.zeros((3, N_FIELDS, n))                     # fused: rows 0/1, emergency 2
        self._cand_full: np.ndarray | None = None                        # anytime: allocated on first use
        self._cand_info = np.zeros((self.n_cap, _cy.N_CI))
        self._order = np.zeros(self.n_cap, dtype=np.int64)
        self._ist = np.zeros(_cy.N_IST, dtype=np.int64)
        self._acc = np.zeros(_cy.N_ACC)
        self._start = np.zeros(6)
        self._meas = np.zeros(6)
        self._weights = np.zeros(N_PHI)
        self._phi = np.zeros(N_PHI)
        self._s2 = _cd.stage2_scratch(n)                                 # stage-2 scratch lanes
        self._vbuf = np.zeros(max(config.n_v, 1))
        self._dbuf = np.zeros(config.n_d)
        self._rbuf = np.zeros(N_REF_FIELDS)
        self._scalars = np.zeros(8)
        self._refine_scratch = np.zeros(6)
        self._prev_fren = np.zeros((n, 6))
        self._prev_xyv = np.zeros((n, 3))
        self._prev_ok = False
        self._prev_t = 0.0
        self._circle_offsets = np.array(prof.circle_offsets_m, dtype=np.float64)
        self._radius = float(prof.circle_radius_m)
        self._limits = np.zeros(N_LIMITS)
        self._limits[LIM_V_MAX] = prof.v_max_mps
        self._limits[LIM_A_MAX] = prof.a_max_mps2
        self._limits[LIM_J_MAX] = prof.j_max_mps3
        self._limits[LIM_KAPPA_MAX] = prof.kappa_max_per_m
        self._limits[LIM_YAW_MAX] = prof.yaw_rate_max_radps
        self._limits[LIM_HALF_WIDTH] = prof.half_width_m
        self._limits[LIM_LAT_TIME] = 0.0          # set per cycle (_lateral_mode)
        self._limits[LIM_HALF_LENGTH] = 0.0 if prof.disc else prof.half_length_m   # corridor footprint check
        self._limits[LIM_TURN_V_MIN] = config.low_speed_lateral_below_mps
        self._low_speed_lat = float(config.low_speed_lateral_below_mps) if prof.holonomic else 0.0
        self._prev_lat_time = False               # the previous plan's lateral derivatives are in time
        costs = config.costs
        self._mto_params = costs.mto_params(prof)
        self._dcmm_params = costs.dcmm_params(prof)
        self._risk_params = costs.risk_params(prof)
        self._prm = self._pack_params()
        self._alloc_obstacles(config.max_obstacles)
        self.set_reference(reference_path, corridor)

    # ---- setup ---------------------------------------------------------------------------------------
    def _pack_params(self) -> np.ndarray:
        c = self.config
        prof = c.profile
        costs = c.costs
        p = np.zeros(_cy.N_PRM)
        p[_cy.P_DT] = c.dt_s
        p[_cy.P_HORIZON] = (self.n_steps - 1) * c.dt_s
        p[_cy.P_T_MIN] = c.t_min_s
        p[_cy.P_N_T] = c.n_t
        p[_cy.P_N_V] = c.n_v
        p[_cy.P_N_D] = c.n_d
        p[_cy.P_V_MAX] = prof.v_max_mps
        p[_cy.P_A_MAX] = prof.a_max_mps2
        p[_cy.P_DELTA0] = c.lateral_spacing_m
        p[_cy.P_ALPHA_MAX] = c.alpha_p_max
        p[_cy.P_ALPHA_SLOPE] = c.alpha_p_slope
        p[_cy.P_CPLX_RADIUS] = c.complexity_radius_m
        p[_cy.P_CPLX_OBS_NORM] = c.complexity_obstacles_norm
        p[_cy.P_CPLX_KAPPA_NORM] = c.complexity_kappa_norm_per_m
        p[_cy.P_CPLX_LOOKAHEAD] = c.complexity_lookahead_m
        p[_cy.P_V_DESIRED] = prof.v_desired_mps
        p[_cy.P_USE_MTO] = 1.0 if c.use_mto else 0.0
        p[_cy.P_K_J] = costs.k_j
        p[_cy.P_K_T] = costs.k_t
        p[_cy.P_K_D] = costs.k_d
        p[_cy.P_K_V] = costs.k_v
        p[_cy.P_K_S] = costs.k_s
        p[_cy.P_W_MTO] = costs.w_mto
        p[_cy.P_BRAKE_DECEL] = c.emergency_decel
        p[_cy.P_STOP_S] = math.nan
        p[_cy.P_CONT_POS] = c.continuity_pos_m
        p[_cy.P_CONT_VEL] = c.continuity_vel_mps
        p[_cy.P_OFF_PATH] = c.off_path_max_m
        p[_cy.P_HALF_WIDTH] = prof.half_width_m
        p[_cy.P_RADIUS] = self._radius
        p[_cy.P_REACH] = ego_reach(self._circle_offsets, self._radius)
        p[_cy.P_HALF_LENGTH] = prof.half_length_m
        p[_cy.P_STOP_MARGIN] = c.stop_margin_m
        p[_cy.P_LAT_TIME] = 0.0
        p[_cy.P_J_MAX] = prof.j_max_mps3
        return p

    def _alloc_obstacles(self, capacity: int) -> None:
        n = self.n_steps
        self._obs_state = np.zeros((capacity, n, 4))
        self._obs_cov = np.zeros((capacity, n, 3))
        self._obs_geom = np.zeros((capacity, 3))
        self._obs_valid = np.zeros((capacity, n), dtype=np.uint8)
        self._obs_type = np.zeros(capacity, dtype=np.int64)
        self._obs_bound = np.zeros(capacity)
        self._obs_cache = np.zeros((capacity, n, N_OBS_CACHE))     # cost_dcmm.prepare_obstacles, per cycle
        self._obs_lanes = _cd.obstacle_lanes(capacity, n)            # the same, padded lanes per obstacle

    def set_reference(self, reference_path: ReferencePath, corridor: Corridor) -> None:
        """Switch to a new reference path and corridor (forgets the previous trajectory)."""
        if not isinstance(reference_path, ReferencePath):
            raise ValueError(f"reference_path must be a ReferencePath, got {type(reference_path).__name__}")
        if not isinstance(corridor, Corridor):
            raise ValueError(f"corridor must be a Corridor, got {type(corridor).__name__}")
        if corridor.reference_path is not reference_path and not (
                corridor.reference_path.n_points == reference_path.n_points
                and np.array_equal(corridor.reference_path.x, reference_path.x)
                and np.array_equal(corridor.reference_path.y, reference_path.y)):
            raise ValueError("corridor must be defined on the same reference_path")
        self.reference_path = reference_path
        self.corridor = corridor
        self._ref = np.ascontiguousarray(corridor.kernel_array())
        self._ds = float(reference_path.ds_m)
        self.reset()

    def reset(self) -> None:
        """New episode: forget the previous chosen trajectory (the next cycle replans from the measurement)."""
        self._prev_ok = False
        self._prev_t = 0.0
        self._prev_lat_time = False

    def _lateral_mode(self) -> None:
        """Choose this cycle's lateral mode and express the start's lateral derivatives in it.

        d(t) (low-speed lateral mode) when the profile is holonomic and the start speed along the path is below
        config.low_speed_lateral_below_mps, else d(s) (SPEC §3). start[FS_D_P], start[FS_D_PP] hold
        (d', d'') in arc length, or (d_dot, d_ddot) in time when the start was continued from a d(t) plan; they
        are converted with d_dot = d' s_dot, d_ddot = d'' s_dot^2 + d' s_ddot (and back). Scalars only.
        """
        st = self._start
        sd = float(st[FS_S_D])
        sdd = float(st[FS_S_DD])
        now_time = self._low_speed_lat > 0.0 and sd < self._low_speed_lat
        was_time = self._prev_lat_time and not bool(self._ist[_cy.I_REPLANNED])
        if now_time and not was_time:
            dp = float(st[FS_D_P])
            dpp = float(st[FS_D_PP])
            st[FS_D_P] = dp * sd
            st[FS_D_PP] = dpp * sd * sd + dp * sdd
        elif was_time and not now_time:
            dd = float(st[FS_D_P])
            ddd = float(st[FS_D_PP])
            dp = dd / sd                       # sd >= low_speed_lateral_below_mps > 0 here
            st[FS_D_P] = dp
            st[FS_D_PP] = (ddd - dp * sdd) / (sd * sd)
        flag = 1.0 if now_time else 0.0
        self._limits[LIM_LAT_TIME] = flag
        self._prm[_cy.P_LAT_TIME] = flag

    def new_result(self) -> PlanResult:
        """A preallocated result for ``plan``."""
        return PlanResult(self.n_steps)

    # ---- the cycle -------------------------------------------------------------------------------------
    def plan(self, ego: EgoState, obstacles: ObstacleSet, weights: np.ndarray, result: PlanResult,
             t_s: float | None = None, budget_ms: float | None = None, v_desired_mps: float | None = None,
             stop_s_m: float | None = None) -> PlanStatus:
        """Plan one cycle into ``result``; returns (and stores in result.status) the PlanStatus.

        ego: measured state; obstacles: predictions (n_steps >= config.n_steps; missing steps are absent);
        weights: (6,) lambda [AE, JM, VO, OPP, RFP, SC] (>= 0; a zero skips the term); t_s: time of this
        cycle [s] for start-state continuity (None = previous cycle + dt); budget_ms: stage-2 budget
        (None = config.budget_ms; None there = evaluate all); v_desired_mps: None = profile default;
        stop_s_m: a fixed stop position on the path (e.g. the goal's end) that adds stopping candidates.
        """
        t0 = time.perf_counter_ns()
        cfg = self.config
        if not isinstance(ego, EgoState):
            raise ValueError(f"ego must be an EgoState, got {type(ego).__name__}")
        if not isinstance(obstacles, ObstacleSet):
            raise ValueError(f"obstacles must be an ObstacleSet, got {type(obstacles).__name__}")
        if not isinstance(result, PlanResult):
            raise ValueError(f"result must be a PlanResult (Planner.new_result), got {type(result).__name__}")
        if result.trajectory.shape != (self.n_steps, 8) or result.frenet.shape != (self.n_steps, 6):
            # the kernels write n_steps rows without bounds checks: a smaller result would be overrun
            raise ValueError(f"result must come from this planner's new_result (n_steps = {self.n_steps}), got "
                             f"trajectory {result.trajectory.shape}")
        for name, value in (("t_s", t_s), ("budget_ms", budget_ms), ("v_desired_mps", v_desired_mps),
                            ("stop_s_m", stop_s_m)):
            if value is not None and (isinstance(value, bool) or not isinstance(value, numbers.Real)):
                raise ValueError(f"{name} must be a number or None, got {type(value).__name__}")
        if len(obstacles) and abs(obstacles.dt_s - cfg.dt_s) > 1e-9:
            raise ValueError(f"obstacles.dt_s ({obstacles.dt_s}) must equal the planner's dt_s ({cfg.dt_s}): "
                             "resample the predictions to the planner's steps")
        w = self._weights
        try:
            w_in = np.asarray(weights, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError("weights must be 6 numbers [AE, JM, VO, OPP, RFP, SC]") from None
        if w_in.shape != (N_PHI,):
            raise ValueError(f"weights must have shape (6,) [AE, JM, VO, OPP, RFP, SC], got {w_in.shape}")
        budget = cfg.budget_ms if budget_ms is None else budget_ms
        if budget is not None and not (math.isfinite(budget) and budget > 0):
            return self._fail(result, PlanStatus.ERROR_BUDGET, t0)
        w[:] = w_in
        if not (np.isfinite(w).all() and (w >= 0.0).all()):
            return self._fail(result, PlanStatus.ERROR_INPUT, t0)
        m = self._meas
        try:
            m[0] = ego.x_m
            m[1] = ego.y_m
            m[2] = ego.theta_rad
            m[3] = ego.v_mps
            m[4] = ego.a_mps2
            m[5] = ego.yaw_rate_radps
        except (TypeError, ValueError):
            return self._fail(result, PlanStatus.ERROR_INPUT, t0)
        if not np.isfinite(m).all():
            return self._fail(result, PlanStatus.ERROR_INPUT, t0)
        v_des = cfg.profile.v_desired_mps if v_desired_mps is None else float(v_desired_mps)
        if not math.isfinite(v_des):
            return self._fail(result, PlanStatus.ERROR_INPUT, t0)
        v_des = min(max(v_des, 0.0), cfg.profile.v_max_mps)
        prm = self._prm
        prm[_cy.P_V_DESIRED] = v_des
        self._mto_params[MTO_V_DESIRED] = v_des
        prm[_cy.P_STOP_S] = math.nan if stop_s_m is None or not math.isfinite(float(stop_s_m)) else float(stop_s_m)
        if t_s is None:
            t_now = self._prev_t + cfg.dt_s if self._prev_ok else 0.0
        else:
            t_now = float(t_s)
            if not math.isfinite(t_now):
                return self._fail(result, PlanStatus.ERROR_INPUT, t0)
        elapsed = (t_now - self._prev_t) / cfg.dt_s

        if len(obstacles) > self._obs_state.shape[0]:
            self._alloc_obstacles(max(len(obstacles), 2 * self._obs_state.shape[0]))
        n_obs = _pp.load_obstacles(obstacles.states, obstacles.cov, obstacles.geom, obstacles.valid,
                                   obstacles.types, m[0], m[1], cfg.obstacle_range_m, self.n_steps,
                                   self._obs_state, self._obs_cov, self._obs_geom, self._obs_valid,
                                   self._obs_type, self._obs_bound)
        _cd.prepare_obstacles(self._obs_state, self._obs_cov, self._obs_geom, self._obs_valid, n_obs, self._obs_cache,
                              self._obs_lanes)
        ist = self._ist
        acc = self._acc
        code = _pp.prepare(self._ref, self._ds, m, self._prev_fren, self._prev_xyv, self._prev_ok, elapsed,
                           self._obs_state, self._obs_valid, self._obs_geom, n_obs, prm, self._start, self._lon,
                           self._lon_info, self._vbuf, self._rbuf, ist, acc)
        if code != _cy.STATUS_OK:
            return self._fail(result, PlanStatus.ERROR_OFF_PATH, t0)
        self._lateral_mode()
        t1 = time.perf_counter_ns()
        deadline_hit = False
        if budget is None:
            cand = self._cand_small
            _cy.fused_cycle(self._ref, self._ds, self._start, prm, self._limits, self._lon, self._lon_info, cand,
                            self._cand_info, self._obs_state, self._obs_cov, self._obs_geom, self._obs_valid,
                            self._obs_cache, self._obs_lanes, self._s2, n_obs,
                            self._circle_offsets, w, self._mto_params, self._dcmm_params, self._dbuf, self._rbuf,
                            self._phi, ist, acc)
            t2 = t3 = time.perf_counter_ns()
        else:
            deadline = t0 + int(budget * 1e6)
            cand = self._cand_full
            if cand is None:
                cand = self._cand_full = np.zeros((self.n_cap + 1, N_FIELDS, self.n_steps))
            _cy.stage1_all(self._ref, self._ds, self._start, prm, self._limits, self._lon, self._lon_info, cand,
                           self._cand_info, self._order, self._obs_state, self._obs_cov, self._obs_geom,
                           self._obs_valid, n_obs, self._mto_params, self._dbuf, self._rbuf, ist, acc, True)
            t2 = time.perf_counter_ns()
            chunk = cfg.stage2_chunk
            while True:
                left = _cy.stage2_chunk(chunk, cand, self._cand_info, self._order, prm, self._obs_state,
                                        self._obs_geom, self._obs_valid, self._obs_cache,
                                        self._obs_lanes, self._s2, n_obs, self._circle_offsets, w,
                                        self._dcmm_params, self._phi, ist, acc)
                if left == 0:
                    break
                if time.perf_counter_ns() >= deadline:
                    deadline_hit = True
                    break
            t3 = time.perf_counter_ns()
        refine_gain = 0.0
        if cfg.refine_steps > 0 and ist[_cy.I_BEST] >= 0:
            best_row = int(ist[_cy.I_BEST_ROW])
            spare_a, spare_b = (0, 1) if budget is None else (cand.shape[0] - 1, best_row)
            refine_gain = _rf.refine(cfg.refine_steps, self._ref, self._ds, self._start, prm, self._limits,
                                     self._lon, self._lon_info, cand, self._cand_info, spare_a, spare_b,
                                     self._obs_state, self._obs_cov, self._obs_geom, self._obs_valid,
                                     self._obs_cache, self._obs_lanes, self._s2, n_obs,
                                     self._circle_offsets, w,
                                     self._mto_params,
                                     self._dcmm_params, self._rbuf, self._phi, ist, acc, self._refine_scratch)
            t3 = time.perf_counter_ns()
        finite = _cy.finalize(self._ref, self._ds, self._start, prm, self._limits, self._lon, self._lon_info,
                              cand, cand.shape[0] - 1, self._obs_state, self._obs_cov, self._obs_cache,
                              self._obs_lanes, self._s2, self._obs_geom, self._obs_valid, self._obs_type, n_obs,
                              self._circle_offsets, w, self._dcmm_params,
                              self._risk_params, self._rbuf, self._phi, ist, acc, result.trajectory,
                              result.frenet, self._prev_fren, self._prev_xyv, self._scalars)
        sc = self._scalars
        emergency = sc[7] != 0.0
        if not finite:
            return self._fail(result, PlanStatus.ERROR_INPUT, t0)
        if emergency:
            status = PlanStatus.NO_FEASIBLE
        else:
            status = PlanStatus.OK_DEADLINE if deadline_hit else PlanStatus.OK
        self._prev_ok = True
        self._prev_t = t_now
        lat_time = self._prm[_cy.P_LAT_TIME] != 0.0
        if lat_time:
            # d(t) plan: continue from its time derivatives (finalize stored the slope d', undefined at rest)
            self._prev_fren[:, 4:6] = result.frenet[:, 4:6]
        self._prev_lat_time = lat_time
        result.phi[:] = acc[_cy.A_PHI:_cy.A_PHI + N_PHI]
        result.j1 = float(sc[0])
        result.j2 = float(sc[1])
        result.s_mto = float(sc[2])
        result.ego_risk = float(sc[3])
        result.obstacle_risk = float(sc[4])
        result.min_clearance_m = float(sc[5])
        result.max_abs_jerk = float(sc[6])
        result.emergency = emergency
        result.refine_gain = float(refine_gain)
        result.n_candidates = int(ist[_cy.I_N_CAND])
        result.n_feasible = int(ist[_cy.I_N_FEAS])
        result.n_collision_free = int(ist[_cy.I_N_FREE])
        result.n_evaluated = int(ist[_cy.I_N_EVAL])
        result.n_obstacles = int(n_obs)
        nf = result.n_collision_free
        if nf > 0:
            mean = acc[_cy.A_SUM_J2] / nf
            result.j2_mean = float(mean)
            result.j2_std = float(math.sqrt(max(acc[_cy.A_SUM_J2SQ] / nf - mean * mean, 0.0)))
        else:
            result.j2_mean = math.nan
            result.j2_std = math.nan
        result.complexity = float(acc[_cy.A_COMPLEXITY])
        result.alpha_p = float(acc[_cy.A_ALPHA])
        result.stop_s_m = float(acc[_cy.A_STOP_S])
        result.replanned = bool(ist[_cy.I_REPLANNED])
        t4 = time.perf_counter_ns()
        result.time_ms_generate = (t1 - t0) * 1e-6
        result.time_ms_stage1 = (t2 - t1) * 1e-6
        result.time_ms_stage2 = (t3 - t2) * 1e-6
        result.time_ms_total = (t4 - t0) * 1e-6
        result.status = status
        return status

    def _fail(self, result: PlanResult, status: PlanStatus, t0: int) -> PlanStatus:
        """Error statuses: zeroed trajectory, NaN costs, continuity forgotten."""
        self._prev_ok = False
        result.trajectory[:] = 0.0
        result.frenet[:] = 0.0
        result.phi[:] = 0.0
        result.j1 = result.j2 = result.s_mto = math.nan
        result.ego_risk = result.obstacle_risk = math.nan
        result.min_clearance_m = math.inf
        result.max_abs_jerk = math.nan
        result.n_candidates = result.n_feasible = result.n_collision_free = result.n_evaluated = 0
        result.j2_mean = result.j2_std = math.nan
        result.replanned = True
        result.emergency = False
        result.refine_gain = 0.0
        result.stop_s_m = math.nan
        result.time_ms_generate = result.time_ms_stage1 = result.time_ms_stage2 = 0.0
        result.time_ms_total = (time.perf_counter_ns() - t0) * 1e-6
        result.status = status
        return status


__all__ = ["Planner", "PlanResult", "PlanStatus"]
