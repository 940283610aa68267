"""Replay a recording in closed loop with the training environment's per-cycle inputs (issue 11).

The ego follows its own plan, the other road users replay. Each cycle: observation (with the previous plan's
statistics) -> weights (fixed here; a policy would set them) -> planner inputs -> plan. ``CycleInputs`` computes
exactly what the training environment gives the planner and the policy.

Run: python examples/02_replay_recording.py [RECORDING.npz]   (default: the bundled demo recording)
"""

import sys

import numpy as np

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.cycle_inputs import CycleInputs
from mhhtof.runtime.observation import ObservationConfig
from mhhtof.runtime.planner import Planner
from mhhtof.runtime.recording import Recording, demo_recording
from mhhtof.runtime.world_model import EgoState

recording = Recording.load(sys.argv[1]) if len(sys.argv) > 1 else demo_recording()
context = recording.context()                     # path, planner corridor, goal window, speed limits, tracks
config = PlannerConfig.for_profile(context.profile)
cycle = CycleInputs(context, config, ObservationConfig.for_planner(config))
planner = Planner(config, context.reference_path, context.planner_corridor)
result, weights = planner.new_result(), config.lambda_default_array()
obs = np.zeros(cycle.obs_config.obs_dim, dtype=np.float32)
ego, last = context.initial_state, None

for step in range(30):                            # one cycle = one scenario step (context.dt_s)
    frame = cycle.at(ego, step)
    cycle.fill_observation(obs, ego, frame.observation, last, weights)   # the policy's input
    status = planner.plan(weights=weights, result=result, **frame.planner.plan_kwargs())
    last = result
    if step % 5 == 0:
        p = frame.planner
        print(f"step {step:2d} s {p.s_m:5.1f} m  v {ego.v_mps:4.2f} m/s  target {p.v_desired_mps:4.2f}  "
              f"case {p.goal_case:6s} stop {p.stop_s_m}  {status.name}")
    k = max(1, int(round(context.dt_s / config.dt_s)))   # the plan's row one scenario step ahead
    t, x, y, theta, v, a, _, yaw_rate = (float(c) for c in result.trajectory[k])
    ego = EgoState(x, y, theta, v, a, yaw_rate)
