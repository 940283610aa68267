"""Numba kernels of the planner: private @njit functions over contiguous float64 arrays.

Public, validating wrappers live one level up (``mhhtof.runtime.planner`` and friends).
``layout`` fixes the array layouts every kernel shares.
"""
