"""lambda update (SPEC §9): lambda_t = clip(lambda_{t-1} + a * delta, min, max), delta = 0.1 (max - min)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.weights import WeightSchedule


def test_update_steps_by_delta_and_clips():
    sched = WeightSchedule([1.0] * 6, [0.0] * 6, [5.0] * 6)
    np.testing.assert_allclose(sched.delta, 0.5)
    w = sched.update(np.array([1.0, -1.0, 0.5, 0.0, 3.0, -3.0]))
    np.testing.assert_allclose(w, [1.5, 0.5, 1.25, 1.0, 1.5, 0.5])  # out-of-box actions act as +-1
    for _ in range(20):
        sched.update(np.array([1.0, -1.0, 0.0, 0.0, 0.0, 0.0]))
    assert sched.weights[0] == 5.0 and sched.weights[1] == 0.0


def test_reset_returns_defaults_in_the_same_array():
    sched = WeightSchedule.from_config(PlannerConfig.for_profile("vehicle"))
    w0 = sched.reset()
    sched.update(np.ones(6))
    assert sched.reset() is w0
    np.testing.assert_array_equal(w0, PlannerConfig.for_profile("vehicle").lambda_default)


def test_non_finite_action_keeps_the_weight():
    sched = WeightSchedule([1.0] * 6, [0.0] * 6, [5.0] * 6)
    w = sched.update(np.array([math.nan, math.inf, -math.inf, 0.0, 0.0, 0.0]))
    np.testing.assert_array_equal(w, 1.0)


@pytest.mark.parametrize("args, match", [
    (([1.0] * 5, [0.0] * 6, [5.0] * 6), "lambda_default"),
    (([1.0] * 6, [2.0] * 6, [5.0] * 6), "lambda_default"),
    (([1.0] * 6, [0.0] * 6, [math.nan] * 6), "lambda_max"),
])
def test_rejects_bad_bounds(args, match):
    with pytest.raises(ValueError, match=match):
        WeightSchedule(*args)


def test_policy_interface_modules_import_no_trainer_stack():
    """observation, weights and the ONNX runner run on the device: numpy (and onnxruntime) only."""
    import subprocess
    import sys

    code = ("import sys, mhhtof.runtime.observation, mhhtof.runtime.weights, mhhtof.runtime.onnx_policy\n"
            "bad = [m for m in ('torch', 'gymnasium', 'stable_baselines3', 'commonroad', 'onnx') if m in sys.modules]\n"
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""


def test_update_is_the_vectorised_formula_bit_for_bit():
    """lambda_t = clip(lambda_{t-1} + clip(nan_to_num(a), -1, 1) * delta, min, max), written with NumPy here,
    over random actions with out-of-range, NaN and infinite entries."""
    cfg = PlannerConfig.for_profile("vehicle")
    sched = WeightSchedule.from_config(cfg)
    ref = sched.weights.copy()
    rng = np.random.default_rng(7)
    for _ in range(2000):
        action = rng.normal(0.0, 1.5, 6).astype(np.float32)
        action[rng.random(6) < 0.05] = np.nan
        action[rng.random(6) < 0.03] = np.inf
        action[rng.random(6) < 0.03] = -np.inf
        step = np.clip(np.nan_to_num(action.astype(np.float64), nan=0.0, posinf=0.0, neginf=0.0), -1.0, 1.0)
        ref = np.clip(ref + step * sched.delta, sched.lambda_min, sched.lambda_max)
        got = sched.update(action)
        assert got is sched.weights and got.tobytes() == ref.tobytes()
