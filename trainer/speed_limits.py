"""Speed limits along the reference path from CommonRoad's traffic signs (issue 9; the reward's over-speed term).

A lanelet's limit is the smallest value of the MAX_SPEED elements of the traffic signs it references
(``lanelet.traffic_signs`` -> ``lanelet_network.find_traffic_sign_by_id`` -> ``TrafficSignElement``), the
semantics of commonroad-io's own ``TrafficSignInterpreter.speed_limit``: a sign holds on the lanelets that
reference it, not on their successors. CommonRoad stores the value in m/s (``additional_values[0]``;
e.g. 13.8889 for 50 km/h). The element is recognised by its name, MAX_SPEED, in whichever country's enum it
comes (the interpreter knows six countries; the files here also use the Belgian, French, Italian and Argentine
enums); values that are not a positive finite number are ignored.

Along the path, sample i takes the smallest limit of the route lanelets whose polygon contains it; on a route
lanelet without a sign it has no sign limit (NaN here; the adapter fills in the profile's comfort speed,
``ScenarioWorld.speed_limit_mps``). A sample on no route lanelet — the straight extension beyond the map's
end, or a path bent a little past a lane edge — takes the value of the nearest sample that lies on one (the
road goes on as it was); with no sample on the route at all, every sample is NaN.

On the 63 vehicle files, 44 carry MAX_SPEED signs (982 elements; 1.94-50 m/s, mostly 8.33, 13.89 and 14.0).
On 38 of the 62 usable routes a sign covers part of the reference path, on 22 all of it (the T-junctions:
14.0 m/s, the USA_Lanker / USA_Peach files: 3.58-15.65 m/s); the other 24 (e.g. the inD recordings, the
GRC_NeaSmyrni files) have no sign on the route and use the comfort speed. Building the limits costs < 5 ms per
file (12,907 samples on DEU_AachenBendplatz-1: 1 ms).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: The traffic-sign element name that carries a maximum speed [m/s] in every country enum of commonroad-io.
MAX_SPEED_NAME = "MAX_SPEED"


def lanelet_speed_limit(network: object, lanelet: object) -> float | None:
    """The smallest MAX_SPEED [m/s] of the traffic signs ``lanelet`` references, or None without one."""
    limits = []
    for sign_id in getattr(lanelet, "traffic_signs", None) or ():
        sign = network.find_traffic_sign_by_id(sign_id)  # type: ignore[attr-defined]
        if sign is None:
            continue
        for element in sign.traffic_sign_elements:
            if getattr(element.traffic_sign_element_id, "name", None) != MAX_SPEED_NAME:
                continue
            values = element.additional_values
            try:
                value = float(values[0])
            except (TypeError, ValueError, IndexError):
                continue
            if math.isfinite(value) and value > 0.0:
                limits.append(value)
    return min(limits) if limits else None


def path_sign_speed_limits(network: object, lanelet_ids: Sequence[int], x: np.ndarray,
                           y: np.ndarray) -> np.ndarray:
    """(n,) [m/s] sign speed limit at the path samples (x[i], y[i]) in path order: the smallest limit of the
    lanelets among ``lanelet_ids`` (the route) whose polygon contains the sample, NaN on a route lanelet without
    a sign; a sample on no route lanelet takes the nearest covered sample's value (module docstring)."""
    import shapely

    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    out = np.full(x.shape, np.inf)
    covered = np.zeros(x.shape, dtype=bool)
    for lanelet_id in dict.fromkeys(int(i) for i in lanelet_ids):  # order kept, duplicates dropped
        lanelet = network.find_lanelet_by_id(lanelet_id)  # type: ignore[attr-defined]
        if lanelet is None:
            continue
        # a point on the edge between two lanelets belongs to both: the smaller limit wins
        inside = shapely.intersects_xy(shapely.make_valid(lanelet.polygon.shapely_object), x, y)
        covered |= inside
        limit = lanelet_speed_limit(network, lanelet)
        if limit is not None:
            out[inside] = np.minimum(out[inside], limit)
    out[~np.isfinite(out)] = np.nan
    if covered.any() and not covered.all():
        on = np.flatnonzero(covered)
        off = np.flatnonzero(~covered)
        right = np.clip(np.searchsorted(on, off), 0, on.size - 1)  # nearest covered index on either side
        left = np.clip(right - 1, 0, on.size - 1)
        nearest = np.where(np.abs(on[left] - off) <= np.abs(on[right] - off), on[left], on[right])
        out[off] = out[nearest]
    return out


__all__ = ["lanelet_speed_limit", "path_sign_speed_limits", "MAX_SPEED_NAME"]
