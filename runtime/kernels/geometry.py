"""Exact circle–oriented-box geometry for collision checks and clearances (SPEC §5).

The ego footprint is covered by circles (centres on the heading axis, see ``EgoProfile.circle_offsets_m``);
obstacles are oriented rectangles (OBB). The circle–OBB signed distance below is exact, so a check
"clearance <= 0" built on covering circles is conservative: the circles contain the ego rectangle, hence
every overlap of the ego rectangle with an obstacle rectangle is also an overlap of some circle with it.

All functions are Numba kernels over scalars and contiguous float64 arrays; they allocate nothing.
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit


@njit(**JIT)
def point_obb_signed_distance(px: float, py: float, ox: float, oy: float, otheta: float,
                              half_length: float, half_width: float) -> float:
    """Signed distance [m] from point (px, py) to the rectangle centred at (ox, oy) with heading otheta.

    Positive outside (Euclidean distance to the boundary), negative inside (minus the depth to the
    nearest edge), zero on the boundary. Standard box signed-distance function in the box frame.
    """
    c = math.cos(otheta)
    s = math.sin(otheta)
    dx = px - ox
    dy = py - oy
    # centre in the box frame, folded into the first quadrant (the box is symmetric)
    qx = abs(c * dx + s * dy) - half_length
    qy = abs(-s * dx + c * dy) - half_width
    ex = qx if qx > 0.0 else 0.0
    ey = qy if qy > 0.0 else 0.0
    outside = math.sqrt(ex * ex + ey * ey)
    inside = qx if qx > qy else qy
    if inside > 0.0:
        inside = 0.0
    return outside + inside


@njit(**JIT)
def circle_obb_distance(cx: float, cy: float, r: float, ox: float, oy: float, otheta: float,
                        half_length: float, half_width: float) -> float:
    """Signed distance [m] from a circle (centre cx, cy; radius r) to an oriented rectangle.

    Distance from the centre to the rectangle minus r: negative when the two overlap. A centre inside the
    rectangle gives minus (penetration depth + r).
    """
    return point_obb_signed_distance(cx, cy, ox, oy, otheta, half_length, half_width) - r


@njit(**JIT)
def ego_obstacle_clearance_cs(x: float, y: float, hx: float, hy: float, circle_offsets: np.ndarray,
                              radius: float, ox: float, oy: float, oc: float, os: float, hl: float,
                              hw: float) -> float:
    """``ego_obstacle_clearance`` with the headings given as unit vectors: ego (hx, hy), obstacle (oc, os).

    For callers that already hold the cosines and sines (saves four trigonometric calls per pair).
    """
    best = np.inf
    for k in range(circle_offsets.shape[0]):
        off = circle_offsets[k]
        dx = x + off * hx - ox
        dy = y + off * hy - oy
        # centre in the box frame, folded into the first quadrant (as point_obb_signed_distance)
        qx = abs(oc * dx + os * dy) - hl
        qy = abs(-os * dx + oc * dy) - hw
        ex = qx if qx > 0.0 else 0.0
        ey = qy if qy > 0.0 else 0.0
        inside = qx if qx > qy else qy
        if inside > 0.0:
            inside = 0.0
        dist = math.sqrt(ex * ex + ey * ey) + inside - radius
        if dist < best:
            best = dist
    return best


@njit(**JIT)
def ego_obstacle_clearance(x: float, y: float, theta: float, circle_offsets: np.ndarray, radius: float,
                           ox: float, oy: float, otheta: float, hl: float, hw: float) -> float:
    """Clearance [m] between the ego's covering circles and one obstacle rectangle: min over circles.

    circle_offsets: float64 (n_circles,), centre k sits circle_offsets[k] metres along the heading theta
    from the ego reference point (x, y). Negative result = collision (conservative, see module docstring).
    """
    return ego_obstacle_clearance_cs(x, y, math.cos(theta), math.sin(theta), circle_offsets, radius, ox, oy,
                                     math.cos(otheta), math.sin(otheta), hl, hw)


__all__ = ["point_obb_signed_distance", "circle_obb_distance", "ego_obstacle_clearance",
           "ego_obstacle_clearance_cs"]
