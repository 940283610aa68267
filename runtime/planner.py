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
  check places the footprint's corners (rectangle: +-half_length along the heading, +-half_width across,
  dtheta = heading relative to the path, plus the bend's bulge on the outer side; disc: the radius) and checks
  each against the edge at its own arc length (front corners: the edge half a length ahead, rear: behind,
  side middles: at the reference point), which for dtheta = 0 and constant edges is SPEC §2's "edges minus the
  ego half-width"; it is widened to the start footprint when the ego starts outside
  (feasibility.corridor_corners_ok);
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
- A walker may walk back (config.back_step_mps, the pedestrian 0.45 m/s; SPEC §3 samples forward motion only):
  its start keeps a negative s_dot (prepare.start_state clamps it to 0 for every other profile), and when no
  forward candidate within the physical limits keeps clear the emergency pass tries a back-step profile
  (kernels/emergency.py). With a personal space (config.person_clearance_m > 0) the least-harm answer prefers
  candidates that only enter the personal space to those that touch anything, the farthest first
  (kernels/emergency.py).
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
from mhhtof.runtime.kernels import emergency as _em
from mhhtof.runtime.kernels import prepare as _pp
from mhhtof.runtime.kernels import refine as _rf
from mhhtof.runtime.kernels.candidates import LI_ARC, N_LON, N_LON_INFO
from mhhtof.runtime.kernels.collision import ego_reach
from mhhtof.runtime.kernels.cost_mto import MTO_V_DESIRED
from mhhtof.runtime.kernels.feasibility import (LIM_A_LAT_MAX, LIM_A_MAX, LIM_J_MAX, LIM_LAT_TIME, LIM_V_MAX,
                                                LIM_YAW_MAX, limits_vector)
from mhhtof.runtime.kernels.layout import FS_D, FS_D_P, FS_D_PP, FS_S_D, FS_S_DD
from mhhtof.runtime.kernels.layout import N_FIELDS, N_OBS_CACHE, N_PHI, N_REF_FIELDS
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ReferencePath


#: Longest stage-1 chunk [profiles] between two clock reads (anytime schedule).
_STAGE1_CHUNK_MAX = 32
#: Stage-2 visits of the first chunk of a planner that has not measured its cost yet.
_STAGE2_FIRST_CHUNK = 8
#: Longest emergency chunk [profiles] between two clock reads: a profile is n_d candidates, each collision-checked
#: and, while none is collision-free, scored for the harm of its contacts (up to ~0.5 ms at 25 offsets and 30
#: obstacles).
_EMERGENCY_CHUNK_MAX = 4
#: The normal cycle's counters, kept while the emergency pass runs.
_COMFORT_COUNTS = (_cy.I_N_CAND, _cy.I_N_FEAS, _cy.I_N_FREE, _cy.I_N_EVAL)


class PlanStatus(IntEnum):
    """Outcome of one cycle (negative = error; Ruckig's Result style)."""

    OK = 0
    OK_DEADLINE = 1     # the deadline stopped stage 2; the best candidate visited so far is returned
    EMERGENCY_BRAKE = 2    # no comfort candidate was collision-free; a braking one within the physical limits is
    EMERGENCY_EVASIVE = 3  # the same, but it swerves (or speeds up to get away from traffic behind)
    LEAST_HARM = 4      # every candidate within the physical limits touches an obstacle: the latest, least
    #                     harmful contact (kernels/emergency.py)
    NO_FEASIBLE = -1    # not even a physical-limit candidate is feasible: the braking trajectory is returned
    ERROR_INPUT = -2    # non-finite ego state, weights or desired speed
    ERROR_OFF_PATH = -3  # the ego is farther than off_path_max_m from the reference path (or past its ends)
    ERROR_BUDGET = -4   # budget_ms <= 0 or not finite


