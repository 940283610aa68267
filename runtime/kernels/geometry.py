"""Exact circle–oriented-box geometry for collision checks and clearances (SPEC §5).

The ego footprint is covered by circles (centres on the heading axis, see ``EgoProfile.circle_offsets_m``);
obstacles are oriented rectangles (OBB). The circle–OBB signed distance below is exact, so a check
"clearance <= 0" built on covering circles is conservative: the circles contain the ego rectangle, hence
every overlap of the ego rectangle with an obstacle rectangle is also an overlap of some circle with it. A
single circle at offset 0 gives the plain circle–OBB distance.

All functions are Numba kernels over scalars and contiguous float64 arrays; they allocate nothing.
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit


@njit(inline="always", **JIT)
def box_distance_parts(dx: float, dy: float, oc: float, os: float, half_length: float,
                       half_width: float) -> tuple[float, float]:
    """The box signed distance of a point in two parts: (squared distance outside, depth inside <= 0).

    (dx, dy) = point - box centre, (oc, os) = the box heading's (cos, sin). The point is turned into the box
    frame and folded into the first quadrant (the box is symmetric): q = |R^T (dx, dy)| - (hl, hw). Outside,
    the distance to the boundary is |max(q, 0)| and the depth 0; inside, the distance is 0 and the depth
    max(qx, qy) (minus the distance to the nearest edge). The signed distance is sqrt(outside^2) + depth.
    The one statement of this formula: ``ego_obstacle_clearance_cs`` and the cycle's vectorised clearance pass
    (cost_dcmm.nearest_clearance, which keeps the parts apart to take one square root per step) inline it.
    """
    qx = abs(oc * dx + os * dy) - half_length
    qy = abs(-os * dx + oc * dy) - half_width
    ex = qx if qx > 0.0 else 0.0
    ey = qy if qy > 0.0 else 0.0
    depth = qx if qx > qy else qy
    depth = depth if depth < 0.0 else 0.0
    return ex * ex + ey * ey, depth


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
        outside2, depth = box_distance_parts(x + off * hx - ox, y + off * hy - oy, oc, os, hl, hw)
        dist = math.sqrt(outside2) + depth - radius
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


@njit(inline="always", **JIT)
def boxes_overlap(dx: float, dy: float, c1: float, s1: float, hl1: float, hw1: float, c2: float, s2: float,
                  hl2: float, hw2: float) -> bool:
    """Whether two oriented rectangles overlap (touching counts), by the separating-axis test on their four
    edge normals. (dx, dy) = centre 2 - centre 1, (c, s) each heading's (cos, sin), hl/hw the half sizes.
    Exact: the covering circles overstate a car's footprint by ~0.35 m at each end, which matters when an
    emergency stop ends just short of an obstacle (emergency.py)."""
    for axis in range(4):
        if axis == 0:
            ax, ay = c1, s1
        elif axis == 1:
            ax, ay = -s1, c1
        elif axis == 2:
            ax, ay = c2, s2
        else:
            ax, ay = -s2, c2
        d = abs(dx * ax + dy * ay)
        r1 = hl1 * abs(c1 * ax + s1 * ay) + hw1 * abs(-s1 * ax + c1 * ay)
        r2 = hl2 * abs(c2 * ax + s2 * ay) + hw2 * abs(-s2 * ax + c2 * ay)
        if d > r1 + r2:
            return False
    return True


__all__ = ["box_distance_parts", "ego_obstacle_clearance", "ego_obstacle_clearance_cs", "boxes_overlap"]
