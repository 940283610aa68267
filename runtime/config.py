"""PlannerConfig: every setting of the MHHTOF planner core (SPEC §1–8), one frozen dataclass.

The cost constants (MTO, stage 1, stage 2, risk and their reference scales) live in ``CostConfig``
(``runtime/cost_config.py``), embedded here as ``costs``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from mhhtof.runtime.cost_config import CostConfig
from mhhtof.runtime.profiles import EgoProfile, get_profile

#: Order of the six stage-2 weights (runtime/kernels/layout.py PHI_*).
WEIGHT_NAMES: tuple[str, ...] = ("AE", "JM", "VO", "OPP", "RFP", "SC")


def _default_costs_for(profile: EgoProfile) -> CostConfig:
    maker = getattr(CostConfig, "for_profile", None)
    if maker is not None:
        return maker(profile.name) if profile.name in ("vehicle", "pedestrian") else CostConfig()
    return CostConfig()


@dataclass(frozen=True)
class PlannerConfig:
    """Planner settings. Build with ``PlannerConfig.for_profile("vehicle" | "pedestrian", **overrides)``."""

    profile: EgoProfile
    """Ego body and comfort limits (SPEC §1)."""
    costs: CostConfig = field(default_factory=CostConfig)
    """Cost constants and reference scales (SPEC §6–8)."""
    dt_s: float = 0.1
    """Time step of the candidate states [s]."""
    horizon_s: float = 3.0
    """Planning horizon H [s]; every candidate is extended to it (SPEC §3)."""
    t_min_s: float = 1.1
    """Shortest end time T of the grid [s] (T in linspace(t_min_s, horizon_s, n_t))."""
    n_t: int = 8
    """End-time samples n_T."""
    n_v: int = 10
    """End-speed samples n_v."""
    n_d: int = 10
    """End-offset samples n_d."""
    lateral_spacing_m: float = 0.5
    """Nominal spacing Delta_0 of adjacent end offsets d_T [m] (scaled by alpha_p, SPEC §3)."""
    alpha_p_max: float = 1.2
    """alpha_p at zero complexity (alpha_p = alpha_p_max - alpha_p_slope * c)."""
    alpha_p_slope: float = 0.4
    """Decrease of alpha_p from c = 0 to c = 1 (gives alpha_p in [0.8, 1.2] by default)."""
    complexity_radius_m: float = 20.0
    """Obstacles within this distance of the ego count for the density part of the complexity c [m]."""
    complexity_obstacles_norm: float = 10.0
    """Obstacle count within complexity_radius_m that makes the density part 1 [-]."""
    complexity_kappa_norm_per_m: float = 0.1
    """max |kappa| ahead that makes the curvature part 1 [1/m]."""
    complexity_lookahead_m: float = 30.0
    """Length of path ahead scanned for max |kappa| [m]."""
    budget_ms: float | None = None
    """Default stage-2 time budget per cycle [ms]; None = no deadline (all candidates evaluated)."""
    stage1_budget_share: float = 0.5
    """Under a budget: the share of the time left after the set-up (less the copy-out's reserve) that stage 1
    may take; it stops generating profiles then (the cluster shrinks) and stage 2 gets the rest [-]."""
    use_mto: bool = True
    """Include the MTO cost S_mto in stage 1 (SPEC §6)."""
    stage2_chunk: int = 64
    """Stage-2 candidates per kernel call between deadline checks (anytime, SPEC §7)."""
    max_obstacles: int = 32
    """Initial capacity of the obstacle buffers (grows when a cycle brings more) [-]."""
    obstacle_interaction_m: float = 30.0
    """Obstacles whose predicted footprint never comes within this distance of where the ego can be (its start
    plus the farthest it can travel by each step at the physical acceleration) are dropped [m]. The default is
    the costs' largest cut-off (MTO influence, OPP and SC: 30 m), which also covers the following speed cap's
    look-ahead at the vehicle's speeds (prepare.load_obstacles)."""
    person_clearance_m: float = 0.35
    """Personal space [m] kept to persons (obstacles of type PEDESTRIAN or BICYCLE): their footprint is grown
    by this much on every side when the obstacles are loaded, so the collision test (and the clearance terms)
    treat passing closer as a contact. Both profiles keep 0.35 m: guiding a user past a person closer than about
    0.3 m is a failure even without contact (plus 0.05 m for tracking), and a car has no business closer to a
    person either. With it the least-harm answer prefers candidates that keep clear of every person's body
    (kernels/emergency.py). For the car it was 0 until issue 8's pedestrian class: on the 63 development files
    the 0.35 m turned the collision of ZAM_Urban-3_155_P (a standing car walked into by a crowd's pedestrian)
    into a wait and a timeout, raised the smallest clearance to a person in every file with pedestrians
    (DEU_Ffb-1_366_P 0.21 -> 0.68 m, OSC_PedestrianCollision-1_1 0.31 -> 0.67 m) and changed no other outcome.
    0 = none (the costs alone). The planner's reported min_clearance_m is measured to the grown footprints."""
    back_step_mps: float = 0.0
    """A holonomic walker in the low-speed lateral mode (planner.py) may walk back at this speed [m/s] as an
    emergency answer, when no forward candidate within the physical limits keeps clear (kernels/emergency.py): a
    walker who stopped at the mouth of a passage that a person walks out of steps back and aside instead of
    standing in the way. 0 = off (the vehicle does not reverse); the pedestrian 0.45 m/s, below
    ``low_speed_lateral_below_mps`` (0.5), where a walker may turn on the spot (feasibility.low_speed_ok: above
    it the turn from facing forward to walking back fails the curvature limit)."""
    continuity_pos_m: float = 0.3
    """Start-state continuity: max position error to start from the previous trajectory [m] (SPEC §3)."""
    continuity_vel_mps: float = 0.5
    """Start-state continuity: max speed error to start from the previous trajectory [m/s] (SPEC §3)."""
    off_path_max_m: float = 10.0
    """|d| of the ego beyond which the planner answers ERROR_OFF_PATH [m]."""
    emergency_decel_mps2: float | None = None
    """Deceleration of the emergency braking trajectory [m/s^2]; None = the profile's a_max."""
    emergency_answers: bool = True
    """When no comfort candidate is collision-free, try candidates within the profile's physical limits, then the
    least harmful one, before answering NO_FEASIBLE (planner.py, kernels/emergency.py)."""
    follow_speed_cap: bool = True
    """Lower the desired speed so that the ego can still stop behind the road user ahead with comfort braking
    (prepare.follow_speed_cap): closing on slower traffic ends in following."""
    curve_speed_share: float = 0.9
    """Bend speed cap (prepare.curve_speed_cap): the share of the comfort lateral acceleration a_lat_max the
    desired speed plans the path's bends with (the rest is room for offsets from the path and tracking); 0 = no
    cap [-]."""
    follow_reaction_s: float = 0.3
    """Following: time the speed caps allow before the ego brakes (replanning latency and tracking), on top of
    the jerk-limited ramp to the braking, a_max / (2 j_max) [s]."""
    follow_decel_share: float = 0.8
    """Following and bends: the share of the comfort a_max the speed caps plan the braking with (the rest is the
    planner's speed-tracking lag) [-]."""
    follow_lead_decel_mps2: float | None = None
    """Following: braking assumed of the road user ahead [m/s^2]; None = the profile's physical a_max (it may
    brake as hard as we can)."""
    follow_pass_room_m: float | None = None
    """Following: lateral room in the corridor beside a road user ahead that lets the ego pass it instead of
    following [m]; None = the ego's width + 0.4 m."""
    stop_margin_m: float = 2.0
    """Gap the stopping candidates keep to a standing obstacle ahead (bounding circle to ego front) [m]."""
    low_speed_lateral_below_mps: float = 0.0
    """Low-speed lateral mode (holonomic profiles only; 0 = off): when the start speed along the path is below
    this, every candidate's lateral quintic is in time, d(t) with end (d_T, 0, 0) at T (Werling et al. 2010),
    instead of in arc length, so a walker at rest can step aside; the curvature and yaw-rate limits are not
    applied below this speed in that mode (turning on the spot is fine for a walker) [m/s]. Pedestrian: 0.5."""
    refine_steps: int = 0
    """Euler-Lagrange backtracking steps on (T, s_dot_T, d_T) of the chosen candidate; 0 = off (SPEC §6)."""
    lambda_default: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    """Default stage-2 weights lambda_0 [AE, JM, VO, OPP, RFP, SC] (the phi are normalised to O(1))."""
    lambda_min: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    """Lower bounds of the weights."""
    lambda_max: tuple[float, ...] = (5.0, 5.0, 5.0, 5.0, 5.0, 5.0)
    """Upper bounds of the weights."""
    sigma0_m: float = 0.2
    """Obstacle position std at t = 0 [m] (SPEC §2)."""
    sigma_rate_lon_mps: float = 0.3
    """Growth of the longitudinal position std [m/s] (SPEC §2)."""
    sigma_rate_lat_mps: float = 0.1
    """Growth of the lateral position std [m/s] (SPEC §2)."""

    def __post_init__(self) -> None:
        if not isinstance(self.profile, EgoProfile):
            raise ValueError(f"PlannerConfig.profile must be an EgoProfile, got {type(self.profile).__name__}")
        if not isinstance(self.costs, CostConfig):
            raise ValueError(f"PlannerConfig.costs must be a CostConfig, got {type(self.costs).__name__}")
        positive = ("dt_s", "horizon_s", "t_min_s", "lateral_spacing_m", "complexity_radius_m",
                    "complexity_obstacles_norm", "complexity_kappa_norm_per_m", "complexity_lookahead_m",
                    "obstacle_interaction_m", "continuity_pos_m", "continuity_vel_mps", "off_path_max_m", "stop_margin_m")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
                    and value > 0):
                raise ValueError(f"PlannerConfig.{name} must be a finite number > 0, got {value!r}")
        for name in ("alpha_p_max", "alpha_p_slope", "sigma0_m", "sigma_rate_lon_mps", "sigma_rate_lat_mps",
                     "person_clearance_m", "back_step_mps"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"PlannerConfig.{name} must be finite and >= 0, got {value!r}")
        if self.alpha_p_max - self.alpha_p_slope <= 0:
            raise ValueError("PlannerConfig.alpha_p_max - alpha_p_slope must be > 0 (alpha_p stays positive)")
        if self.t_min_s > self.horizon_s:
            raise ValueError("PlannerConfig.t_min_s must be <= horizon_s")
        if self.t_min_s < 2 * self.dt_s:
            raise ValueError("PlannerConfig.t_min_s must be at least two time steps")
        steps = self.horizon_s / self.dt_s
        if abs(steps - round(steps)) > 1e-6:
            raise ValueError("PlannerConfig.horizon_s must be a whole number of dt_s")
        for name in ("n_t", "n_v", "n_d"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= 1000):
                raise ValueError(f"PlannerConfig.{name} must be an int in [1, 1000], got {value!r}")
        for name in ("stage2_chunk", "max_obstacles"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"PlannerConfig.{name} must be an int >= 1, got {value!r}")
        lsl = self.low_speed_lateral_below_mps
        if not (isinstance(lsl, (int, float)) and not isinstance(lsl, bool) and math.isfinite(lsl) and lsl >= 0):
            raise ValueError(f"PlannerConfig.low_speed_lateral_below_mps must be finite and >= 0, got {lsl!r}")
        if lsl > 0 and not self.profile.holonomic:
            raise ValueError("PlannerConfig.low_speed_lateral_below_mps must be 0 for a non-holonomic profile "
                             f"({self.profile.name!r} cannot move sideways)")
        if not (isinstance(self.refine_steps, int) and 0 <= self.refine_steps <= 50):
            raise ValueError(f"PlannerConfig.refine_steps must be an int in [0, 50], got {self.refine_steps!r}")
        if self.budget_ms is not None and not (math.isfinite(self.budget_ms) and self.budget_ms > 0):
            raise ValueError(f"PlannerConfig.budget_ms must be None or a finite number > 0, got {self.budget_ms!r}")
        if not (isinstance(self.stage1_budget_share, (int, float)) and not isinstance(self.stage1_budget_share, bool)
                and 0.0 < self.stage1_budget_share < 1.0):
            raise ValueError(f"PlannerConfig.stage1_budget_share must lie in (0, 1), got {self.stage1_budget_share!r}")
        for name in ("follow_reaction_s", "curve_speed_share", "follow_decel_share"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
                    and value >= 0):
                raise ValueError(f"PlannerConfig.{name} must be finite and >= 0, got {value!r}")
        for name in ("follow_lead_decel_mps2", "follow_pass_room_m"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, (int, float)) and not isinstance(value, bool)
                                          and math.isfinite(value) and value > 0):
                raise ValueError(f"PlannerConfig.{name} must be None or a finite number > 0, got {value!r}")
        for name in ("curve_speed_share", "follow_decel_share"):
            if getattr(self, name) > 1.0:
                raise ValueError(f"PlannerConfig.{name} must lie in [0, 1], got {getattr(self, name)!r}")
        object.__setattr__(self, "emergency_answers", bool(self.emergency_answers))
        object.__setattr__(self, "follow_speed_cap", bool(self.follow_speed_cap))
        if self.emergency_decel_mps2 is not None and not (math.isfinite(self.emergency_decel_mps2)
                                                          and self.emergency_decel_mps2 > 0):
            raise ValueError("PlannerConfig.emergency_decel_mps2 must be None or finite and > 0")
        for name in ("lambda_default", "lambda_min", "lambda_max"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape != (6,) or not np.isfinite(arr).all() or (arr < 0).any():
                raise ValueError(f"PlannerConfig.{name} must be 6 finite values >= 0 {WEIGHT_NAMES}")
            object.__setattr__(self, name, tuple(float(v) for v in arr))
        lo, de, hi = (np.asarray(getattr(self, n)) for n in ("lambda_min", "lambda_default", "lambda_max"))
        if (lo > de).any() or (de > hi).any() or (lo >= hi).any():
            raise ValueError("PlannerConfig needs lambda_min <= lambda_default <= lambda_max and min < max")
        object.__setattr__(self, "use_mto", bool(self.use_mto))

    @classmethod
    def for_profile(cls, name: str | EgoProfile, **overrides) -> "PlannerConfig":
        """The default config of a profile (``"vehicle"`` or ``"pedestrian"``) with field overrides."""
        profile = name if isinstance(name, EgoProfile) else get_profile(name)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ValueError(f"PlannerConfig has no field(s) {unknown}")
        defaults: dict = {"profile": profile, "costs": _default_costs_for(profile)}
        if profile.name == "pedestrian":
            # A sidewalk is ~2-3 m wide and a pedestrian is 0.7 m: finer end offsets, a tighter off-path
            # limit, fewer obstacles for "crowded", tighter curvature for "complex" than a road. Horizon 5 s
            # instead of SPEC §3's 3 s: at walking pace 3 s sees an oncoming walker only ~7 m ahead, too late
            # to wait before a narrow passage (ZAM_PedNarrowPassage-1: goal with 5 s, no feasible plan with 3 s).
            # The low-speed lateral mode lets a walker at rest step aside (planner.py).
            defaults.update(lateral_spacing_m=0.2, off_path_max_m=5.0, complexity_obstacles_norm=8.0,
                            complexity_kappa_norm_per_m=1.0, complexity_lookahead_m=6.0, obstacle_interaction_m=15.0,
                            stop_margin_m=0.5, low_speed_lateral_below_mps=0.5, horizon_s=5.0,
                            back_step_mps=0.45)
        defaults.update(overrides)
        return cls(**defaults)

    def with_overrides(self, **overrides) -> "PlannerConfig":
        """A copy with some fields changed (validated again)."""
        return replace(self, **overrides)

    @property
    def n_steps(self) -> int:
        """States per candidate, horizon / dt + 1 (31 by default)."""
        return int(round(self.horizon_s / self.dt_s)) + 1

    @property
    def n_candidates(self) -> int:
        """Candidates per cycle, n_T * n_v * n_d (800 by default)."""
        return self.n_t * self.n_v * self.n_d

    @property
    def emergency_decel(self) -> float:
        """Deceleration of the emergency braking trajectory [m/s^2]."""
        return self.profile.a_max_mps2 if self.emergency_decel_mps2 is None else float(self.emergency_decel_mps2)

    @property
    def follow_lead_decel(self) -> float:
        """Braking assumed of the road user ahead by the following speed cap [m/s^2]."""
        return (self.profile.a_max_phys_mps2 if self.follow_lead_decel_mps2 is None
                else float(self.follow_lead_decel_mps2))

    @property
    def follow_pass_room(self) -> float:
        """Lateral room beside a road user ahead that counts as passable [m]."""
        return self.profile.width_m + 0.4 if self.follow_pass_room_m is None else float(self.follow_pass_room_m)

    def lambda_default_array(self) -> np.ndarray:
        """float64 (6,) copy of lambda_default."""
        return np.array(self.lambda_default, dtype=np.float64)


__all__ = ["PlannerConfig", "WEIGHT_NAMES"]
