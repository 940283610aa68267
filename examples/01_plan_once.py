"""Plan one cycle with the public API: a curved road, one slower car ahead, default weights.

Run: python examples/01_plan_once.py
"""

import numpy as np

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.planner import Planner
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ObstacleType, ReferencePath

config = PlannerConfig.for_profile("vehicle")

# A gentle left curve (radius 80 m) sampled every 2 m; the planner resamples and smooths it.
t = np.linspace(0.0, 1.0, 41)
path = ReferencePath.from_points(np.column_stack((80.0 * np.sin(t), 80.0 * (1.0 - np.cos(t)))))
corridor = Corridor.constant(path, d_left_m=5.25, d_right_m=-1.75)   # two lanes, we drive in the right one

# One car 20 m ahead in our lane at 3 m/s, predicted with constant velocity over the planner's 31 steps.
n = config.n_steps
s_car = 20.0 + 3.0 * config.dt_s * np.arange(n)
x_car, y_car = path.to_cartesian(s_car, np.zeros(n))
theta_car = np.interp(s_car, path.s, path.theta)
states = np.stack([np.column_stack((x_car, y_car, theta_car, np.full(n, 3.0)))])
obstacles = ObstacleSet.from_arrays(states, length_m=[4.5], width_m=[1.8], types=[ObstacleType.CAR])

planner = Planner(config, path, corridor)
result = planner.new_result()
status = planner.plan(EgoState(x_m=0.0, y_m=0.0, theta_rad=0.0, v_mps=7.0), obstacles,
                      config.lambda_default_array(), result)

print(f"status {status.name}: {result.n_feasible}/{result.n_candidates} feasible, "
      f"{result.n_collision_free} collision-free, J2 = {result.j2:.3f}, {result.time_ms_total:.2f} ms")
print("end state  x = {1:.1f} m, y = {2:.1f} m, v = {4:.2f} m/s".format(*result.trajectory[-1]))
print(f"min clearance {result.min_clearance_m:.2f} m, ego risk {result.ego_risk:.2e}")
