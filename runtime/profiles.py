"""Ego profiles (SPEC §1): the two bodies the planner can move, with their comfort limits.

``vehicle`` reproduces the paper on CommonRoad (vehicle type 2, 4.508 m x 1.61 m); ``pedestrian`` is the
assistive default (a disc of radius 0.35 m).

Covering circles. The footprint is covered by ``n_circles`` equal circles whose centres lie on the
longitudinal axis: the rectangle is cut into ``n`` equal slices of length L/n and each slice is covered by
the circle through its corners, r = sqrt((L / 2n)^2 + (W / 2)^2). The union of the circles contains the
rectangle (every point of a slice is at most r from that slice's centre), so a collision test with the
circles is conservative. Offsets are measured from the footprint centre, which is the ego reference point
(CommonRoad's convention for the state position).

Two sets of bounds (SPEC §5 gives the comfort ones; issue 8 adds the physical ones):

| bound | vehicle | pedestrian | what it limits |
|---|---|---|---|
| ``a_max_mps2`` | 3.0 | 0.8 | comfort tangential acceleration and braking |
| ``a_lat_max_mps2`` | 4.0 | 1.6 | comfort lateral acceleration v^2 kappa (a car: ~0.4 g, the upper end of comfortable urban cornering; a walker: twice its a_max, the value the yaw-rate limit was derived with before) |
| ``j_max_mps3`` | 6.0 | 1.5 | comfort jerk |
| ``yaw_rate_max_radps`` | 0.894 | 1.789 | comfort yaw rate, derived (below) |
| ``a_max_phys_mps2`` | 8.0 | 3.0 | physical braking / acceleration (tyre-road friction ~0.8 g; a walker's hard stop) |
| ``a_lat_max_phys_mps2`` | 8.0 | 3.0 | physical lateral acceleration (the same friction circle) |
| ``j_max_phys_mps3`` | 25.0 | 10.0 | physical jerk (full braking within ~0.3 s) |
| ``kappa_max_per_m`` | 0.2 | 2.0 | curvature (the steering geometry: the same for both sets) |

The comfort set is what the planner's normal cluster must satisfy (feasibility.py). The physical set is used only
when no comfort candidate is collision-free: the planner then tries braking and evasive candidates up to these
limits before it gives up (planner.py, "emergency answers").

Yaw-rate limit. SPEC §5 asks for |yaw rate| <= omega_max but §1 gives no value. We derive it from the two
limits that are given: a yaw rate omega = v * kappa at lateral acceleration a_lat = v^2 * kappa is largest,
for kappa <= kappa_max and a_lat <= a_lat_max, at omega_max = sqrt(a_lat_max * kappa_max): 0.894 rad/s for
the vehicle, 1.789 rad/s for the pedestrian (comfort), 1.26 and 2.45 rad/s (physical). The lateral
acceleration itself is checked too (|v * omega| <= a_lat_max): the yaw-rate bound alone lets a car turn at
v * omega = 7.2 m/s^2 at 8 m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

def derived_yaw_rate_max(a_lat_max_mps2: float, kappa_max_per_m: float) -> float:
    """omega_max = sqrt(a_lat_max * kappa_max) [rad/s] (module docstring)."""
    return math.sqrt(a_lat_max_mps2 * kappa_max_per_m)


@dataclass(frozen=True)
class EgoProfile:
    """Body and comfort limits of the ego (SPEC §1)."""

    name: str
    """Profile name, ``"vehicle"`` or ``"pedestrian"`` (free text for custom profiles)."""
    length_m: float
    """Footprint length [m] (for a disc: the diameter)."""
    width_m: float
    """Footprint width [m] (for a disc: the diameter)."""
    n_circles: int
    """Number of covering circles along the length (1 for a disc)."""
    mass_kg: float
    """Mass m_i used by the MTO cost [kg]."""
    v_max_mps: float
    """Hard speed limit [m/s]."""
    v_desired_mps: float
    """Default desired speed when the scenario gives none [m/s]."""
    a_max_mps2: float
    """Comfort acceleration limit |a| [m/s^2]."""
    j_max_mps3: float
    """Comfort jerk limit |jerk| [m/s^3]."""
    kappa_max_per_m: float
    """Curvature limit |kappa| [1/m]."""
    yaw_rate_max_radps: float
    """Yaw-rate limit |omega| [rad/s] (see the module docstring for the derivation of the defaults)."""
    a_lat_max_mps2: float
    """Comfort lateral acceleration limit |v^2 kappa| = |v omega| [m/s^2]."""
    a_max_phys_mps2: float
    """Physical acceleration limit |a| of the emergency answers [m/s^2] (>= a_max_mps2)."""
    a_lat_max_phys_mps2: float
    """Physical lateral acceleration limit of the emergency answers [m/s^2] (>= a_lat_max_mps2)."""
    j_max_phys_mps3: float
    """Physical jerk limit of the emergency answers [m/s^3] (>= j_max_mps3)."""
    disc: bool = False
    """True: the footprint is a disc of diameter ``width_m`` (one circle of radius width/2, offset 0)."""
    holonomic: bool = False
    """True: the ego can move sideways and turn on the spot (a walker). Enables the planner's low-speed
    lateral mode (d(t) instead of d(s), PlannerConfig.low_speed_lateral_below_mps); a car is not holonomic."""

    def __post_init__(self) -> None:
        for name in ("length_m", "width_m", "mass_kg", "v_max_mps", "a_max_mps2", "j_max_mps3",
                     "kappa_max_per_m", "yaw_rate_max_radps", "a_lat_max_mps2", "a_max_phys_mps2",
                     "a_lat_max_phys_mps2", "j_max_phys_mps3"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"EgoProfile.{name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(self.v_desired_mps) and 0 <= self.v_desired_mps <= self.v_max_mps):
            raise ValueError(f"EgoProfile.v_desired_mps must lie in [0, v_max_mps], got {self.v_desired_mps!r}")
        if not (isinstance(self.n_circles, int) and 1 <= self.n_circles <= 8):
            raise ValueError(f"EgoProfile.n_circles must be an int in [1, 8], got {self.n_circles!r}")
        if self.disc and self.n_circles != 1:
            raise ValueError("EgoProfile.n_circles must be 1 for a disc footprint")
        for phys, comfort in (("a_max_phys_mps2", "a_max_mps2"), ("a_lat_max_phys_mps2", "a_lat_max_mps2"),
                              ("j_max_phys_mps3", "j_max_mps3")):
            if getattr(self, phys) < getattr(self, comfort):
                raise ValueError(f"EgoProfile.{phys} must be >= {comfort} (physical limits contain the comfort ones)")

    @property
    def yaw_rate_max_phys_radps(self) -> float:
        """Physical yaw-rate limit sqrt(a_lat_max_phys * kappa_max) [rad/s] (module docstring)."""
        return derived_yaw_rate_max(self.a_lat_max_phys_mps2, self.kappa_max_per_m)

    @property
    def half_width_m(self) -> float:
        """Half the footprint width [m]; the planner shrinks the corridor by it."""
        return 0.5 * self.width_m

    @property
    def half_length_m(self) -> float:
        """Half the footprint length [m]."""
        return 0.5 * self.length_m

    @property
    def circle_radius_m(self) -> float:
        """Radius of each covering circle [m]."""
        if self.disc:
            return 0.5 * self.width_m
        half_slice = 0.5 * self.length_m / self.n_circles
        return math.hypot(half_slice, 0.5 * self.width_m)

    @property
    def circle_offsets_m(self) -> tuple[float, ...]:
        """Longitudinal offsets of the circle centres from the footprint centre [m], rear to front."""
        if self.disc:
            return (0.0,)
        slice_length = self.length_m / self.n_circles
        return tuple(-0.5 * self.length_m + slice_length * (i + 0.5) for i in range(self.n_circles))


VEHICLE = EgoProfile(
    name="vehicle", length_m=4.508, width_m=1.61, n_circles=3, mass_kg=1500.0,
    v_max_mps=13.9, v_desired_mps=8.0, a_max_mps2=3.0, j_max_mps3=6.0, kappa_max_per_m=0.2,
    yaw_rate_max_radps=derived_yaw_rate_max(4.0, 0.2), a_lat_max_mps2=4.0,
    a_max_phys_mps2=8.0, a_lat_max_phys_mps2=8.0, j_max_phys_mps3=25.0,
)

PEDESTRIAN = EgoProfile(
    name="pedestrian", length_m=0.7, width_m=0.7, n_circles=1, mass_kg=80.0,
    v_max_mps=1.8, v_desired_mps=1.2, a_max_mps2=0.8, j_max_mps3=1.5, kappa_max_per_m=2.0,
    yaw_rate_max_radps=derived_yaw_rate_max(1.6, 2.0), a_lat_max_mps2=1.6,
    a_max_phys_mps2=3.0, a_lat_max_phys_mps2=3.0, j_max_phys_mps3=10.0, disc=True, holonomic=True,
)

PROFILES: dict[str, EgoProfile] = {"vehicle": VEHICLE, "pedestrian": PEDESTRIAN}


def get_profile(name: str) -> EgoProfile:
    """The built-in profile ``"vehicle"`` or ``"pedestrian"``; ValueError naming the choices otherwise."""
    try:
        return PROFILES[name]
    except (KeyError, TypeError):
        raise ValueError(f"profile must be one of {sorted(PROFILES)}, got {name!r}") from None


__all__ = ["EgoProfile", "VEHICLE", "PEDESTRIAN", "PROFILES", "get_profile", "derived_yaw_rate_max"]
