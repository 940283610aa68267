"""CostConfig (SPEC §6-8 constants): validation and the packing of the kernel parameter vectors."""

from __future__ import annotations

import dataclasses
import inspect
import math

import numpy as np
import pytest

from mhhtof.runtime.cost_config import CostConfig
from mhhtof.runtime.kernels import cost_dcmm, cost_mto, risk
from mhhtof.runtime.profiles import PEDESTRIAN, VEHICLE


def test_defaults_are_valid_frozen_and_documented():
    cfg = CostConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.b_type_per_s2 = 2.0  # type: ignore[misc]
    text = inspect.getsource(CostConfig)   # every field carries an attribute docstring (unit and meaning)
    for f in dataclasses.fields(CostConfig):
        after = text.split(f"    {f.name}:", 1)[1].split("\n", 2)[1]
        assert after.strip().startswith('"""'), f"field {f.name} needs a docstring"


@pytest.mark.parametrize("field", [f.name for f in dataclasses.fields(CostConfig)])
def test_non_finite_values_are_rejected_naming_the_field(field):
    for bad in (math.nan, math.inf, "1.0", True):
        with pytest.raises(ValueError, match=field):
            CostConfig(**{field: bad})


@pytest.mark.parametrize("field,bad", [
    ("b_safe_s_m", 0.0), ("b_safe_d_m", -1.0), ("eps_theta_mps", 0.0), ("influence_radius_m", -5.0),
    ("eps_lane_m", 0.0), ("g_mps2", 0.0), ("v_law_mps", 0.0), ("mto_reference_fraction", 0.0),
    ("eta_s", -0.1), ("lambda_s_s2", -1.0), ("k_j", -1.0), ("w_mto", -0.5), ("opp_clearance_floor_m", 0.0),
    ("sc_sigma_v_mps", 0.0), ("rfp_cutoff_sigmas", 0.0), ("risk_cutoff_sigmas", -7.0), ("harm_width_vru_mps", 0.0),
    ("lane_force_sign", 0.5), ("cross_slope_sin", 1.5), ("rfp_reference_mass", -0.01),
])
def test_out_of_range_values_are_rejected_naming_the_field(field, bad):
    with pytest.raises(ValueError, match=field):
        CostConfig(**{field: bad})


def test_zero_is_allowed_where_it_switches_a_term_off():
    cfg = CostConfig(eta_s=0.0, eta_d=0.0, b_type_per_s2=0.0, lambda_s_s2=0.0, lambda_u_per_s2=0.0, w_mto=0.0,
                     lane_force_sign=-1.0, cross_slope_sin=-0.1)
    assert cfg.w_mto == 0.0


def test_for_profile_and_overrides():
    ped = CostConfig.for_profile("pedestrian", eta_s=0.7)
    assert ped.b_safe_s_m < CostConfig().b_safe_s_m and ped.eta_s == 0.7
    assert CostConfig.for_profile("vehicle") == CostConfig()
    with pytest.raises(ValueError, match="name"):
        CostConfig.for_profile("bicycle")
    with pytest.raises(ValueError, match="no_such_field"):
        CostConfig.for_profile("vehicle", no_such_field=1.0)


@pytest.mark.parametrize("profile", [VEHICLE, PEDESTRIAN], ids=["vehicle", "pedestrian"])
def test_parameter_vectors(profile):
    cfg = CostConfig()
    m = cfg.mto_params(profile)
    assert m.shape == (cost_mto.N_MTO_PARAMS,) and m.dtype == np.float64 and np.all(np.isfinite(m))
    assert m[cost_mto.MTO_M_EGO] == profile.mass_kg
    assert m[cost_mto.MTO_LAMBDA_S] == pytest.approx(cfg.lambda_s_s2 * profile.mass_kg)
    assert m[cost_mto.MTO_E_REF] == pytest.approx(0.5 * profile.mass_kg * profile.v_desired_mps ** 2)
    d = cfg.dcmm_params(profile)
    assert d.shape == (cost_dcmm.N_DCMM_PARAMS,) and np.all(np.isfinite(d)) and np.all(d[:13] > 0)
    assert d[cost_dcmm.DCMM_REF_AE] == pytest.approx(0.25 * profile.a_max_mps2 ** 2)
    assert d[cost_dcmm.DCMM_OPP_FLOOR] == 0.1
    r = cfg.risk_params(profile)
    assert r.shape == (risk.N_RISK_PARAMS,) and np.all(np.isfinite(r))
    for vec, idx in ((d, (cost_dcmm.DCMM_EGO_HALF_LENGTH, cost_dcmm.DCMM_EGO_HALF_WIDTH, cost_dcmm.DCMM_EGO_DISC)),
                     (r, (risk.RISK_EGO_HALF_LENGTH, risk.RISK_EGO_HALF_WIDTH, risk.RISK_EGO_DISC))):
        if profile.disc:
            assert tuple(vec[list(idx)]) == (0.35, 0.35, 1.0)
        else:
            assert tuple(vec[list(idx)]) == (profile.length_m / 2, profile.width_m / 2, 0.0)
    # the pedestrian ego is a vulnerable road user: its own harm curve is the VRU one
    vru = profile is PEDESTRIAN
    assert r[risk.RISK_EGO_V50] == (cfg.harm_v50_vru_mps if vru else cfg.harm_v50_occupant_mps)


def test_index_constants_are_dense_and_unique():
    for mod, prefix, n in ((cost_mto, "MTO_", cost_mto.N_MTO_PARAMS), (cost_dcmm, "DCMM_", cost_dcmm.N_DCMM_PARAMS),
                           (risk, "RISK_", risk.N_RISK_PARAMS)):
        values = sorted(getattr(mod, k) for k in dir(mod) if k.startswith(prefix))
        assert values == list(range(n)), mod.__name__