class PlanResult:
    """Preallocated outputs of ``Planner.plan`` (create with ``Planner.new_result``).

    Timings [ms]: time_ms_generate = set-up (obstacle copy, start state, complexity, longitudinal profiles);
    anytime schedule (a budget): time_ms_stage1 = candidates + feasibility + J1 + heap, time_ms_stage2 = the
    stage-2 chunks (and the emergency pass and the refinement when they run); fused schedule (no budget):
    candidates, stage 1 and stage 2 run interleaved in one pass, all of it in time_ms_stage1, time_ms_stage2 = 0
    (plus the emergency pass and the refinement when they run).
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
        """True when the trajectory is not a comfort one: an emergency answer or the NO_FEASIBLE braking."""
        self.deadline_hit = False
        """True when the budget cut stage 1, stage 2 or the emergency pass short (OK_DEADLINE is the comfort
        case of it; an emergency answer keeps its own status)."""
        self.v_cap_mps = math.inf
        """Following speed cap of this cycle [m/s] (inf: none limited the desired speed)."""
        self.n_emergency_candidates = 0
        """Candidates of the physical-limit cluster (0 when it was not needed)."""
        self.n_emergency_feasible = 0
        self.refine_gain = 0.0
        """J2 drop from the Euler-Lagrange backtracking refinement (0 when off or not accepted)."""
        self.time_ms_total = 0.0
        self.time_ms_generate = 0.0
        self.time_ms_stage1 = 0.0
        self.time_ms_stage2 = 0.0
        self.status = PlanStatus.ERROR_INPUT

    @property
    def ok(self) -> bool:
        """True for OK and OK_DEADLINE: a comfort trajectory that touches no obstacle."""
        return self.status == PlanStatus.OK or self.status == PlanStatus.OK_DEADLINE

    @property
    def has_answer(self) -> bool:
        """True when the planner returned a trajectory it chose (OK, OK_DEADLINE or an emergency answer)."""
        return self.status >= 0

    def cost_breakdown(self) -> dict:
        """phi, j1, j2, s_mto, risks as plain Python values (for JSON)."""
        return {"phi": [float(v) for v in self.phi], "j1": _num(self.j1), "j2": _num(self.j2),
                "s_mto": _num(self.s_mto), "ego_risk": _num(self.ego_risk),
                "obstacle_risk": _num(self.obstacle_risk), "min_clearance_m": _num(self.min_clearance_m),
                "max_abs_jerk": _num(self.max_abs_jerk)}


def _running_average(average: float, measured: float) -> float:
    """The budget's cost model: 0.7 average + 0.3 measured, the measurement capped at twice the average, so that one
    cycle the OS preempted raises an estimate by 30 % at most; uncapped, one 5 ms preemption of the copy-out had
    the next cycles keep back 1.5 x 1.5 ms for theirs, a 2 ms budget's whole stage 1 and 2. A machine that really
    became slower is followed at x1.3 per cycle. The first measurement (average <= 0: never measured) is taken as
    it is, and so is one below a quarter of the average: the average held an outlier (a first call that loaded
    or compiled a kernel measures seconds, and decaying at 0.7 per cycle that took ~25 cycles to leave)."""
    if average <= 0.0 or measured < 0.25 * average:
        return float(measured)
    return 0.7 * average + 0.3 * min(float(measured), 2.0 * average)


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
        # + 3 rows: the emergency braking and back-step profiles (kernels/emergency.py), and the last row, the
        # scratch row of finalize and the refinement
        self._lon = np.zeros((self.n_lon_grid + 3, n, N_LON))
        self._lon_info = np.zeros((self.n_lon_grid + 3, N_LON_INFO))
        self._cand_small = np.zeros((3, N_FIELDS, n))                     # fused: rows 0/1, emergency 2
        self._cand_full: np.ndarray | None = None                        # anytime: see _anytime_rows
        self._cand_info = np.zeros((self.n_cap + 2 * config.n_d, _cy.N_CI))  # + the braking and back-step profiles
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
        self._limits = limits_vector(prof.v_max_mps, prof.a_max_mps2, prof.j_max_mps3, prof.kappa_max_per_m,
                                     prof.yaw_rate_max_radps, prof.half_width_m, a_lat_max=prof.a_lat_max_mps2,
                                     half_length=0.0 if prof.disc else prof.half_length_m,
                                     turn_v_min=config.low_speed_lateral_below_mps)   # LIM_LAT_TIME per cycle
        # the physical limits of the emergency answers (profiles.py), per cycle the same start relaxation
        self._limits_phys = self._limits.copy()
        self._limits_phys[LIM_A_MAX] = prof.a_max_phys_mps2
        self._limits_phys[LIM_J_MAX] = prof.j_max_phys_mps3
        self._limits_phys[LIM_YAW_MAX] = prof.yaw_rate_max_phys_radps
        self._limits_phys[LIM_A_LAT_MAX] = prof.a_lat_max_phys_mps2
        self._low_speed_lat = float(config.low_speed_lateral_below_mps) if prof.holonomic else 0.0
        self._prev_lat_time = False               # the previous plan's lateral derivatives are in time
        # the budget's cost model (anytime schedule): running averages of this planner's measured costs [ns]
        self._est_profile_ns = 0.0                # stage 1, per profile
        self._est_visit_ns = 0.0                  # stage 2, per visit
        self._est_finalize_ns = 100_000.0         # the copy-out
        self._est_emergency_ns = 0.0              # the emergency pass's minimum (set-up, braking profile, answer)
        self._est_emergency_profile_ns = 0.0      # the emergency pass, per grid profile
        self._setup_ns = 0.0                      # this cycle's checks and set-up (plan's entry to stage 1)
        self._em_state = np.zeros(_em.N_EM)       # the emergency pass's state between its chunks
        self._orders: dict[int, np.ndarray] = {}
        self._n_profiles_used = 0
        self._n_emergency = (0, 0)
        self._v_des = 0.0
        self._stop_s = math.nan
        self._v_limit = config.profile.v_max_mps
        self._elapsed = 0.0
        costs = config.costs
        self._mto_params = costs.mto_params(prof)
        self._dcmm_params = costs.dcmm_params(prof)
        self._risk_params = costs.risk_params(prof)
        self._prm = self._pack_params()
        self._prm_phys = self._prm.copy()
        self._prm_phys[_cy.P_A_MAX] = prof.a_max_phys_mps2
        self._prm_phys[_cy.P_J_MAX] = prof.j_max_phys_mps3
        self._prm_phys[_cy.P_BRAKE_DECEL] = prof.a_max_phys_mps2
        self._alloc_obstacles(config.max_obstacles)
        if config.budget_ms is not None:
            self._cand_full = self._anytime_rows()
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
        # the speed caps plan with a share of the comfort braking and count the jerk-limited ramp to it (a / 2j)
        # as reaction time, so a comfort candidate can still follow them
        p[_cy.P_FOLLOW_DECEL] = c.follow_decel_share * prof.a_max_mps2 if c.follow_speed_cap else 0.0
        p[_cy.P_FOLLOW_LEAD_DECEL] = c.follow_lead_decel
        p[_cy.P_FOLLOW_REACTION] = c.follow_reaction_s + prof.a_max_mps2 / (2.0 * prof.j_max_mps3)
        p[_cy.P_FOLLOW_PASS_ROOM] = c.follow_pass_room
        p[_cy.P_A_PHYS] = prof.a_max_phys_mps2
        p[_cy.P_OBS_INTERACTION] = c.obstacle_interaction_m
        p[_cy.P_PERSON_MARGIN] = c.person_clearance_m
        p[_cy.P_BACK_STEP] = c.back_step_mps if prof.holonomic else 0.0
        p[_cy.P_CURVE_A_LAT] = c.curve_speed_share * prof.a_lat_max_mps2
        p[_cy.P_V_TOP] = prof.v_max_mps
        p[_cy.P_V_LIMIT] = prof.v_max_mps
        p[_cy.P_V_FOLLOW_TOP] = math.inf
        return p

    def _anytime_rows(self) -> np.ndarray:
        """The anytime schedule's candidate rows, (n_cap + 1, N_FIELDS, n_steps) float64 (64 MB at 10,000
        candidates), every page written once here. A zeroed array is only mapped on first touch, and NumPy asks
        for transparent huge pages for large arrays: a stage 1 cut by the budget reaches new rows now and then,
        and each first touch zeroed (and could compact memory for) a 2 MB page inside a budgeted cycle, up to
        30 ms (issue 8: 10,000 candidates under 2 ms, p99 17 ms). Allocated in the constructor when the config
        has a budget, else by the first budgeted plan (that one call is not bounded)."""
        rows = np.empty((self.n_cap + 1, N_FIELDS, self.n_steps))
        rows.fill(0.0)
        return rows

    def _alloc_obstacles(self, capacity: int) -> None:
        n = self.n_steps
        self._obs_state = np.zeros((capacity, n, 4))
        self._obs_cov = np.zeros((capacity, n, 3))
        self._obs_geom = np.zeros((capacity, 3))
        self._obs_valid = np.zeros((capacity, n), dtype=np.uint8)
        self._obs_type = np.zeros(capacity, dtype=np.int64)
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
        # the edges the footprint's front and rear corners see, half a length ahead and behind (R_D_*_AHEAD,
        # feasibility.corridor_corners_ok); a disc has no corners
        reach = 0.0 if self.config.profile.disc else self.config.profile.half_length_m
        self._ref = np.ascontiguousarray(corridor.kernel_array(reach_m=reach))
        self._ds = float(reference_path.ds_m)
        self.reset()

    def reset(self) -> None:
        """New episode: forget the previous chosen trajectory (the next cycle replans from the measurement)."""
        self._prev_ok = False
        self._prev_t = 0.0
        self._prev_lat_time = False
        self._backing = False    # the chosen plans walk back (a back-step answer and the plans that carry it on)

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
             stop_s_m: float | None = None, v_limit_mps: float | None = None) -> PlanStatus:
        """Plan one cycle into ``result``; returns (and stores in result.status) the PlanStatus.

        ego: measured state; obstacles: predictions (n_steps >= config.n_steps; missing steps are absent);
        weights: (6,) lambda [AE, JM, VO, OPP, RFP, SC] (>= 0; a zero skips the term); t_s: time of this
        cycle [s] for start-state continuity (None = previous cycle + dt); budget_ms: the time budget of the
        whole call, from its entry to its return (None = config.budget_ms; None there = no deadline, every
        candidate evaluated); v_desired_mps: None = profile default; stop_s_m: a stop position on the path [m]
        (e.g. where to wait in the goal region): it adds stopping candidates and caps the speed as a standing
        car there would (prepare.follow_speed_cap); None = none; v_limit_mps: a speed limit of this cycle [m/s]
        (a goal's speed top, a lanelet's limit): the grid's end speeds and the desired speed stay at or below it
        (the feasibility limit stays v_max; a faster start brakes towards it); None = v_max.

        The budget bounds everything ``plan`` does: input checks, obstacle copy and set-up, stage 1 (in chunks
        of profiles, in a spread order, until its share of the budget, config.stage1_budget_share, is spent:
        the cluster shrinks), stage 2 (in chunks in J1 order), the emergency answers, the refinement and the
        copy-out. The chunks are sized from this planner's measured costs so the last one ends before the
        deadline less the time the copy-out is expected to take; while nothing is collision-free, stage 2 also
        keeps back the emergency pass's minimum (its set-up and braking profile), and the emergency pass runs in
        chunks of profiles against the same deadline. The minimum work is one profile of stage 1 and one
        stage-2 visit (and, when nothing is collision-free, the emergency braking profile): a budget smaller
        than that is overrun by it. result.deadline_hit says whether the deadline cut any stage short. A
        planner whose config has no budget_ms allocates the anytime rows on its first budgeted call, which is
        not bounded (``_anytime_rows``; ``runtime.warmup`` makes such a call).
        """
        t0 = time.perf_counter_ns()
        status, budget, t_now = self._validate(ego, obstacles, weights, result, t_s, budget_ms, v_desired_mps,
                                               stop_s_m, v_limit_mps)
        if status is not None:
            return self._fail(result, status, t0)
        n_obs = self._load(obstacles)
        if n_obs < 0:
            return self._fail(result, PlanStatus.ERROR_OFF_PATH, t0)
        t1 = time.perf_counter_ns()
        self._setup_ns = float(t1 - t0)
        deadline = None if budget is None else t0 + int(budget * 1e6)
        cand, deadline_hit, kind, refine_gain, t2 = self._schedule(n_obs, deadline, t1)
        t3 = time.perf_counter_ns()
        status = self._copy_out(result, cand, n_obs, deadline_hit, kind, refine_gain, t_now)
        t4 = time.perf_counter_ns()
        self._est_finalize_ns = _running_average(self._est_finalize_ns, t4 - t3)
        result.time_ms_generate = (t1 - t0) * 1e-6
        result.time_ms_stage1 = (t2 - t1) * 1e-6
        result.time_ms_stage2 = (t3 - t2) * 1e-6
        result.time_ms_total = (t4 - t0) * 1e-6
        return status

    def _validate(self, ego, obstacles, weights, result, t_s, budget_ms, v_desired_mps, stop_s_m, v_limit_mps):
        """Check the inputs (ValueError for the wrong kinds of argument) and copy them into the cycle's buffers.

        Returns (status, budget_ms, t_now): status None when the cycle can go on, else the error status.
        """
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
                            ("stop_s_m", stop_s_m), ("v_limit_mps", v_limit_mps)):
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
            return PlanStatus.ERROR_BUDGET, None, 0.0
        w[:] = w_in
        if not (np.isfinite(w).all() and (w >= 0.0).all()):
            return PlanStatus.ERROR_INPUT, None, 0.0
        m = self._meas
        try:
            m[0] = ego.x_m
            m[1] = ego.y_m
            m[2] = ego.theta_rad
            m[3] = ego.v_mps
            m[4] = ego.a_mps2
            m[5] = ego.yaw_rate_radps
        except (TypeError, ValueError):
            return PlanStatus.ERROR_INPUT, None, 0.0
        if not np.isfinite(m).all():
            return PlanStatus.ERROR_INPUT, None, 0.0
        v_des = cfg.profile.v_desired_mps if v_desired_mps is None else float(v_desired_mps)
        if not math.isfinite(v_des):
            return PlanStatus.ERROR_INPUT, None, 0.0
        v_lim = cfg.profile.v_max_mps if v_limit_mps is None else float(v_limit_mps)
        if not (v_lim >= 0.0):                                   # NaN or negative
            return PlanStatus.ERROR_INPUT, None, 0.0
        self._v_limit = min(v_lim, cfg.profile.v_max_mps)
        self._v_des = min(max(v_des, 0.0), self._v_limit)
        self._stop_s = math.nan if stop_s_m is None or not math.isfinite(float(stop_s_m)) else float(stop_s_m)
        if t_s is None:
            t_now = self._prev_t + cfg.dt_s if self._prev_ok else 0.0
        else:
            t_now = float(t_s)
            if not math.isfinite(t_now):
                return PlanStatus.ERROR_INPUT, None, 0.0
        self._elapsed = (t_now - self._prev_t) / cfg.dt_s
        return None, budget, t_now

    def _load(self, obstacles: ObstacleSet) -> int:
        """Obstacles into the buffers, start state, set-up of the cycle (prepare), lateral mode and this
        cycle's limits; returns n_obs, or -1 when the ego is off the path."""
        prm = self._prm
        m = self._meas
        prm[_cy.P_V_DESIRED] = self._v_des
        prm[_cy.P_STOP_S] = self._stop_s
        prm[_cy.P_V_LIMIT] = self._v_limit
        if len(obstacles) > self._obs_state.shape[0]:
            self._alloc_obstacles(max(len(obstacles), 2 * self._obs_state.shape[0]))
        n_obs = _pp.load_obstacles(obstacles.states, obstacles.cov, obstacles.geom, obstacles.valid,
                                   obstacles.types, m, prm, self.n_steps, self._obs_state, self._obs_cov,
                                   self._obs_geom, self._obs_valid, self._obs_type)
        _cd.prepare_obstacles(self._obs_state, self._obs_cov, self._obs_geom, self._obs_valid, n_obs, self._obs_cache,
                              self._obs_lanes)
        prm[_cy.P_KEEP_BACK] = 1.0 if self._backing else 0.0
        code = _pp.prepare(self._ref, self._ds, m, self._prev_fren, self._prev_xyv, self._prev_ok, self._elapsed,
                           self._obs_state, self._obs_valid, self._obs_geom, n_obs, prm, self._start, self._lon,
                           self._lon_info, self._vbuf, self._rbuf, self._ist, self._acc)
        if code != _cy.STATUS_OK:
            return -1
        # prepare may have lowered the desired speed (the following cap): the MTO terrain force reads it too
        self._mto_params[MTO_V_DESIRED] = prm[_cy.P_V_DESIRED]
        self._lateral_mode()
        # an ego that starts beyond the speed or acceleration limit may stay as far beyond it as it starts while
        # it returns (feasibility.py); the physical set shares the cycle's mode and the relaxation
        prof = self.config.profile
        st = self._start
        v0 = max(float(m[3]), float(st[FS_S_D]))
        a0 = max(abs(float(m[4])), abs(float(st[FS_S_DD])))
        lim = self._limits
        phys = self._limits_phys
        lim[LIM_V_MAX] = phys[LIM_V_MAX] = max(prof.v_max_mps, v0)
        lim[LIM_A_MAX] = max(prof.a_max_mps2, a0)
        phys[LIM_A_MAX] = max(prof.a_max_phys_mps2, a0)
        phys[LIM_LAT_TIME] = lim[LIM_LAT_TIME]
        return n_obs

    def _schedule(self, n_obs: int, deadline: int | None, t1: int):
        """Run the cycle: fused (no deadline) or anytime stage 1 + stage 2 in chunks against the deadline, then
        the emergency answers when nothing was collision-free, then the refinement.

        Returns (cand buffer of the chosen row, deadline_hit, emergency kind, refine gain, t2 = end of stage 1).
        """
        cfg = self.config
        prm = self._prm
        ist = self._ist
        acc = self._acc
        w = self._weights
        deadline_hit = False
        if deadline is None:
            cand = self._cand_small
            _cy.fused_cycle(self._ref, self._ds, self._start, prm, self._limits, self._lon, self._lon_info, cand,
                            self._cand_info, self._obs_state, self._obs_cov, self._obs_geom, self._obs_valid,
                            self._obs_cache, self._obs_lanes, self._s2, n_obs,
                            self._circle_offsets, w, self._mto_params, self._dcmm_params, self._dbuf, self._rbuf,
                            self._phi, ist, acc)
            t2 = time.perf_counter_ns()
        else:
            cand = self._cand_full
            if cand is None:
                cand = self._cand_full = self._anytime_rows()
            deadline_hit = self._stage1_anytime(cand, n_obs, deadline, t1)
            t2 = time.perf_counter_ns()
            deadline_hit |= self._stage2_anytime(cand, n_obs, deadline)
        kind = _em.KIND_FREE if ist[_cy.I_BEST] >= 0 else _em.KIND_NONE
        emergency_kind = -1                        # -1: the emergency pass did not run
        if kind == _em.KIND_NONE and cfg.emergency_answers:
            emergency_kind, emergency_cut = self._emergency(n_obs, deadline)
            deadline_hit |= emergency_cut
            cand = self._cand_small
        refine_gain = 0.0
        if cfg.refine_steps > 0 and ist[_cy.I_BEST] >= 0 and emergency_kind < 0 and self._refine_fits(deadline):
            best_row = int(ist[_cy.I_BEST_ROW])
            spare_a, spare_b = (0, 1) if deadline is None else (cand.shape[0] - 1, best_row)
            refine_gain = _rf.refine(cfg.refine_steps, self._ref, self._ds, self._start, prm, self._limits,
                                     self._lon, self._lon_info, cand, self._cand_info, spare_a, spare_b,
                                     self._obs_state, self._obs_cov, self._obs_geom, self._obs_valid,
                                     self._obs_cache, self._obs_lanes, self._s2, n_obs, self._circle_offsets, w,
                                     self._mto_params, self._dcmm_params, self._rbuf, self._phi, ist, acc,
                                     self._refine_scratch)
        return cand, deadline_hit, emergency_kind, refine_gain, t2

    def _stage1_anytime(self, cand: np.ndarray, n_obs: int, deadline: int, t1: int) -> bool:
        """Stage 1 in chunks of profiles (spread order) until config.stage1_budget_share of the time left after
        the set-up is spent; True when it stopped before the last profile (a shrunk cluster)."""
        ist = self._ist
        n_lon = int(ist[_cy.I_N_LON])
        order = self._profile_order(n_lon)
        ist[_cy.I_HEAP_N] = 0
        self._cand_info[:n_lon * self.config.n_d, _cy.CI_FLAG] = _cy.FLAG_NOT_GENERATED   # no stale slots
        stop_at = t1 + int(self.config.stage1_budget_share * max(deadline - t1 - self._reserve_ns(), 0))
        per_profile = self._est_profile_ns
        q = 0
        cut = False
        while q < n_lon:
            now = time.perf_counter_ns()
            if q > 0:
                per_profile = (now - t1) / q                 # this cycle's own cost so far
                if now + per_profile > stop_at:
                    cut = True
                    break
            m = 1 if per_profile <= 0.0 else int(max(stop_at - now, 0) // per_profile)
            m = min(max(m, 1), n_lon - q, _STAGE1_CHUNK_MAX)
            _cy.stage1_profiles(order, q, q + m, self._ref, self._ds, self._start, self._prm, self._limits, self._lon,
                                self._lon_info, cand, self._cand_info, self._order, self._obs_state, self._obs_cov,
                                self._obs_geom, self._obs_valid, n_obs, self._mto_params, self._dbuf, self._rbuf,
                                ist, self._acc)
            q += m
        if q > 0:
            measured = (time.perf_counter_ns() - t1) / q
            self._est_profile_ns = _running_average(self._est_profile_ns, measured)
        self._n_profiles_used = q
        _cy.heap_build(self._order, self._cand_info, ist)
        return cut

    def _stage2_anytime(self, cand: np.ndarray, n_obs: int, deadline: int) -> bool:
        """Stage 2 in J1 order, in chunks sized to end before the deadline less the copy-out's reserve and, while
        nothing is collision-free, less the emergency pass's minimum (it will have to run); True when the
        deadline stopped it."""
        ist = self._ist
        end = deadline - self._reserve_ns()
        end_no_free = end - (self._emergency_reserve_ns() if self.config.emergency_answers else 0.0)
        per_visit = self._est_visit_ns
        t_start = time.perf_counter_ns()
        visited = 0
        hit = False
        while True:
            now = time.perf_counter_ns()
            stop_at = end if ist[_cy.I_BEST] >= 0 else end_no_free
            if visited > 0:
                per_visit = (now - t_start) / visited
                if now + per_visit > stop_at:
                    hit = True
                    break
            m = _STAGE2_FIRST_CHUNK if per_visit <= 0.0 else int(max(stop_at - now, 0) // per_visit)
            m = min(max(m, 1), self.config.stage2_chunk)
            left = _cy.stage2_chunk(m, cand, self._cand_info, self._order, self._prm, self._obs_state,
                                    self._obs_geom, self._obs_valid, self._obs_cache, self._obs_lanes, self._s2,
                                    n_obs, self._circle_offsets, self._weights, self._dcmm_params, self._phi, ist,
                                    self._acc)
            visited += m
            if left == 0:
                break
        if visited > 0 and ist[_cy.I_N_EVAL] > 0:
            measured = (time.perf_counter_ns() - t_start) / max(int(ist[_cy.I_N_EVAL]), 1)
            self._est_visit_ns = _running_average(self._est_visit_ns, measured)
        return hit

    def _emergency(self, n_obs: int, deadline: int | None) -> tuple[int, bool]:
        """The emergency answers (kernels/emergency.py) within what is left of the budget; returns their kind and
        whether the deadline cut the pass short. The normal cycle's counters are kept in ist / acc; the emergency
        cluster's go to their own fields.

        Under a deadline the pass runs in chunks: the braking profile first (always), then grid profiles until
        the next one would end past the deadline less the copy-out's reserve. A grid profile costs 3-15 x the
        braking one (whose candidates mostly stop at an early contact; 0.03 vs 0.5 ms at 25 offsets and 30
        obstacles), so the grid's cost has its own estimate: this planner's running average until this cycle
        has measured its own, and the chunks double from one profile, never larger than the profiles measured
        so far in this cycle."""
        t_in = time.perf_counter_ns()
        ist = self._ist
        acc = self._acc
        em = self._em_state
        saved_i = [int(ist[k]) for k in _COMFORT_COUNTS]
        saved_a = (float(acc[_cy.A_SUM_J2]), float(acc[_cy.A_SUM_J2SQ]))
        order = self._profile_order(int(ist[_cy.I_N_LON]))     # the physical grid has the comfort grid's size
        pp = self._prm_phys
        pp[_cy.P_V_DESIRED] = self._prm[_cy.P_V_DESIRED]
        pp[_cy.P_STOP_S] = self._prm[_cy.P_STOP_S]
        pp[_cy.P_LAT_TIME] = self._prm[_cy.P_LAT_TIME]
        pp[_cy.P_V_TOP] = pp[_cy.P_V_MAX]            # the emergency grid may speed up (away from traffic behind)
        pp[_cy.P_V_FOLLOW_TOP] = math.inf
        lim = self._limits_phys
        cand = self._cand_small
        cut = False
        if deadline is None:
            kind = _em.emergency_cycle(self._ref, self._ds, self._start, pp, lim, self._lon, self._lon_info, cand,
                                       self._cand_info, self._obs_state, self._obs_cov, self._obs_geom,
                                       self._obs_valid, self._obs_type, self._obs_cache, self._obs_lanes, self._s2,
                                       n_obs, self._circle_offsets, self._weights, self._mto_params,
                                       self._dcmm_params, self._risk_params, self._vbuf, self._dbuf, self._rbuf,
                                       self._phi, ist, acc, order, em)
        else:
            _em.emergency_begin(self._ref, self._ds, self._start, pp, self._lon, self._lon_info, self._vbuf,
                                self._rbuf, ist, acc, em)
            stop_at = deadline - self._reserve_ns()
            n_pos = order.shape[0] + 2                   # position 0: the braking profile; the last: the back-step
            args = (self._ref, self._ds, self._start, pp, lim, self._lon, self._lon_info, cand, self._cand_info,
                    self._obs_state, self._obs_cov, self._obs_geom, self._obs_valid, self._obs_type, self._obs_cache,
                    self._obs_lanes, self._s2, n_obs, self._circle_offsets, self._weights, self._mto_params,
                    self._dcmm_params, self._risk_params, self._dbuf, self._rbuf, self._phi, ist, acc, order, em)
            _em.emergency_profiles(0, 1, *args)
            t_grid = time.perf_counter_ns()
            per_profile = self._est_emergency_profile_ns
            if per_profile <= 0.0:                      # never measured: both stages' cost, twice (the harm)
                per_profile = 2.0 * (self._est_profile_ns + self.config.n_d * self._est_visit_ns)
            p = 1
            done = 0
            while p < n_pos:
                now = time.perf_counter_ns()
                if done > 0:
                    per_profile = (now - t_grid) / done
                if now + per_profile > stop_at:
                    cut = True
                    break
                m = max(min(int((stop_at - now) // per_profile), done, _EMERGENCY_CHUNK_MAX, n_pos - p), 1)
                done += _em.emergency_profiles(p, p + m, *args)
                p += m
            t_finish = time.perf_counter_ns()
            kind = _em.emergency_finish(self._start, pp, lim, self._lon, self._lon_info, cand, self._cand_info,
                                        self._obs_state, self._obs_geom, self._obs_valid, self._obs_cache,
                                        self._obs_lanes, self._s2, n_obs, self._circle_offsets, self._weights,
                                        self._dcmm_params, self._phi, ist, acc, em)
            minimum = (t_grid - t_in) + (time.perf_counter_ns() - t_finish)
            self._est_emergency_ns = _running_average(self._est_emergency_ns, minimum)
            if done > 0:
                measured = (t_finish - t_grid) / done
                self._est_emergency_profile_ns = _running_average(self._est_emergency_profile_ns, measured)
        self._n_emergency = (int(ist[_cy.I_N_CAND]), int(ist[_cy.I_N_FEAS]))
        for k, v in zip(_COMFORT_COUNTS, saved_i):
            ist[k] = v
        acc[_cy.A_SUM_J2], acc[_cy.A_SUM_J2SQ] = saved_a
        return int(kind), cut

    def _emergency_reserve_ns(self) -> float:
        """Time stage 2 keeps back while nothing is collision-free: 1.5 x the emergency pass's measured minimum
        (set-up of the physical grid, the braking profile, the answer); before the pass first ran, this cycle's
        set-up (whose profile grid costs what the physical one does) and one profile of both stages."""
        if self._est_emergency_ns > 0.0:
            return 1.5 * self._est_emergency_ns
        return self._setup_ns + self._est_profile_ns + self.config.n_d * self._est_visit_ns

    def _refine_fits(self, deadline: int | None) -> bool:
        """The refinement runs when there is no deadline or its expected cost fits what is left."""
        if deadline is None:
            return True
        per_eval = self._est_profile_ns / max(self.config.n_d, 1) + self._est_visit_ns
        cost = self.config.refine_steps * 10 * per_eval      # 6 finite-difference probes + up to 3 trials + 1
        return time.perf_counter_ns() + cost + self._reserve_ns() <= deadline

    def _reserve_ns(self) -> float:
        """Time kept back for the copy-out (finalize: risk, clearance, outputs): 1.5 x its running average."""
        return 1.5 * self._est_finalize_ns + 20_000.0

    def _profile_order(self, n_lon: int) -> np.ndarray:
        """Stage 1's profile order: bit-reversed (spread over every end time and speed), shifted so that it starts
        at the middle end time and the middle end speed (a cut cluster keeps the moderate profiles first)."""
        order = self._orders.get(n_lon)
        if order is None:
            n_t = self.config.n_t
            stride = max(n_lon // n_t, 1)                   # profiles per end time (n_v, + 1 with a stop)
            shift = (n_t // 2) * stride + stride // 2
            order = self._orders[n_lon] = (_cy.spread_order(n_lon) + shift) % n_lon
        return order

    def _copy_out(self, result: PlanResult, cand: np.ndarray, n_obs: int, deadline_hit: bool, emergency_kind: int,
                  refine_gain: float, t_now: float) -> PlanStatus:
        """finalize (the chosen row, or the braking trajectory) into the result; the status of the cycle."""
        ist = self._ist
        acc = self._acc
        finite = _cy.finalize(self._ref, self._ds, self._start, self._prm, self._limits, self._lon, self._lon_info,
                              cand, cand.shape[0] - 1, self._obs_state, self._obs_cov, self._obs_cache,
                              self._obs_lanes, self._s2, self._obs_geom, self._obs_valid, self._obs_type, n_obs,
                              self._circle_offsets, self._weights, self._dcmm_params, self._risk_params, self._rbuf,
                              self._phi, ist, acc, result.trajectory, result.frenet, self._prev_fren,
                              self._prev_xyv, self._scalars)
        if not finite:
            return self._fail(result, PlanStatus.ERROR_INPUT, time.perf_counter_ns())
        sc = self._scalars
        best = int(ist[_cy.I_BEST])
        # the chosen candidate's profile walks back (the back-step of the emergency pass)
        backed = (sc[7] == 0.0 and best >= 0
                  and float(self._lon_info[int(self._cand_info[best, _cy.CI_LON]), LI_ARC]) < 0.0)
        if sc[7] != 0.0:                 # finalize had no chosen row: the braking trajectory
            status = PlanStatus.NO_FEASIBLE
        elif emergency_kind < 0:
            status = PlanStatus.OK_DEADLINE if deadline_hit else PlanStatus.OK
        elif emergency_kind == _em.KIND_FREE:
            d_end = float(self._cand_info[best, _cy.CI_D_END])
            speeding_up = result.trajectory[-1, 4] > result.trajectory[0, 4] + 0.1
            evasive = abs(d_end - float(self._start[FS_D])) > _em.EVASIVE_OFFSET_M or speeding_up or backed
            status = PlanStatus.EMERGENCY_EVASIVE if evasive else PlanStatus.EMERGENCY_BRAKE
        elif emergency_kind == _em.KIND_LEAST_HARM:
            status = PlanStatus.LEAST_HARM
        else:
            status = PlanStatus.NO_FEASIBLE
        emergency = sc[7] != 0.0 or emergency_kind >= 0
        self._backing = bool(self._prm[_cy.P_BACK_STEP] > 0.0
                             and (backed or (self._backing and float(result.frenet[1, 1]) < 0.0)))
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
        result.deadline_hit = bool(deadline_hit)
        result.refine_gain = float(refine_gain)
        result.n_candidates = int(ist[_cy.I_N_CAND])
        result.n_feasible = int(ist[_cy.I_N_FEAS])
        result.n_collision_free = int(ist[_cy.I_N_FREE])
        result.n_evaluated = int(ist[_cy.I_N_EVAL])
        result.n_obstacles = int(n_obs)
        result.n_emergency_candidates, result.n_emergency_feasible = \
            self._n_emergency if emergency_kind >= 0 else (0, 0)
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
        result.v_cap_mps = float(acc[_cy.A_V_CAP])
        result.replanned = bool(ist[_cy.I_REPLANNED])
        result.status = status
        return status

    def _fail(self, result: PlanResult, status: PlanStatus, t0: int) -> PlanStatus:
        """Error statuses: zeroed trajectory, NaN costs, continuity forgotten (a walk back too: the next start
        is the measurement's, clamped to forward motion)."""
        self._prev_ok = False
        self._backing = False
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
        result.deadline_hit = False
        result.refine_gain = 0.0
        result.stop_s_m = math.nan
        result.v_cap_mps = math.inf
        result.n_emergency_candidates = result.n_emergency_feasible = 0
        result.time_ms_generate = result.time_ms_stage1 = result.time_ms_stage2 = 0.0
        result.time_ms_total = (time.perf_counter_ns() - t0) * 1e-6
        result.status = status
        return status


__all__ = ["Planner", "PlanResult", "PlanStatus"]
