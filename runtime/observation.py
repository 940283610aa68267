"""The policy's observation o_cog (SPEC §9, paper eq. for o_t^cog), built the same way in training and at run time.

Layout (float32, shape (21,) by default, (15,) with ``include_weights=False`` — the paper's vector):

==  ============  ================================================================  ===========================
 i  name          meaning                                                           scaling (then clip to ±5)
==  ============  ================================================================  ===========================
 0  v_hat         ego speed                                                         v / v_max
 1  a_hat         ego tangential acceleration                                       a / a_max
 2  omega_hat     ego yaw rate                                                      omega / omega_max
 3  theta         heading relative to the reference path, wrapped to [-pi, pi]      theta_rel / pi
 4  d_goal        distance to the goal along the path (0 without a position goal)   d_goal / goal_distance_scale
 5  t_remain      time left until the goal's last time step                         t / time_scale
 6  goal_flag     1 when every goal condition except the time holds now, else 0     as is
 7  lane_left     clearance of the footprint to the left corridor edge               c_L / clearance_scale
 8  lane_right    clearance of the footprint to the right corridor edge              c_R / clearance_scale
 9  rho_obs       nearest-obstacle proximity, 0 when none                           exp(-clearance / obstacle_scale)
10  eta_valid     feasible share of the candidates, n_feasible / n_candidates        as is (0..1)
11  f_feas        collision-free share of the feasible, n_collision_free / n_feas.   as is (0..1)
12  mu_f          mean stage-2 cost J2 over the evaluated candidates                ln(1 + mu / cost_scale)
13  sigma_f       standard deviation of J2 over the evaluated candidates            ln(1 + sigma / cost_scale)
14  p_risk        ego risk of the chosen trajectory (SPEC §8)                       ln(1 + risk / risk_scale)
15+ lambda_k      the six current weights [AE, JM, VO, OPP, RFP, SC]                2 (l - l_min)/(l_max - l_min) - 1
==  ============  ================================================================  ===========================

The cost and risk features are log-compressed because J2 spans orders of magnitude between an open road and a
near miss (OPP grows as 1/clearance^2); the compression keeps them informative at both ends and inside ±5.
A non-finite input gives 0 for its feature (it must never reach the network as NaN), and every feature is
clipped to [-5, 5] after scaling.

``build_observation`` fills a preallocated array and allocates nothing; it runs every cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Names of the 15 o_cog features in the paper's order, then the six weights.
COG_FEATURES: tuple[str, ...] = (
    "v_hat", "a_hat", "omega_hat", "theta", "d_goal", "t_remain", "goal_flag", "lane_left", "lane_right",
    "rho_obs", "eta_valid", "f_feas", "mu_f", "sigma_f", "p_risk",
)
WEIGHT_FEATURES: tuple[str, ...] = ("lambda_ae", "lambda_jm", "lambda_vo", "lambda_opp", "lambda_rfp", "lambda_sc")
N_COG = len(COG_FEATURES)  # 15
N_WEIGHTS = len(WEIGHT_FEATURES)  # 6
#: Every feature is clipped to [-OBS_BOUND, OBS_BOUND] after scaling.
OBS_BOUND = 5.0


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"ObservationConfig.{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class ObservationConfig:
    """Scales of the o_cog features (see the module table). Build it with ``for_planner`` in practice."""

    v_max_mps: float
    """Speed scale [m/s] (the profile's v_max)."""
    a_max_mps2: float
    """Acceleration scale [m/s^2] (the profile's comfort a_max)."""
    yaw_rate_max_radps: float
    """Yaw-rate scale [rad/s] (the profile's omega_max)."""
    lambda_min: tuple[float, ...]
    """Lower weight bounds (6,), for the weight features."""
    lambda_max: tuple[float, ...]
    """Upper weight bounds (6,), for the weight features."""
    goal_distance_scale_m: float = 50.0
    """Goal-distance scale [m]; ±5 covers 250 m."""
    time_scale_s: float = 10.0
    """Remaining-time scale [s]; ±5 covers 50 s."""
    clearance_scale_m: float = 2.0
    """Corridor-clearance scale [m]."""
    obstacle_scale_m: float = 10.0
    """Decay length of the obstacle proximity exp(-clearance / scale) [m]."""
    cost_scale: float = 1.0
    """Scale of J2 inside the log compression [-] (J2 is a sum of normalised terms)."""
    risk_scale: float = 1e-3
    """Scale of the ego risk inside the log compression [-]."""
    include_weights: bool = True
    """True: append the six current weights (21 features); False: the paper's 15."""

    def __post_init__(self) -> None:
        for name in ("v_max_mps", "a_max_mps2", "yaw_rate_max_radps", "goal_distance_scale_m", "time_scale_s",
                     "clearance_scale_m", "obstacle_scale_m", "cost_scale", "risk_scale"):
            _positive(name, getattr(self, name))
        lo = np.asarray(self.lambda_min, dtype=np.float64)
        hi = np.asarray(self.lambda_max, dtype=np.float64)
        if lo.shape != (N_WEIGHTS,) or hi.shape != (N_WEIGHTS,):
            raise ValueError(f"ObservationConfig.lambda_min/lambda_max must have {N_WEIGHTS} entries")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
            raise ValueError("ObservationConfig.lambda_max must be finite and > lambda_min entry by entry")

    @classmethod
    def for_planner(cls, planner_config: object, include_weights: bool = True, **overrides: float) -> "ObservationConfig":
        """Scales from a ``PlannerConfig`` (its profile and weight bounds) plus optional overrides."""
        profile = planner_config.profile  # type: ignore[attr-defined]
        fields = dict(
            v_max_mps=float(profile.v_max_mps), a_max_mps2=float(profile.a_max_mps2),
            yaw_rate_max_radps=float(profile.yaw_rate_max_radps),
            lambda_min=tuple(float(x) for x in np.asarray(planner_config.lambda_min)),  # type: ignore[attr-defined]
            lambda_max=tuple(float(x) for x in np.asarray(planner_config.lambda_max)),  # type: ignore[attr-defined]
            include_weights=include_weights,
        )
        if profile.name == "pedestrian":
            # Walking distances and clearances are an order of magnitude smaller than driving ones.
            fields.update(goal_distance_scale_m=10.0, clearance_scale_m=0.5, obstacle_scale_m=3.0)
        fields.update(overrides)
        return cls(**fields)  # type: ignore[arg-type]

    @property
    def obs_dim(self) -> int:
        """21 with the weights, 15 without."""
        return N_COG + (N_WEIGHTS if self.include_weights else 0)

    @property
    def feature_names(self) -> tuple[str, ...]:
        return COG_FEATURES + (WEIGHT_FEATURES if self.include_weights else ())


def _finite(value: float) -> float:
    """Non-finite -> 0.0 (see the module docstring)."""
    return value if math.isfinite(value) else 0.0


def _wrap_angle(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def build_observation(
    config: ObservationConfig,
    out: np.ndarray,
    *,
    v_mps: float,
    a_mps2: float,
    yaw_rate_radps: float,
    heading_error_rad: float,
    goal_distance_m: float,
    time_remaining_s: float,
    goal_flag: bool,
    clearance_left_m: float,
    clearance_right_m: float,
    obstacle_clearance_m: float,
    n_candidates: int,
    n_feasible: int,
    n_collision_free: int,
    j2_mean: float,
    j2_std: float,
    ego_risk: float,
    weights: np.ndarray,
) -> np.ndarray:
    """Fill ``out`` (float32 or float64, shape (config.obs_dim,)) with o_cog and return it.

    The candidate statistics come from the planner's ``PlanResult`` of the previous cycle
    (``planner_features`` pulls them out); ``obstacle_clearance_m`` is ``inf`` when there is no obstacle.
    """
    if out.shape != (config.obs_dim,) or out.dtype.kind != "f":
        raise ValueError(f"build_observation out must be a float array of shape ({config.obs_dim},), got "
                         f"{out.dtype} {out.shape}")
    if config.include_weights and len(weights) != N_WEIGHTS:
        raise ValueError(f"build_observation weights must have {N_WEIGHTS} entries, got {len(weights)}")
    # Ego motion, normalised by the profile's limits.
    out[0] = _finite(v_mps / config.v_max_mps)
    out[1] = _finite(a_mps2 / config.a_max_mps2)
    out[2] = _finite(yaw_rate_radps / config.yaw_rate_max_radps)
    out[3] = _finite(_wrap_angle(heading_error_rad) / math.pi) if math.isfinite(heading_error_rad) else 0.0
    # Goal.
    out[4] = _finite(goal_distance_m / config.goal_distance_scale_m)
    out[5] = _finite(time_remaining_s / config.time_scale_s)
    out[6] = 1.0 if goal_flag else 0.0
    # Corridor and obstacles.
    out[7] = _finite(clearance_left_m / config.clearance_scale_m)
    out[8] = _finite(clearance_right_m / config.clearance_scale_m)
    if obstacle_clearance_m != obstacle_clearance_m:  # NaN: unknown, treat as no obstacle
        out[9] = 0.0
    else:
        out[9] = math.exp(-max(obstacle_clearance_m, 0.0) / config.obstacle_scale_m)  # inf -> 0.0
    # Candidate cluster statistics (SPEC §9: eta_valid, F_feas, mu_F, sigma_F, p_risk).
    out[10] = n_feasible / n_candidates if n_candidates > 0 else 0.0
    out[11] = n_collision_free / n_feasible if n_feasible > 0 else 0.0
    out[12] = _finite(math.log1p(max(j2_mean, 0.0) / config.cost_scale)) if math.isfinite(j2_mean) else 0.0
    out[13] = _finite(math.log1p(max(j2_std, 0.0) / config.cost_scale)) if math.isfinite(j2_std) else 0.0
    out[14] = _finite(math.log1p(max(ego_risk, 0.0) / config.risk_scale)) if math.isfinite(ego_risk) else 0.0
    if config.include_weights:
        lo = config.lambda_min
        hi = config.lambda_max
        for k in range(N_WEIGHTS):
            out[N_COG + k] = _finite(2.0 * (float(weights[k]) - lo[k]) / (hi[k] - lo[k]) - 1.0)
    np.clip(out, -OBS_BOUND, OBS_BOUND, out=out)
    return out


def nearest_obstacle_clearance(x: float, y: float, theta: float, circle_offsets_m: np.ndarray, radius_m: float,
                               obstacle_states: np.ndarray, obstacle_half_length_m: np.ndarray,
                               obstacle_half_width_m: np.ndarray, obstacle_valid: np.ndarray) -> float:
    """Clearance [m] between the ego's covering circles and the nearest obstacle rectangle now; inf if none.

    obstacle_states (K, >=3) [x, y, theta, ...] at the current time, half sizes (K,), obstacle_valid (K,) bool.
    Exact circle-to-box distance (the box signed-distance function in each obstacle's frame), negative when
    they overlap; vectorised over obstacles and circles (K x n_circles values).
    """
    if obstacle_states.shape[0] == 0 or not obstacle_valid.any():
        return math.inf
    c, s = math.cos(theta), math.sin(theta)
    offsets = np.asarray(circle_offsets_m, dtype=np.float64)
    cx = x + offsets * c  # (n_circles,)
    cy = y + offsets * s
    ox = obstacle_states[:, 0:1]  # (K, 1)
    oy = obstacle_states[:, 1:2]
    oc = np.cos(obstacle_states[:, 2:3])
    os_ = np.sin(obstacle_states[:, 2:3])
    dx = cx[None, :] - ox  # (K, n_circles)
    dy = cy[None, :] - oy
    qx = np.abs(oc * dx + os_ * dy) - obstacle_half_length_m[:, None]
    qy = np.abs(-os_ * dx + oc * dy) - obstacle_half_width_m[:, None]
    outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
    inside = np.minimum(np.maximum(qx, qy), 0.0)
    dist = outside + inside - radius_m
    dist[~obstacle_valid] = np.inf
    return float(dist.min())


def planner_features(result: object) -> dict[str, float]:
    """The candidate statistics ``build_observation`` needs, from a ``PlanResult`` (or None before the first plan).

    Before the first plan of an episode there is no cluster: the shares are 0 and the cost features 0.
    """
    if result is None:
        return dict(n_candidates=0, n_feasible=0, n_collision_free=0, j2_mean=0.0, j2_std=0.0, ego_risk=0.0)
    return dict(
        n_candidates=int(result.n_candidates),  # type: ignore[attr-defined]
        n_feasible=int(result.n_feasible),  # type: ignore[attr-defined]
        n_collision_free=int(result.n_collision_free),  # type: ignore[attr-defined]
        j2_mean=float(result.j2_mean),  # type: ignore[attr-defined]
        j2_std=float(result.j2_std),  # type: ignore[attr-defined]
        ego_risk=float(result.ego_risk),  # type: ignore[attr-defined]
    )


__all__ = ["ObservationConfig", "build_observation", "planner_features", "nearest_obstacle_clearance", "COG_FEATURES", "WEIGHT_FEATURES",
           "N_COG", "N_WEIGHTS", "OBS_BOUND"]
