"""Array layouts shared by every planner kernel (the contract between kernel modules).

Module-level integer constants are compile-time constants inside Numba kernels, so the named
indices below cost nothing at run time.

Candidate buffer
----------------
``cand``: float64, shape (n_candidates, N_FIELDS, n_steps), C-contiguous. One time series per field,
contiguous in time, so per-candidate loops over t stream through memory. n_steps = horizon / dt + 1
(31 by default); step k is at time t0 + k*dt. Every candidate is extended to the horizon (SPEC §3).
"""

# --- candidate fields: Frenet ------------------------------------------------------------------
F_S = 0        # s [m], arc length on the reference path
F_S_D = 1      # ds/dt [m/s]
F_S_DD = 2     # d2s/dt2 [m/s^2]
F_S_DDD = 3    # d3s/dt3 [m/s^3]
F_D = 4        # d [m], lateral offset, positive to the left of the path
F_D_D = 5      # dd/dt [m/s]
F_D_DD = 6     # d2d/dt2 [m/s^2]
F_D_DDD = 7    # d3d/dt3 [m/s^3]
F_D_P = 8      # d' = dd/ds [-]
F_D_PP = 9     # d'' [1/m]
F_D_PPP = 10   # d''' [1/m^2]
# --- candidate fields: Cartesian ---------------------------------------------------------------
F_X = 11       # x [m]
F_Y = 12       # y [m]
F_THETA = 13   # heading [rad]
F_V = 14       # speed [m/s]
F_A = 15       # tangential acceleration [m/s^2]
F_KAPPA = 16   # path curvature [1/m]
F_YAW_RATE = 17  # [rad/s]
F_JERK = 18    # tangential jerk [m/s^3]
F_T = 19       # time since t0 [s]
# --- corridor at s(t), filled during generation (used by feasibility and the lane force) --------
F_D_LEFT = 20  # left corridor edge at s(t) [m] (lane edge, before subtracting the ego half-width)
F_D_RIGHT = 21  # right corridor edge at s(t) [m] (negative)
# --- heading direction, filled during generation without trigonometry (cos/sin of F_THETA) ---------
F_COS_THETA = 22  # cos(heading) [-]
F_SIN_THETA = 23  # sin(heading) [-]
# --- lateral acceleration, filled during generation (stage 2's AE and the feasibility check read it) ----------
F_A_LAT = 24   # lateral (normal) acceleration v^2 kappa = v * yaw rate [m/s^2]
N_FIELDS = 25

# --- obstacle arrays (ObstacleSet.as_kernel_arrays) ------------------------------------------------
# obs_state: float64 (K, n_steps, 4), step k at t0 + k*dt
O_X = 0
O_Y = 1
O_THETA = 2
O_V = 3
N_OBS_FIELDS = 4
# obs_cov: float64 (K, n_steps, 3): position covariance [sxx, sxy, syy] (SPEC §2)
C_XX = 0
C_XY = 1
C_YY = 2
# obs_geom: float64 (K, 3): [half_length, half_width, mass_kg]
G_HALF_LENGTH = 0
G_HALF_WIDTH = 1
G_MASS = 2
# obs_valid: uint8 (K, n_steps): 1 where the obstacle exists at that step (data may end early)
# obs_type: int64 (K,): ObstacleType value

# --- stage-2 (DCMM Cartesian) terms, the order of the six policy weights lambda -----------------
PHI_AE = 0     # acceleration energy  int (a^2 + (a_max / a_lat_max)^2 a_lat^2) dt
PHI_JM = 1     # jerk minimisation    int j^2 dt
PHI_VO = 2     # velocity optimality  int |v - v_des| dt + (v_T - v_des)^2
PHI_OPP = 3    # obstacle proximity   int 1 / max(clearance, 0.1)^2 dt
PHI_RFP = 4    # risk-field penalty   int risk mass over footprint dt
PHI_SC = 5     # social compliance    int (1 - t/T) / d_M dt
N_PHI = 6

