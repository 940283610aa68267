"""The one source of Numba JIT flags for every planner kernel (STYLE: hot path apart from glue).

``njit`` is Numba's, or in a process that runs on the ahead-of-time extension (``runtime/kernel_backend.py``)
the decorator that puts the extension's compiled kernels in place of the Python functions.

fastmath is on without ``nnan``/``ninf``: the planner checks its inputs and outputs for NaN and inf,
and those flags would let LLVM delete the checks.
"""

from __future__ import annotations

from mhhtof.runtime import kernel_backend as _backend

if _backend.active() == "aot":
    # the ahead-of-time extension (runtime/kernel_backend.py): numba is not imported; the same flags below are
    # the ones runtime/aot_build.py compiled each kernel with
    njit = _backend.aot_njit
else:
    from numba import njit

FASTMATH_FLAGS = frozenset({"nsz", "arcp", "contract", "afn", "reassoc"})

#: Keyword arguments of every ``@njit`` in ``mhhtof.runtime.kernels``.
JIT = dict(cache=True, fastmath=set(FASTMATH_FLAGS), nogil=True, error_model="numpy")

#: ``JIT`` without Numba's reference counting (NRT) in the kernel itself, for the cycle kernels that create no
#: array (every buffer is preallocated and owned by the caller, who holds it for the whole call). Helpers
#: inlined at the IR level (inline="always") rebind each array argument, and every rebinding costs an atomic
#: NRT_incref/NRT_decref pair that LLVM's refcount pruning cannot remove across the inlined branches: ~20
#: pairs per candidate, 18 % of a 10,000-candidate cycle (perf). Such a kernel must not allocate or return an
#: array; the helpers it calls without inlining keep their own reference counting.
JIT_NO_NRT = dict(JIT, _nrt=False)

__all__ = ["JIT", "JIT_NO_NRT", "FASTMATH_FLAGS", "njit"]
