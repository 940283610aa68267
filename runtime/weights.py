"""The policy's action acts on the six stage-2 cost weights (SPEC §9, paper eq. for lambda_i^t).

    lambda_t = clip(lambda_{t-1} + a ⊙ delta, lambda_min, lambda_max),   delta = 0.1 (lambda_max - lambda_min)

with a in [-1, 1]^6 (the action is clipped to that box first, so an out-of-range action cannot take a bigger
step than one delta) and lambda_0 = the defaults. The order of the six weights is the order of the stage-2
terms, ``runtime/kernels/layout.py`` PHI_AE ... PHI_SC.

Used by the training environment and by the runtime loop alike; ``update`` fills the weight vector in place
and allocates no array, so it can run every cycle.
"""

from __future__ import annotations

import math

import numpy as np

#: Number of cost weights the policy adjusts (= layout.N_PHI).
N_WEIGHTS = 6
#: Step size as a share of the weight range (SPEC §9: delta = 0.1 (lambda_max - lambda_min)).
DELTA_FRACTION = 0.1


def _as_weight_vector(values: object, name: str) -> np.ndarray:
    array = np.array(values, dtype=np.float64).reshape(-1)
    if array.shape != (N_WEIGHTS,):
        raise ValueError(f"{name} must have {N_WEIGHTS} entries, got shape {np.shape(values)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array


class WeightSchedule:
    """Holds the current lambda and applies the policy's action to it.

    ``lambda_default``, ``lambda_min``, ``lambda_max``: (6,) each, min <= default <= max.
    """

    def __init__(self, lambda_default: object, lambda_min: object, lambda_max: object) -> None:
        self.lambda_default = _as_weight_vector(lambda_default, "lambda_default")
        self.lambda_min = _as_weight_vector(lambda_min, "lambda_min")
        self.lambda_max = _as_weight_vector(lambda_max, "lambda_max")
        if np.any(self.lambda_min > self.lambda_max):
            raise ValueError("lambda_min must be <= lambda_max entry by entry")
        if np.any(self.lambda_default < self.lambda_min) or np.any(self.lambda_default > self.lambda_max):
            raise ValueError("lambda_default must lie in [lambda_min, lambda_max] entry by entry")
        self.delta = DELTA_FRACTION * (self.lambda_max - self.lambda_min)  # (6,)
        self.weights = self.lambda_default.copy()  # (6,), the current lambda_t
        self._step = np.empty(N_WEIGHTS, dtype=np.float64)  # scratch: the action as float64

    @classmethod
    def from_config(cls, config: object) -> "WeightSchedule":
        """From a ``PlannerConfig`` (its lambda_default, lambda_min, lambda_max)."""
        return cls(config.lambda_default, config.lambda_min, config.lambda_max)  # type: ignore[attr-defined]

    def reset(self) -> np.ndarray:
        """lambda_0 = defaults; returns the weight vector (the same array every time)."""
        self.weights[:] = self.lambda_default
        return self.weights

    def update(self, action: np.ndarray) -> np.ndarray:
        """lambda_t = clip(lambda_{t-1} + clip(a, -1, 1) ⊙ delta, min, max), in place; returns the weights.

        A non-finite action entry counts as 0 (the weight stays), so a broken policy output cannot poison
        the planner's weights.
        """
        step = self._step
        step[:] = action
        # per entry, in Python floats (six of them: cheaper than five NumPy calls; the same IEEE operations)
        w, lo, hi, delta = self.weights, self.lambda_min.tolist(), self.lambda_max.tolist(), self.delta.tolist()
        for k, a in enumerate(step.tolist()):
            a = min(max(a, -1.0), 1.0) if math.isfinite(a) else 0.0
            w[k] = min(max(w[k] + a * delta[k], lo[k]), hi[k])
        return self.weights


__all__ = ["WeightSchedule", "N_WEIGHTS", "DELTA_FRACTION"]