# --- reference path + corridor (planner-core; ``ref``: float64 (N_REF_FIELDS, n_ref), uniform ds) ------
# Sample i sits at s = i * ds. Beyond both ends the path continues straight along its end tangent.
R_X = 0        # x [m]
R_Y = 1        # y [m]
R_THETA = 2    # heading [rad], unwrapped (continuous) along the path
R_KAPPA = 3    # curvature [1/m]
R_DKAPPA = 4   # d kappa / ds [1/m^2]
R_D_LEFT = 5   # left corridor edge [m] (lane edge, before the ego half-width)
R_D_RIGHT = 6  # right corridor edge [m]
R_COS = 7      # cos(theta) at the sample (look-ups rotate it exactly, not by interpolation)
R_SIN = 8      # sin(theta) at the sample
# the corridor edges as the footprint's front and rear corners see them: the edge at s + reach and s - reach,
# reach = half the ego's length (Corridor.kernel_array; equal to R_D_LEFT / R_D_RIGHT for reach 0 and for a disc)
R_D_LEFT_AHEAD = 9
R_D_LEFT_BEHIND = 10
R_D_RIGHT_AHEAD = 11
R_D_RIGHT_BEHIND = 12
N_REF_FIELDS = 13

# --- Frenet start / sampled state (planner-core; float64 (N_FRENET,)) ----------------------------
# [s, s_d, s_dd, d, d_prime, d_pprime]: lateral derivatives with respect to arc length (SPEC §3)
FS_S = 0
FS_S_D = 1
FS_S_DD = 2
FS_D = 3
FS_D_P = 4
FS_D_PP = 5
N_FRENET = 6

# --- obstacle cache (costs; cost_dcmm.prepare_obstacles fills ``obs_cache``: float64 (K, n_steps,
# N_OBS_CACHE) once per cycle, read by cost_dcmm.stage2_terms_cached; values per obstacle and step) -----
OC_AX_C = 0        # principal axis 1 of Sigma (the larger variance): cos of its angle
OC_AX_S = 1        # principal axis 1 of Sigma: sin of its angle
OC_K1 = 2          # 1 / (sqrt(2) sigma_1) [1/m], the erf scale along axis 1
OC_K2 = 3          # 1 / (sqrt(2) sigma_2) [1/m], the erf scale along axis 2
OC_TRACE = 4       # Tr Sigma [m^2]
OC_ICXX = 5        # (Sigma^-1)_xx [1/m^2]
OC_ICXY = 6        # (Sigma^-1)_xy [1/m^2]
OC_ICYY = 7        # (Sigma^-1)_yy [1/m^2]
OC_COS = 8         # cos(obstacle heading)
OC_SIN = 9         # sin(obstacle heading)
N_OBS_CACHE = 10

# --- obstacle lanes (cost_dcmm.prepare_obstacles fills ``obs_lanes``: float64 (K, N_OBS_LANES, n_lanes) once per
# cycle): one row per quantity, contiguous over the steps and padded to n_lanes = lanes_for(n_steps), so the
# stage-2 clearance loops run branch-free over whole SIMD vectors (cost_dcmm.nearest_clearance) ---------------
OL_X = 0           # obstacle centre x [m] (0 where absent)
OL_Y = 1           # obstacle centre y [m] (0 where absent)
OL_COS = 2         # cos(obstacle heading)
OL_SIN = 3         # sin(obstacle heading)
OL_VALID = 4       # 1.0 where the obstacle exists at the step, 0.0 where not and in the padding
N_OBS_LANES = 5

# --- stage-2 scratch ``s2``: float64 (N_S2, n_lanes), owned by the caller, rewritten by every evaluation --------
S2_X = 0           # the candidate's reference point x [m] (padding: its last state)
S2_Y = 1           # y [m]
S2_HX = 2          # heading direction cos(theta)
S2_HY = 3          # sin(theta)
S2_NEAR = 4        # nearest clearance over the obstacles at the step [m] (inf where none; padding inf)
S2_E2 = 5          # per obstacle: min over the circles of the squared outside distance [m^2]
S2_IN = 6          # per obstacle: min over the circles of the (non-positive) inside depth [m]
N_S2 = 7

#: SIMD width the lanes are padded to (8 doubles: one AVX-512 vector, two AVX2 vectors).
LANE_WIDTH = 8


def lanes_for(n_steps: int) -> int:
    """Padded length of a lane row for n_steps states (a multiple of LANE_WIDTH)."""
    return -(-int(n_steps) // LANE_WIDTH) * LANE_WIDTH
