"""Constants of the planner's costs: MTO (SPEC §6), DCMM stages 1 and 2 (SPEC §7) and risk (SPEC §8).

``CostConfig`` is a frozen dataclass embedded in ``PlannerConfig.costs``. The kernels take the constants as
float64 vectors packed by ``mto_params`` / ``dcmm_params`` / ``risk_params``; the index constants of those
vectors live at the top of the kernel modules (``cost_mto.MTO_*``, ``cost_dcmm.DCMM_*``, ``risk.RISK_*``).
The stage-1 weights (k_j ... w_mto) are read by the planner, which packs them for the cycle kernel itself.

The paper gives no values for its MTO constants; the defaults below are ours and chosen so that every term
is of the order of the kinetic-energy term for a typical candidate (each choice is documented on its field).

Mass scaling. The ego energy terms of the Lagrangian (smoothness, perception) are given *per kilogram of ego
mass* and multiplied by m_i when packed, so that the normalised S_mto means the same for a 1500 kg vehicle and
an 80 kg pedestrian. Reference scales are fixed per profile (SPEC §6/§7: "a fixed reference scale"); those
that grow with the horizon H are stored as rates and multiplied by H = (n_steps - 1) * dt inside the kernels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np


def _profile_is_vulnerable(profile: Any) -> bool:
    """True when the ego itself is a vulnerable road user (the assistive pedestrian profile)."""
    return bool(getattr(profile, "disc", False)) or getattr(profile, "name", "") == "pedestrian"


def _pack_footprint(profile: Any, p: np.ndarray, i_hl: int, i_hw: int, i_disc: int) -> None:
    """Ego footprint for the Gaussian masses: half length, half width [m], disc flag (radius = half width)."""
    if getattr(profile, "disc", False):
        p[i_hl] = p[i_hw] = 0.5 * float(profile.width_m)
        p[i_disc] = 1.0
    else:
        p[i_hl] = 0.5 * float(profile.length_m)
        p[i_hw] = 0.5 * float(profile.width_m)
        p[i_disc] = 0.0


@dataclass(frozen=True)
class CostConfig:
    """Every constant of the MTO, DCMM and risk costs (SPEC §6-8), with units."""

    # ---- MTO: obstacle interaction force (paper eq. 21-23) ---------------------------------------------
    b_safe_s_m: float = 2.0
    """B_safe,s [m]: longitudinal safety buffer added to the longitudinal distance r_ij,s (eq. rs_rd_def)."""
    b_safe_d_m: float = 1.0
    """B_safe,d [m]: lateral safety buffer added to the lateral distance r_ij,d (eq. rs_rd_def)."""
    eta_s: float = 0.5
    """eta_s [-]: anisotropy of r_s, weight of (1 - cos theta_ij) (eq. rs_rd_def)."""
    eta_d: float = 0.5
    """eta_d [-]: anisotropy of r_d, weight of sin^2 theta_ij (eq. rs_rd_def)."""
    eps_theta_mps: float = 0.1
    """epsilon [m/s] of eq. theta_def, cos theta_ij = v_s / (|v_s| + eps) n_ij,s (keeps it defined at rest)."""
    influence_radius_m: float = 30.0
    """Only obstacles whose centre is within this distance of the ego count for F_obs and Tr Sigma [m]."""
    # ---- MTO: assistance forces (F_asst) -------------------------------------------------------------
    b_type_per_s2: float = 1.0
    """B_type [1/s^2]: lane-boundary shape constant of F_lane = m B_type (w/2 - |d|) d / sqrt(d^2 + eps^2)."""
    eps_lane_m: float = 0.05
    """epsilon [m] of the smoothed sign d / sqrt(d^2 + eps^2) in F_lane."""
    lane_force_sign: float = 1.0
    """+1: F_lane exactly as the paper writes it (inside the lane it points away from the centre); -1: the
    opposite sign, a force restoring towards the corridor centre. Must be +1 or -1."""
    g_mps2: float = 9.81
    """Gravity g [m/s^2] of the terrain force F_ter,s = m g sin(phi)."""
    b_bump: float = 0.0
    """B_bump [-]: bump/slope factor of sin(phi) = lambda_ter B_bump v_desired / v_law; 0 = flat ground."""
    lambda_ter: float = 1.0
    """lambda [-] of sin(phi) = lambda_ter B_bump v_desired / v_law (the paper's unnamed lambda)."""
    v_law_mps: float = 13.9
    """v_law [m/s]: the prescribed (legal) speed in sin(phi)."""
    cross_slope_sin: float = 0.0
    """sin of the cross slope for the lateral terrain force F_ter,d = m g sin(cross slope) [-]; 0 = flat."""
    # ---- MTO: regularisation and normalisation --------------------------------------------------------
    lambda_s_s2: float = 1.0
    """lambda_s per kg of ego mass [s^2]: lambda_s = m_i * this, so lambda_s |v_dot|^2 is an energy [J]."""
    lambda_u_per_s2: float = 1.0
    """lambda_u per kg of ego mass [1/s^2]: lambda_u = m_i * this, lambda_u Tr Sigma [J]."""
    mto_reference_fraction: float = 1.0
    """S_mto is divided by (this * 1/2 m_i v_desired^2) * H: 1.0 means cruising at the profile's desired
    speed with no forces gives a normalised S_mto of about 1 [-]."""
    # ---- DCMM stage 1 (Frenet ranking, SPEC §7) -------------------------------------------------------
    k_j: float = 0.1
    """k_j: weight of the squared jerk integrals of J_d (d'''(s)^2 ds) and J_s (s'''(t)^2 dt)."""
    k_t: float = 0.1
    """k_T [1/s]: weight of the manoeuvre time T in J_d and J_s."""
    k_d: float = 1.0
    """k_d [1/m^2]: weight of the end offset d_T^2 in J_d."""
    k_v: float = 1.0
    """k_v [s^2/m^2]: weight of (s_dot_T - v_desired)^2 in J_s."""
    k_s: float = 1.0
    """k_s [-]: weight of J_s in J1 = J_d + k_s J_s + w_mto S_mto."""
    w_mto: float = 1.0
    """w_mto [-]: weight of the normalised S_mto in J1."""
    # ---- DCMM stage 2 reference scales (each phi is divided by its scale, SPEC §7) --------------------
    ae_reference_fraction: float = 0.25
    """AE scale = this * a_max^2 * H: 0.25 = half the comfort acceleration held the whole horizon [-]."""
    jm_reference_fraction: float = 0.25
    """JM scale = this * j_max^2 * H: 0.25 = half the comfort jerk held the whole horizon [-]."""
    vo_reference_fraction: float = 0.25
    """VO scale = this * (v_desired H + v_desired^2): a speed error of a quarter of v_desired [-]."""
    opp_reference_clearance_widths: float = 1.0
    """OPP scale = H / (this * ego width)^2: a clearance of one ego width held the whole horizon [-]."""
    rfp_reference_mass: float = 0.01
    """RFP scale = this * H: risk-field mass 0.01 over the footprint the whole horizon [-]."""
    sc_reference_inverse_distance: float = 1.0 / 6.0
    """SC scale = this * H: 1/d_M = 1/3 under the linearly decaying weight (mean weight 1/2) [-]."""
    opp_clearance_floor_m: float = 0.1
    """Floor of the clearance in OPP = int 1 / max(clearance, floor)^2 dt [m] (SPEC §7)."""
    opp_cutoff_m: float = 30.0
    """OPP ignores an obstacle whose footprint is certainly farther than this from the ego footprint [m];
    a step with none left adds 0 (it would add at most 1/cutoff^2)."""
    sc_cutoff_m: float = 30.0
    """SC ignores obstacles whose centre is farther than this from the ego centre [m]."""
    sc_sigma_v_mps: float = 1.0
    """Velocity standard deviation [m/s] of the velocity part of SC's Mahalanobis distance."""
    sc_distance_floor: float = 0.1
    """Floor of the Mahalanobis distance d_M in SC's 1/d_M [-] (avoids division by zero)."""
    rfp_cutoff_sigmas: float = 5.0
    """RFP skips an obstacle whose mean is more than this many standard deviations (sqrt Tr Sigma) beyond
    the ego footprint: the neglected mass is below Phi(-5) = 2.9e-7 per obstacle and step, 3e-5 of the RFP
    reference mass; RFP runs for every candidate, so the cut-off trades that for speed [-]."""
    risk_cutoff_sigmas: float = 7.0
    """The risk metric skips an obstacle whose mean is more than this many standard deviations beyond the
    collision region: neglected probability below Phi(-7) = 1.3e-12 [-]."""
    rfp_slabs: int = 2
    """Slabs of RFP's Gaussian-mass bound over the footprint (kernels/risk.py): 3 n + 1 erfc calls per near
    obstacle and step; exact for an ego aligned with the obstacle, else an over-estimate shrinking with n.
    RFP is a cost term and runs for every candidate, so it uses fewer slabs than the risk metric [-]."""
    risk_slabs: int = 6
    """Slabs of the collision-probability bound (kernels/risk.py) for the ego/obstacle risk [-]."""
    # ---- risk: harm from impact speed (SPEC §8) -------------------------------------------------------
    harm_v50_occupant_mps: float = 14.0
    """Delta-v [m/s] at which the harm probability of a vehicle occupant is 1/2 (car/truck/bus/unknown/
    static and the vehicle ego)."""
    harm_width_occupant_mps: float = 3.0
    """Logistic width [m/s] of the occupant harm curve 1 / (1 + exp(-(dv - v50) / width))."""
    harm_v50_vru_mps: float = 6.0
    """Delta-v [m/s] at which the harm probability of a vulnerable road user (pedestrian, bicycle,
    motorcycle, and the pedestrian ego) is 1/2; lower than the occupant's: VRU harm is heavier."""
    harm_width_vru_mps: float = 2.0
    """Logistic width [m/s] of the VRU harm curve."""

    def __post_init__(self) -> None:
        nonneg = {"eta_s", "eta_d", "b_type_per_s2", "b_bump", "lambda_ter", "lambda_s_s2", "lambda_u_per_s2",
                  "k_j", "k_t", "k_d", "k_v", "k_s", "w_mto"}
        signed = {"cross_slope_sin", "lane_force_sign"}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"CostConfig.{f.name} must be a finite number, got {value!r}")
            if f.name in signed:
                continue
            if f.name in nonneg:
                if value < 0:
                    raise ValueError(f"CostConfig.{f.name} must be >= 0, got {value!r}")
            elif value <= 0:
                raise ValueError(f"CostConfig.{f.name} must be > 0, got {value!r}")
        for name in ("rfp_slabs", "risk_slabs"):
            value = getattr(self, name)
            if not isinstance(value, int) or not 1 <= value <= 32:
                raise ValueError(f"CostConfig.{name} must be an int in [1, 32], got {value!r}")
        if self.lane_force_sign not in (1.0, -1.0):
            raise ValueError(f"CostConfig.lane_force_sign must be +1 or -1, got {self.lane_force_sign!r}")
        if abs(self.cross_slope_sin) > 1.0:
            raise ValueError(f"CostConfig.cross_slope_sin must lie in [-1, 1], got {self.cross_slope_sin!r}")

    @classmethod
    def for_profile(cls, name: str, **overrides: Any) -> "CostConfig":
        """Defaults for the built-in profile ``"vehicle"`` or ``"pedestrian"``, then ``overrides``.

        The pedestrian halves the MTO safety buffers (a walker keeps about a step, not a car length, from
        others), uses its own maximum speed as v_law and one RFP slab (see below); everything else is shared.
        """
        if name == "vehicle":
            base: dict[str, Any] = {}
        elif name == "pedestrian":
            # rfp_slabs 1: for a disc footprint two slabs give the same boxes as one (each half-slab spans the
            # disc's full height at its centre line), at 7 instead of 4 erfc calls
            base = {"b_safe_s_m": 1.0, "b_safe_d_m": 0.5, "v_law_mps": 1.8, "rfp_slabs": 1}
        else:
            raise ValueError(f"CostConfig.for_profile: name must be 'vehicle' or 'pedestrian', got {name!r}")
        names = {f.name for f in fields(cls)}
        for key in overrides:
            if key not in names:
                raise ValueError(f"CostConfig has no field {key!r}")
        base.update(overrides)
        return cls(**base)

    # ---- packing for the kernels ----------------------------------------------------------------------
    def mto_params(self, profile: Any) -> np.ndarray:
        """float64 (cost_mto.N_MTO_PARAMS,) for ``cost_mto.mto_cost`` (indices ``cost_mto.MTO_*``).

        ``MTO_V_DESIRED`` holds the profile's desired speed; the planner may overwrite it per cycle (it only
        enters the terrain force). The reference energy stays fixed per profile.
        """
        from mhhtof.runtime.kernels import cost_mto as k

        m = float(profile.mass_kg)
        v_ref = max(float(profile.v_desired_mps), 0.1)  # a stand-still profile still needs a finite scale
        p = np.zeros(k.N_MTO_PARAMS)
        p[k.MTO_M_EGO] = m
        p[k.MTO_B_SAFE_S] = self.b_safe_s_m
        p[k.MTO_B_SAFE_D] = self.b_safe_d_m
        p[k.MTO_ETA_S] = self.eta_s
        p[k.MTO_ETA_D] = self.eta_d
        p[k.MTO_EPS_THETA] = self.eps_theta_mps
        p[k.MTO_RADIUS] = self.influence_radius_m
        p[k.MTO_B_TYPE] = self.b_type_per_s2
        p[k.MTO_EPS_LANE] = self.eps_lane_m
        p[k.MTO_LANE_SIGN] = self.lane_force_sign
        p[k.MTO_G] = self.g_mps2
        p[k.MTO_TER_GAIN] = self.lambda_ter * self.b_bump / self.v_law_mps
        p[k.MTO_V_DESIRED] = float(profile.v_desired_mps)
        p[k.MTO_SIN_CROSS] = self.cross_slope_sin
        p[k.MTO_LAMBDA_S] = self.lambda_s_s2 * m
        p[k.MTO_LAMBDA_U] = self.lambda_u_per_s2 * m
        p[k.MTO_E_REF] = self.mto_reference_fraction * 0.5 * m * v_ref * v_ref
        return p

    def dcmm_params(self, profile: Any) -> np.ndarray:
        """float64 (cost_dcmm.N_DCMM_PARAMS,) for ``cost_dcmm.stage2_terms`` (indices ``cost_dcmm.DCMM_*``).

        Stage 1 (k_j ... w_mto) is computed by the cycle kernel from the fields directly.
        """
        from mhhtof.runtime.kernels import cost_dcmm as k

        v_ref = max(float(profile.v_desired_mps), 0.1)
        width = float(profile.width_m)
        p = np.zeros(k.N_DCMM_PARAMS)
        p[k.DCMM_REF_AE] = self.ae_reference_fraction * float(profile.a_max_mps2) ** 2
        p[k.DCMM_REF_JM] = self.jm_reference_fraction * float(profile.j_max_mps3) ** 2
        p[k.DCMM_REF_VO_SPEED] = v_ref
        p[k.DCMM_REF_VO_FRACTION] = self.vo_reference_fraction
        p[k.DCMM_REF_OPP] = 1.0 / (self.opp_reference_clearance_widths * width) ** 2
        p[k.DCMM_REF_RFP] = self.rfp_reference_mass
        p[k.DCMM_REF_SC] = self.sc_reference_inverse_distance
        p[k.DCMM_OPP_FLOOR] = self.opp_clearance_floor_m
        p[k.DCMM_OPP_CUTOFF] = self.opp_cutoff_m
        p[k.DCMM_SC_CUTOFF] = self.sc_cutoff_m
        p[k.DCMM_SC_SIGMA_V] = self.sc_sigma_v_mps
        p[k.DCMM_SC_FLOOR] = self.sc_distance_floor
        p[k.DCMM_GAUSS_CUTOFF] = self.rfp_cutoff_sigmas
        _pack_footprint(profile, p, k.DCMM_EGO_HALF_LENGTH, k.DCMM_EGO_HALF_WIDTH, k.DCMM_EGO_DISC)
        p[k.DCMM_RFP_SLABS] = self.rfp_slabs
        # AE weighs each acceleration by its comfort limit: a^2 + (a_max / a_lat_max)^2 a_lat^2
        p[k.DCMM_AE_LAT_WEIGHT] = (float(profile.a_max_mps2) / float(profile.a_lat_max_mps2)) ** 2
        return p

    def risk_params(self, profile: Any) -> np.ndarray:
        """float64 (risk.N_RISK_PARAMS,) for ``risk.trajectory_risk`` (indices ``risk.RISK_*``)."""
        from mhhtof.runtime.kernels import risk as k

        p = np.zeros(k.N_RISK_PARAMS)
        p[k.RISK_M_EGO] = float(profile.mass_kg)
        if _profile_is_vulnerable(profile):
            p[k.RISK_EGO_V50] = self.harm_v50_vru_mps
            p[k.RISK_EGO_WIDTH] = self.harm_width_vru_mps
        else:
            p[k.RISK_EGO_V50] = self.harm_v50_occupant_mps
            p[k.RISK_EGO_WIDTH] = self.harm_width_occupant_mps
        p[k.RISK_OCC_V50] = self.harm_v50_occupant_mps
        p[k.RISK_OCC_WIDTH] = self.harm_width_occupant_mps
        p[k.RISK_VRU_V50] = self.harm_v50_vru_mps
        p[k.RISK_VRU_WIDTH] = self.harm_width_vru_mps
        p[k.RISK_GAUSS_CUTOFF] = self.risk_cutoff_sigmas
        _pack_footprint(profile, p, k.RISK_EGO_HALF_LENGTH, k.RISK_EGO_HALF_WIDTH, k.RISK_EGO_DISC)
        p[k.RISK_SLABS] = self.risk_slabs
        return p


__all__ = ["CostConfig"]
