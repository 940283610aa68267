"""Drive the real-time loop from your own perception: one WorldSnapshot per cycle (issue 11).

A perception stack implements three members (snapshot, feedback, done); the loop runs them at a fixed rate
against absolute deadlines, plans within its budget, maps the plan to belt cues and would send them to the
link (here: none; pass ``link=Link(LinkConfig(port))`` for a belt). This one sees a person standing 6 m ahead,
left of the middle of a 3 m sidewalk; the walker (simulated in feedback) follows the plan.

Run: python examples/03_perception_loop.py
"""

import numpy as np

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.loop import LoopConfig, RuntimeLoop, WorldSnapshot
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ObstacleType, ReferencePath

config = PlannerConfig.for_profile("pedestrian")
xs = np.linspace(0.0, 40.0, 81)
path = ReferencePath.from_points(np.column_stack((xs, np.zeros_like(xs))))
corridor = Corridor.constant(path, 1.5, -1.5)          # sidewalk edges [m]


class Perception:
    def __init__(self):
        self.ego = EgoState(2.0, 0.0, 0.0, 1.2)       # from localisation: x, y, heading, speed
        self.cycles = 0

    def snapshot(self, cycle, t_s):
        person = np.zeros((1, config.n_steps, 4))     # predictions at the planner's steps: x, y, theta, v
        person[0, :, 0:2] = (8.0, 0.8)
        obstacles = ObstacleSet.from_arrays(person, [0.5], [0.5], [int(ObstacleType.PEDESTRIAN)], dt_s=config.dt_s)
        return WorldSnapshot(t_s, self.ego, obstacles, path, corridor)

    def feedback(self, trajectory, has_plan, t_s, dt_s):   # a simulated walker follows the plan
        if has_plan:
            t, x, y, theta, v, a, _, yaw_rate = trajectory[1]
            self.ego = EgoState(x, y, theta, v, a, yaw_rate)
        self.cycles += 1

    @property
    def done(self):
        return self.cycles >= 40


loop = RuntimeLoop(config, config=LoopConfig(rate_hz=10.0))
summary = loop.run(Perception())
print(f"cycles {summary['cycles']}  deadline misses {summary['deadline_misses']}  fallbacks {summary['fallbacks']}  "
      f"cycle p50 {summary['cycle_ms_p50']:.2f} ms")
cue = loop.mapper.cue()
print(f"last cue: tactor {cue.tactor_index} intensity {cue.intensity} speed cue {cue.speed_cue} hazard {cue.hazard}")
