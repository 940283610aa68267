"""commonroad-reactive-planner 2025.1 (TUM CPS, pure Python + commonroad-drivability-checker) on a real scenario.

Setup (not timed): ``ZAM_Tjunction-1_119_T-1.xml`` read with commonroad-io; ``ReactivePlannerConfiguration()``
defaults (CommonRoad vehicle 2, all five kinematic constraints, fixed-interval sampling) with a 3.0 s horizon
(30 steps at 0.1 s, 31 states per candidate as ours), multiprocessing off (``debug.multiproc=False``: one process,
one thread), logging at ERROR; the reference path from commonroad-route-planner
(``create_initial_ref_path``) and the planner's own curvilinear coordinate system
(``create_coordinate_system``); desired velocity from the planning problem (``set_desired_velocity``).

Candidate count. Its sampling space is a product of time, velocity and lateral samples whose sizes are tied to a
"sampling level": level l has (n0 - 1) 2^l + 1 velocity and lateral samples (plus the ego's own d0 when it is not
on the lateral grid) and time samples from t_min to the horizon every 1/(l+1) s. 800 = 8 x 10 x 10 cannot be
hit; ``ReactiveSampling`` holds the closest balanced product (level 1, t_min 0.4 s, n0 = 6 for velocity and
lateral: 6 x 11 x (11 + 1) = 792 on this scenario, whose d0 is off the lateral grid). The benchmark reports the count that the planner really sampled.

One timed cycle is ``planner.plan(current_sampling_level=level)`` at steady state (same initial state every
call): sampling the bundle, the kinematic check of every trajectory (early exit at the first violated state),
cost of the feasible ones, sorting, and collision checks in cost order until the first collision-free one.

Run: ``python -m mhhtof.benchmarks.anchors.reactive_planner_anchor --repeats 20`` prints JSON.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mhhtof.benchmarks.anchors.harness import (
    machine_description,
    pin_to_core,
    single_thread_env,
    summarise_ns,
    thread_count,
    time_cycles,
)

SCENARIO_NAME = "ZAM_Tjunction-1_119_T-1"


@dataclass(frozen=True)
class ReactiveSampling:
    """The sampling-space settings of commonroad-reactive-planner that fix its candidate count."""

    level: int = 1
    """Sampling level evaluated by ``plan(current_sampling_level=level)``."""
    t_min_s: float = 0.4
    """Shortest end time [s] (the planner's default)."""
    vel_init_samples: int = 6
    """Velocity samples at level 0 (level l has (n0 - 1) 2^l + 1)."""
    pos_init_samples: int = 6
    """Lateral samples at level 0 (level l has (n0 - 1) 2^l + 1, plus d0 when it is off the grid)."""
    time_steps: int = 30
    """Horizon in steps of dt = 0.1 s (3.0 s, 31 states)."""


def default_scenario_path() -> Path:
    """The shared scenario folder beside the checkout, or ``MHHTOF_SCENARIOS``."""
    from mhhtof.benchmarks.scenario_paths import shared_scenarios_folder
    return shared_scenarios_folder() / f"{SCENARIO_NAME}.xml"


class ReactivePlannerAnchor:
    """A constructed commonroad-reactive-planner, ready to ``cycle``."""

    def __init__(self, scenario_path: Path, sampling: ReactiveSampling | None = None) -> None:
        if not scenario_path.is_file():
            raise FileNotFoundError(f"scenario file not found: {scenario_path}")
        from commonroad.common.file_reader import CommonRoadFileReader
        from commonroad_rp.reactive_planner import ReactivePlanner
        from commonroad_rp.utility.config import ReactivePlannerConfiguration
        from commonroad_rp.utility.utils_coordinate_system import create_coordinate_system, create_initial_ref_path

        self.sampling = sampling or ReactiveSampling()
        scenario, problems = CommonRoadFileReader(str(scenario_path)).open()
        problem = next(iter(problems.planning_problem_dict.values()))

        config = ReactivePlannerConfiguration()
        config.planning.time_steps_computation = self.sampling.time_steps
        config.planning.planning_horizon = config.planning.dt * self.sampling.time_steps
        config.debug.multiproc = False
        config.debug.logging_level = "ERROR"
        config.sampling.t_min = self.sampling.t_min_s
        config.sampling.vel_init_samples = self.sampling.vel_init_samples
        config.sampling.pos_init_samples = self.sampling.pos_init_samples
        config.update(scenario=scenario, planning_problem=problem)
        logging.getLogger("RP_LOGGER").setLevel(logging.ERROR)

        reference = create_initial_ref_path(scenario.lanelet_network, problem)
        planner = ReactivePlanner(config)
        planner.set_reference_path(coordinate_system=create_coordinate_system(reference))
        planner.reset(config)          # computes the curvilinear initial state on the new coordinate system
        planner.set_desired_velocity(current_speed=planner.x_0.velocity)
        self.planner = planner
        self.config = config
        self.last_result: Any = None

    def sampled_count(self) -> int:
        """Trajectories the planner samples at the chosen level (built once, not timed)."""
        x0_lon, x0_lat = self.planner.x_0_cl
        bundle = self.planner._create_trajectory_bundle(x0_lon, x0_lat, samp_level=self.sampling.level)
        return len(bundle.trajectories)

    def grid_shape(self) -> tuple[int, int, int]:
        """(n_T, n_v, n_d) of the chosen level."""
        space = self.planner.sampling_space
        level = self.sampling.level
        n_t = len(space._get_time_samples(level))
        n_v = len(space._get_lon_samples(level, self.config.sampling.longitudinal_mode))
        n_d = len(space._get_lat_samples(level, x_0_lat=self.planner.x_0_cl[1]))
        return n_t, n_v, n_d

    def cycle(self) -> None:
        self.last_result = self.planner.plan(current_sampling_level=self.sampling.level)


def run(scenario_path: Path, repeats: int, warmup: int, core: int | None) -> dict[str, Any]:
    single_thread_env()
    pinned = pin_to_core(core)
    from importlib.metadata import version

    anchor = ReactivePlannerAnchor(scenario_path)
    anchor.cycle()
    samples = time_cycles(anchor.cycle, repeats, warmup)
    stats = summarise_ns(samples)
    planner = anchor.planner
    return {
        "scenario": SCENARIO_NAME,
        "candidates": planner.total_count_samples,
        "candidates_sampled": anchor.sampled_count(),
        "grid": list(anchor.grid_shape()),
        "sampling_level": anchor.sampling.level,
        "infeasible_kinematics": int(planner.infeasible_count_kinematics),
        "infeasible_collision": int(planner.infeasible_count_collision),
        "found_trajectory": anchor.last_result is not None,
        **{f"reactive_planner_{k}": v for k, v in stats.items()},
        "threads_in_process": thread_count(),
        "pinned_core": pinned,
        "machine": machine_description(),
        "commonroad_reactive_planner_version": version("commonroad-reactive-planner"),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Time commonroad-reactive-planner on ZAM_Tjunction-1_119_T-1.")
    parser.add_argument("--scenario", type=Path, default=None)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--core", type=int, default=None)
    args = parser.parse_args(argv)
    result = run(args.scenario or default_scenario_path(), args.repeats, args.warmup, args.core)
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
