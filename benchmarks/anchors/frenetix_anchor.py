"""frenetix 0.4.0 (TUM-AVS/Frenetix, C++ with Python bindings) set up the way Frenetix-Motion-Planner plans one step.

What one timed cycle does (``FrenetixAnchor.cycle``), as ``ReactivePlannerCpp.plan`` in TUM-AVS/Frenetix-Motion-
Planner does per planning step, minus its Python logging and its commonroad-drivability-checker collision loop:

1. ``compute_initial_state``: the ego's Cartesian state -> curvilinear (s, s_dot, s_ddot), (d, d_dot, d_ddot);
2. the sampling matrix: one row per end condition, the 13 columns of Frenetix-Motion-Planner's
   ``generate_sampling_matrix`` [t0, T, s0, s_dot0, s_ddot0, s_dot_T, s_ddot_T=0, d0, d_dot0, d_ddot0, d_T,
   d_dot_T=0, d_ddot_T=0] - filled into a preallocated array (cheaper than the planner's ``itertools.product``,
   so frenetix is timed at its best);
3. ``TrajectoryHandler.reset_Trajectories`` + ``generate_trajectories(matrix, lowVelocityMode=False)``: per row a
   quartic in time for s(t) (end s_dot_T, s_ddot_T = 0) and a quintic in time for d(t) (end d_T, 0, 0);
4. ``evaluate_all_current_functions(calculateAllCosts=True)`` (what the planner calls without multiprocessing; the
   ``_concurrent`` variant is the multithreaded one and is not used), which per trajectory runs
   - ``FillCoordinates`` (the "other" function): 31 states at dt = 0.1 s - s, s_dot, s_ddot, d, d_dot, d_ddot from
     the polynomials, constant-velocity extension after T, d' and d'', the reference angle, curvature and its
     derivative interpolated at s, and the Cartesian theta, kappa, kappa_dot, v, a, x, y
     (``convertToCartesianCoords``);
   - feasibility, exactly these four (``wholeTrajectory=False``, vehicle limits of CommonRoad vehicle 2 as
     Frenetix-Motion-Planner passes them): ``CheckYawRateConstraint``, ``CheckAccelerationConstraint``,
     ``CheckCurvatureConstraint``, ``CheckCurvatureRateConstraint``; each counts violating states, none exits
     early;
   - costs, exactly these six, on every trajectory (``calculateAllCosts=True``): ``CalculateLateralJerkCost``
     and ``CalculateLongitudinalJerkCost`` (closed-form squared-jerk integrals of the polynomials),
     ``CalculateDistanceToReferencePathCost`` (mean |d| with the end weighted 5x), ``CalculateVelocityOffsetCost``
     (L2 norm of v - v_desired over all states; ``limit_to_t_min=False, norm_order=2`` as the current planner),
     ``CalculateCollisionProbabilityFast`` (per state 1..30 and obstacle: skipped when the ego box is farther than
     sqrt(50) m from the predicted centre, else five bivariate-normal box integrals - centre and four corners - of
     the prediction's position covariance), ``CalculateDistanceToObstacleCost`` (sum of 1/dist^2 from each state
     to each obstacle's current position);
5. ``sort()`` (C++: feasible first, then by total cost) - the selection.

Also reported: the same cycle with ``calculateAllCosts=False`` (costs on feasible trajectories only, as our
stage 2 does), the median of each phase, and the matched variant (below).

Not timed (one-time setup, also outside the planner's per-step loop or done once here): building the
``CoordinateSystemWrapper``, the handler and the function objects (Frenetix-Motion-Planner re-creates
FillCoordinates and the prediction-dependent costs every step: leaving that out again favours frenetix).

Threads: ``evaluate_all_current_functions`` is a plain loop on the calling thread. Building the anchor starts
idle worker threads (the handler's Taskflow executor, which only serves the ``_concurrent`` variant, and library
pools); none of them works during a cycle - unpinned, the process's CPU time over wall time while cycling at
10,000 candidates measured 1.000. libgomp (bundled) is capped by ``OMP_NUM_THREADS=1``, set before frenetix is
imported, and the process is pinned to one core.

Sensitivity: the collision-probability cost dominates frenetix's time once predicted states come within its
sqrt(50) m gate. With the obstacle ahead at 25 m (the scene's default, 4 m/s against the ego's 8 m/s) frenetix
took 6.9 ms at 800 candidates on the development machine; at 40 m (no state in the gate) 5.0 ms, at 20 m 11 ms,
at 15 m 23 ms, at 10 m 56 ms. The 25 m scene therefore times frenetix near its cheapest.

Known differences from our planner (reported by the benchmark): frenetix's feasibility limits are the vehicle's
physical ones (a <= 11.5 m/s^2, steering 1.066 rad, curvature rate 0.4 1/(m s)) while ours are comfort limits, so
the feasible shares differ; frenetix computes every cost on every trajectory, ours only on the feasible ones in
stage 2; its obstacle costs use the obstacle's current position (distance) and one predicted box (probability),
ours the exact clearance to the footprint at every step and a risk field.

Matched variant (``matched_vehicle``, reported as ``frenetix_matched_*``). The plain anchor keeps many more
trajectories feasible than ours (602 vs 297 at 800 candidates) and then costs all of them, so part of its time
is work ours never does. The matched variant removes both differences as far as frenetix's checks allow: it
runs ``cycle_feasible_costs_only`` (``calculateAllCosts=False``: the six costs only on trajectories it found
feasible, as our stage 2) with our ``vehicle`` profile's comfort limits (``runtime/profiles.py``) mapped onto
its four checks. frenetix 0.4.0's checks, per state i of the 31 (from its C++ sources, confirmed by probing):

- acceleration: -a_max <= a_i <= (a_max if v_i <= v_switch else a_max v_switch / v_i). Matched: a_max = our
  a_max (3.0 m/s^2) and v_switch = 1e9 m/s, so the limit is a_max at every speed, as ours (|a| <= a_max);
- curvature: |kappa_i| <= tan(delta_max) / wheelbase. Matched: delta_max = atan(kappa_max wheelbase) =
  atan(0.2 * 2.579) = 0.476 rad, so the curvature limit is exactly our kappa_max = 0.2 1/m;
- yaw rate: |theta_i - theta_{i-1}| / dt <= v_i tan(delta_yaw) / wheelbase, a limit proportional to speed,
  where ours is a constant omega_max = sqrt(2 a_max kappa_max) = 1.095 rad/s. frenetix takes the yaw check's
  delta separately, so matched: tan(delta_yaw) / wheelbase = min(kappa_max, omega_max / v_ref) with v_ref the
  scene's ego speed 8 m/s (0.137 1/m, delta_yaw = 0.339 rad): the limit equals our omega_max at the speed every
  candidate starts from (end speeds span 8 +- 3 T m/s, clipped to [0, 13.9]); slower states get a tighter
  limit, faster ones a looser one - the closest a speed-proportional check comes to a constant one (the
  curvature check still caps kappa at 0.2 1/m at every speed, as ours);
- curvature rate: |kappa_i - kappa_{i-1}| / dt <= 0.4 1/(m s), a constant built into frenetix 0.4.0 -
  ``velocityDeltaMax`` is accepted and ignored (0.01, 0.4 and 100 rad/s give the same feasible count). It stays:
  ours has no curvature-rate limit, and frenetix's is loose enough that it hardly binds here.

What stays different, and why the feasible counts are still apart (579 matched vs 297 ours at 800 candidates,
2356 vs 1404 at 3,200, 7511 vs 4490 at 10,000; physical limits: 602, 2458, 7823): frenetix has no jerk check (ours
|jerk| <= j_max = 6 m/s^3 is the limit most of the extra candidates break: recomputed on frenetix's own
trajectories it alone rejects about 150 of the 800), no corridor/footprint check (ours keeps the footprint
inside the road), no speed check, and its lateral quintic is in time where ours is in arc length, so the same
end condition does not give the same path. The matched variant is therefore the closest like-for-like that
frenetix's feasibility functions can express, not an identical filter; the benchmark reports both counts.
Measured (``mhhtof bench planner --json --no-cold-compile``, one core of the shared 2-core development machine):
matched 6.26 ms vs plain 6.58 ms at 800 candidates, 97.2 vs 101.3 ms at 10,000 - the costs of the rejected
trajectories are a small share; trajectory generation, FillCoordinates and the feasibility checks run on all.

Run: ``python -m mhhtof.benchmarks.anchors.frenetix_anchor --grids 8x10x10,8x20x20 --repeats 300`` prints JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from mhhtof.benchmarks.anchors.harness import (
    GRIDS,
    BenchScene,
    grid_name,
    machine_description,
    parse_grid,
    pin_to_core,
    single_thread_env,
    summarise_ns,
    thread_count,
    time_cycles,
)

#: Names of the frenetix functions of one cycle (the keys frenetix reports in costMap / feasabilityMap).
COST_NAMES: tuple[str, ...] = ("lateral_jerk", "longitudinal_jerk", "distance_to_reference_path",
                               "velocity_offset", "prediction", "distance_to_obstacles")
FEASIBILITY_NAMES: tuple[str, ...] = ("Yaw rate Constraint", "Acceleration Constraint", "Curvature Constraint",
                                      "Curvature Rate Constraint")


@dataclass(frozen=True)
class FrenetixVehicle:
    """CommonRoad vehicle 2 (BMW 320i) as Frenetix-Motion-Planner passes it to the feasibility checks."""

    length_m: float = 4.508
    """Body length [m]."""
    width_m: float = 1.61
    """Body width [m]."""
    wb_front_axle_m: float = 1.1561957064
    """Front axle to centre [m]."""
    wb_rear_axle_m: float = 1.4227170936
    """Rear axle to centre [m]; frenetix positions are the rear axle."""
    a_max_mps2: float = 11.5
    """Acceleration limit [m/s^2]."""
    v_switch_mps: float = 7.319
    """Switching velocity of the acceleration limit [m/s]."""
    delta_max_rad: float = 1.066
    """Steering limit [rad]."""
    v_delta_max_radps: float = 0.4
    """Steering-rate limit [rad/s] (frenetix 0.4.0's curvature-rate check ignores it: 0.4 is built in)."""
    yaw_delta_max_rad: float | None = None
    """Steering limit given to the yaw-rate check [rad]; None = ``delta_max_rad`` (as Frenetix-Motion-Planner)."""

    def __post_init__(self) -> None:
        for name in ("length_m", "width_m", "wb_front_axle_m", "wb_rear_axle_m", "a_max_mps2", "v_switch_mps",
                     "delta_max_rad", "v_delta_max_radps"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"FrenetixVehicle.{name} must be finite and > 0, got {value!r}")
        if self.yaw_delta_max_rad is not None and not (0 < self.yaw_delta_max_rad < np.pi / 2):
            raise ValueError(f"FrenetixVehicle.yaw_delta_max_rad must lie in (0, pi/2), got {self.yaw_delta_max_rad!r}")

    @property
    def wheelbase_m(self) -> float:
        return self.wb_front_axle_m + self.wb_rear_axle_m

    @property
    def yaw_check_delta_rad(self) -> float:
        return self.delta_max_rad if self.yaw_delta_max_rad is None else self.yaw_delta_max_rad

    def limits(self) -> dict[str, float]:
        """The limits frenetix's four checks apply with this vehicle (formulas: the module docstring)."""
        wb = self.wheelbase_m
        return {"a_max_mps2": self.a_max_mps2, "v_switch_mps": self.v_switch_mps,
                "kappa_max_per_m": float(np.tan(self.delta_max_rad) / wb),
                "yaw_rate_kappa_per_m": float(np.tan(self.yaw_check_delta_rad) / wb),
                "kappa_dot_max_per_ms": FRENETIX_KAPPA_DOT_MAX}


#: frenetix 0.4.0's CheckCurvatureRateConstraint counts |kappa_dot| > 0.4 1/(m s) whatever velocityDeltaMax is
#: (probed: 0.01, 0.4 and 100 give the same feasible count; the source has the constant).
FRENETIX_KAPPA_DOT_MAX = 0.4


def matched_vehicle(profile: Any = None, v_ref_mps: float | None = None) -> FrenetixVehicle:
    """Vehicle 2's body with our profile's comfort limits mapped onto frenetix's checks (module docstring).

    ``profile``: an ``EgoProfile`` (default the ``vehicle`` profile); ``v_ref_mps``: the speed at which the
    yaw-rate check's speed-proportional limit equals our omega_max (default the bench scene's ego speed).
    """
    from mhhtof.runtime.profiles import VEHICLE

    prof = VEHICLE if profile is None else profile
    v_ref = BenchScene().ego_v_mps if v_ref_mps is None else float(v_ref_mps)
    if not (np.isfinite(v_ref) and v_ref > 0):
        raise ValueError(f"v_ref_mps must be finite and > 0, got {v_ref_mps!r}")
    base = FrenetixVehicle()
    wb = base.wheelbase_m
    kappa_yaw = min(prof.kappa_max_per_m, prof.yaw_rate_max_radps / v_ref)
    return FrenetixVehicle(a_max_mps2=prof.a_max_mps2, v_switch_mps=MATCHED_V_SWITCH_MPS,
                           delta_max_rad=float(np.arctan(prof.kappa_max_per_m * wb)),
                           yaw_delta_max_rad=float(np.arctan(kappa_yaw * wb)))


#: Switching velocity of the matched acceleration check: far above any speed, so a_max holds at every speed.
MATCHED_V_SWITCH_MPS = 1.0e9


#: Cost weights of Frenetix-Motion-Planner's default cost.yaml for the six functions (distance_to_obstacles is 0
#: there, which would skip it; 1.0 keeps it in, as the issue lists it).
COST_WEIGHTS: dict[str, float] = {"lateral_jerk": 1.0, "longitudinal_jerk": 1.0, "distance_to_reference_path": 3.0,
                                  "velocity_offset": 1.0, "prediction": 200.0, "distance_to_obstacles": 1.0}


class FrenetixAnchor:
    """One frenetix planning problem: the bench scene at one end-condition grid (see the module docstring)."""

    def __init__(self, scene: BenchScene, end_conditions: np.ndarray,
                 vehicle: FrenetixVehicle | None = None) -> None:
        import frenetix
        import frenetix.trajectory_functions as trajectory_functions
        import frenetix.trajectory_functions.cost_functions as cf
        import frenetix.trajectory_functions.feasability_functions as ff

        end_conditions = np.asarray(end_conditions, dtype=np.float64)
        if end_conditions.ndim != 2 or end_conditions.shape[1] != 3 or len(end_conditions) == 0:
            raise ValueError(f"end_conditions must be (n, 3) [T, s_dot_T, d_T], got shape {end_conditions.shape}")
        if not np.all(np.isfinite(end_conditions)):
            raise ValueError("end_conditions must be finite")
        self.scene = scene
        self.vehicle = vehicle or FrenetixVehicle()
        veh = self.vehicle
        self._frenetix = frenetix

        # frenetix keeps Eigen::Ref views of some arrays (the obstacle matrix of the distance cost): every array
        # handed to it is an attribute here, so it lives as long as the handler.
        self._reference = np.ascontiguousarray(scene.reference_xy())
        self.coordinate_system = frenetix.CoordinateSystemWrapper(self._reference)
        self.handler = frenetix.TrajectoryHandler(dt=scene.dt_s)

        # Horizon of FillCoordinates: frenetix sizes a trajectory as size_t(1 + horizon / dt), and 3.0 / 0.1 is
        # 29.999..., so the horizon is given as (n_steps - 1 + 0.5) dt to get exactly n_steps states.
        self.handler.add_function(trajectory_functions.FillCoordinates(
            lowVelocityMode=False, initialOrientation=0.0, coordinateSystem=self.coordinate_system,
            horizon=(scene.n_steps - 1 + 0.5) * scene.dt_s))

        self.handler.add_feasability_function(ff.CheckYawRateConstraint(
            deltaMax=veh.yaw_check_delta_rad, wheelbase=veh.wheelbase_m, wholeTrajectory=False))
        self.handler.add_feasability_function(ff.CheckAccelerationConstraint(
            switchingVelocity=veh.v_switch_mps, maxAcceleration=veh.a_max_mps2, wholeTrajectory=False))
        self.handler.add_feasability_function(ff.CheckCurvatureConstraint(
            deltaMax=veh.delta_max_rad, wheelbase=veh.wheelbase_m, wholeTrajectory=False))
        self.handler.add_feasability_function(ff.CheckCurvatureRateConstraint(
            wheelbase=veh.wheelbase_m, velocityDeltaMax=veh.v_delta_max_radps, wholeTrajectory=False))

        w = COST_WEIGHTS
        self._predictions = {1: self._predicted_object(1)}
        obs = scene.obstacle_ahead
        self._obstacle_positions = np.array([[obs.x_m, obs.y_m]], dtype=np.float64)
        self.handler.add_cost_function(cf.CalculateLateralJerkCost("lateral_jerk", w["lateral_jerk"]))
        self.handler.add_cost_function(cf.CalculateLongitudinalJerkCost("longitudinal_jerk",
                                                                        w["longitudinal_jerk"]))
        self.handler.add_cost_function(cf.CalculateDistanceToReferencePathCost(
            "distance_to_reference_path", w["distance_to_reference_path"]))
        self.handler.add_cost_function(cf.CalculateVelocityOffsetCost(
            "velocity_offset", w["velocity_offset"], scene.v_desired_mps, scene.dt_s, scene.t_min_s, False, 2))
        self.handler.add_cost_function(cf.CalculateCollisionProbabilityFast(
            "prediction", w["prediction"], self._predictions, veh.length_m, veh.width_m, veh.wb_rear_axle_m))
        self.handler.add_cost_function(cf.CalculateDistanceToObstacleCost(
            "distance_to_obstacles", w["distance_to_obstacles"], self._obstacle_positions))

        # frenetix's state is at the rear axle; the scene's ego centre is at the origin.
        self._x0 = frenetix.CartesianPlannerState(np.array([-veh.wb_rear_axle_m, 0.0]), 0.0, scene.ego_v_mps,
                                                  0.0, 0.0)
        self.end_conditions = end_conditions
        self._matrix = np.zeros((len(end_conditions), 13), dtype=np.float64)
        self._matrix[:, 1] = end_conditions[:, 0]
        self._matrix[:, 5] = end_conditions[:, 1]
        self._matrix[:, 10] = end_conditions[:, 2]

    @property
    def n_candidates(self) -> int:
        return len(self.end_conditions)

    def _predicted_object(self, object_id: int) -> Any:
        """The obstacle ahead as a frenetix PredictedObject: poses at t = dt .. n_steps dt (as the planner's
        prediction list, whose entry i-1 is compared with trajectory state i), 6x6 covariances."""
        fx = self._frenetix
        scene = self.scene
        obs = scene.obstacle_ahead
        states = obs.states(scene.n_steps, scene.dt_s, first_step=1)
        covs = scene.position_covariance(obs.theta_rad, (1 + np.arange(scene.n_steps)) * scene.dt_s)
        poses = []
        for k in range(scene.n_steps):
            position = np.array([states[k, 0], states[k, 1], 0.0])
            half = 0.5 * states[k, 2]
            orientation = np.array([0.0, 0.0, np.sin(half), np.cos(half)])    # quaternion (x, y, z, w)
            cov6 = np.zeros((6, 6), order="F")
            cov6[:2, :2] = covs[k]
            poses.append(fx.PoseWithCovariance(position, orientation, cov6))
        return fx.PredictedObject(object_id, poses, obs.length_m, obs.width_m)

    def _fill_matrix(self) -> np.ndarray:
        initial = self._frenetix.compute_initial_state(self.coordinate_system, self._x0, self.vehicle.wheelbase_m,
                                                       False)
        lon = initial.x0_lon
        lat = initial.x0_lat
        m = self._matrix
        m[:, 2] = lon[0]
        m[:, 3] = lon[1]
        m[:, 4] = lon[2]
        m[:, 7] = lat[0]
        m[:, 8] = lat[1]
        m[:, 9] = lat[2]
        return m

    def cycle(self) -> None:
        """One planning step: initial state, sampling matrix, generate, evaluate (all costs), select."""
        m = self._fill_matrix()
        self.handler.reset_Trajectories()
        self.handler.generate_trajectories(m, False)
        self.handler.evaluate_all_current_functions(True)
        self.handler.sort()

    def cycle_feasible_costs_only(self) -> None:
        """As ``cycle`` but costs only on feasible trajectories (``calculateAllCosts=False``), as our stage 2."""
        m = self._fill_matrix()
        self.handler.reset_Trajectories()
        self.handler.generate_trajectories(m, False)
        self.handler.evaluate_all_current_functions(False)
        self.handler.sort()

    def phase_breakdown(self, repeats: int) -> dict[str, float]:
        """Median time of each phase of ``cycle`` [ms] (separately timed, so their sum is not the cycle)."""
        from time import perf_counter_ns

        phases: dict[str, list[int]] = {"initial_state_and_matrix": [], "generate": [], "evaluate": [], "sort": []}
        for _ in range(repeats):
            t0 = perf_counter_ns()
            m = self._fill_matrix()
            t1 = perf_counter_ns()
            self.handler.reset_Trajectories()
            self.handler.generate_trajectories(m, False)
            t2 = perf_counter_ns()
            self.handler.evaluate_all_current_functions(True)
            t3 = perf_counter_ns()
            self.handler.sort()
            t4 = perf_counter_ns()
            for key, value in zip(phases, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
                phases[key].append(value)
        return {f"{key}_ms_median": float(np.median(v)) / 1e6 for key, v in phases.items()}

    def audit(self) -> dict[str, Any]:
        """What the last cycle really evaluated (for the like-for-like check); run ``cycle`` first."""
        n_states: set[int] = set()
        cost_sets: set[tuple[str, ...]] = set()
        feas_sets: set[tuple[str, ...]] = set()
        n_valid = 0
        best_cost = None
        for trajectory in self.handler.get_sorted_trajectories():
            if best_cost is None and trajectory.feasible:
                best_cost = float(trajectory.cost)
            n_valid += bool(trajectory.valid)
            n_states.add(len(trajectory.cartesian.x))
            cost_sets.add(tuple(sorted(trajectory.costMap)))
            feas_sets.add(tuple(sorted(trajectory.feasabilityMap)))
        n_feasible = int(self.handler.get_feasible_count())
        n_infeasible = int(self.handler.get_infeasible_count())
        return {
            "candidates": self.n_candidates,
            "evaluated": n_feasible + n_infeasible,
            "feasible": n_feasible,
            "valid": n_valid,
            "states_per_candidate": sorted(n_states),
            "cost_functions": sorted({name for names in cost_sets for name in names}),
            "cost_functions_on_every_candidate": len(cost_sets) == 1,
            "feasibility_functions": sorted({name for names in feas_sets for name in names}),
            "best_feasible_cost": best_cost,
        }


def run(grids: list[tuple[int, int, int]], repeats: dict[str, int], warmup: int,
        core: int | None) -> dict[str, Any]:
    """Time frenetix at each grid in this process; ``repeats`` maps grid name -> timed cycles."""
    single_thread_env()
    pinned = pin_to_core(core)
    import frenetix  # noqa: F401  (after the thread caps)
    from importlib.metadata import version

    scene = BenchScene()
    out: dict[str, Any] = {"workloads": [], "machine": machine_description(), "pinned_core": pinned,
                           "frenetix_version": version("frenetix")}
    for grid in grids:
        anchor = FrenetixAnchor(scene, scene.end_conditions(*grid))
        anchor.cycle()
        audit = anchor.audit()
        n = repeats[grid_name(grid)]
        stats = summarise_ns(time_cycles(anchor.cycle, n, warmup))
        feasible_only = summarise_ns(time_cycles(anchor.cycle_feasible_costs_only, max(1, n // 3), warmup))
        out["workloads"].append({"name": grid_name(grid), **audit,
                                 **{f"frenetix_{k}": v for k, v in stats.items()},
                                 "frenetix_feasible_costs_only_ms_median": feasible_only["ms_median"],
                                 "frenetix_phases": anchor.phase_breakdown(max(3, n // 5)),
                                 "threads_in_process": thread_count()})
        del anchor      # its Taskflow executor's idle worker threads go with it
        # Matched: our profile's limits, costs on feasible trajectories only (see the module docstring).
        matched = FrenetixAnchor(scene, scene.end_conditions(*grid), vehicle=matched_vehicle())
        matched.cycle_feasible_costs_only()
        matched_stats = summarise_ns(time_cycles(matched.cycle_feasible_costs_only, n, warmup))
        out["workloads"][-1].update({
            **{f"frenetix_matched_{k}": v for k, v in matched_stats.items()},
            "frenetix_matched_feasible": int(matched.handler.get_feasible_count()),
            "frenetix_matched_evaluated": int(matched.handler.get_feasible_count()
                                              + matched.handler.get_infeasible_count()),
            "frenetix_matched_limits": matched.vehicle.limits()})
        del matched
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Time frenetix 0.4.0 on the mhhtof bench scene; prints JSON.")
    parser.add_argument("--grids", default=",".join(grid_name(g) for g in GRIDS))
    parser.add_argument("--repeats", default="300",
                        help="timed cycles: one number for every grid, or one per grid, comma-separated")
    parser.add_argument("--warmup", type=int, default=20)
    parser.add_argument("--core", type=int, default=None)
    args = parser.parse_args(argv)
    grids = [parse_grid(g) for g in args.grids.split(",") if g]
    counts = [int(r) for r in args.repeats.split(",")]
    if len(counts) == 1:
        counts = counts * len(grids)
    if len(counts) != len(grids):
        raise ValueError(f"--repeats needs 1 or {len(grids)} values, got {len(counts)}")
    result = run(grids, {grid_name(g): n for g, n in zip(grids, counts)}, args.warmup, args.core)
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
