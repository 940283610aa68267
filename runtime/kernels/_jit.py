"""The one source of Numba JIT flags for every planner kernel (STYLE: hot path apart from glue).

fastmath is on without ``nnan``/``ninf``: the planner checks its inputs and outputs for NaN and inf,
and those flags would let LLVM delete the checks.
"""

from __future__ import annotations

from numba import njit

FASTMATH_FLAGS = frozenset({"nsz", "arcp", "contract", "afn", "reassoc"})

#: Keyword arguments of every ``@njit`` in ``mhhtof.runtime.kernels``.
JIT = dict(cache=True, fastmath=set(FASTMATH_FLAGS), nogil=True, error_model="numpy")

__all__ = ["JIT", "FASTMATH_FLAGS", "njit"]
