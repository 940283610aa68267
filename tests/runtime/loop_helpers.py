"""Helpers of the loop tests: a straight sidewalk world, a closed-loop snapshot source with per-cycle fault
injection, and a tiny ONNX policy of the SPEC §13 interface (built with the onnx package).

Test modules import from here (pytest's default import mode puts this folder on ``sys.path``; no conftest, so
``tests/conftest.py`` stays the one named ``conftest``).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.loop import WorldSnapshot
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ObstacleType, ReferencePath


def sidewalk(length_m: float = 80.0, half_width_m: float = 1.5) -> tuple[ReferencePath, Corridor]:
    xs = np.linspace(-5.0, length_m, int(round((length_m + 5.0) / 0.5)) + 1)
    ref = ReferencePath.from_points(np.column_stack((xs, np.zeros_like(xs))))
    return ref, Corridor.constant(ref, half_width_m, -half_width_m)


def standing_box(config: PlannerConfig, x_m: float, y_m: float = 0.0, length_m: float = 0.6,
                 width_m: float = 3.4) -> ObstacleSet:
    states = np.zeros((1, config.n_steps, 4))
    states[0, :, 0] = x_m
    states[0, :, 1] = y_m
    return ObstacleSet.from_arrays(states, [length_m], [width_m], [int(ObstacleType.STATIC)], dt_s=config.dt_s)


class ScriptedSource:
    """Closed loop on a world: the ego follows row 1.. of its plans (interpolated by the period), obstacles as
    given; ``inject[cycle](snapshot)`` may replace a cycle's snapshot (a fault), ``on_cycle[cycle]()`` runs before
    it (e.g. pull the serial port). Ends after ``n_cycles``."""

    def __init__(self, config: PlannerConfig, n_cycles: int, obstacles: ObstacleSet | None = None,
                 ego: EgoState | None = None, world: tuple[ReferencePath, Corridor] | None = None,
                 inject: dict[int, Callable[[WorldSnapshot], object]] | None = None,
                 on_cycle: dict[int, Callable[[], None]] | None = None) -> None:
        self.config = config
        self.ref, self.corridor = world or sidewalk()
        self.obstacles = obstacles if obstacles is not None else ObstacleSet.empty(config.n_steps, config.dt_s)
        self.ego = ego or EgoState(0.0, 0.0, 0.0, 1.0)
        self.n_cycles = n_cycles
        self.inject = inject or {}
        self.on_cycle = on_cycle or {}
        self.cycles_seen: list[int] = []
        self.cycles_done = 0
        self.t_s = 0.0

    @property
    def done(self) -> bool:
        return self.cycles_done >= self.n_cycles

    def snapshot(self, cycle: int, t_s: float):
        first = cycle not in self.cycles_seen          # the loop's prepare() reads cycle 0 once more
        self.cycles_seen.append(cycle)
        if first and cycle in self.on_cycle:
            self.on_cycle[cycle]()
        snap = WorldSnapshot(t_s, self.ego, self.obstacles, self.ref, self.corridor)
        if cycle in self.inject:
            return self.inject[cycle](snap)
        return snap

    def feedback(self, trajectory, has_plan: bool, t_s: float, dt_s: float) -> None:
        if has_plan and trajectory is not None:
            pos = dt_s / self.config.dt_s
            i = min(int(pos + 1e-9), trajectory.shape[0] - 2)
            w = pos - i
            row = (1.0 - w) * trajectory[i] + w * trajectory[i + 1]
            self.ego = EgoState(float(row[1]), float(row[2]), float(row[3]), max(float(row[4]), 0.0),
                                float(row[5]), float(row[7]))
        self.t_s = t_s + dt_s
        self.cycles_done += 1


def nan_ego(snap: WorldSnapshot) -> WorldSnapshot:
    return replace(snap, ego=EgoState(math.nan, snap.ego.y_m, snap.ego.theta_rad, snap.ego.v_mps))


def policy_props(config: PlannerConfig, obs_dim: int = 21, hidden: int = 8) -> dict[str, str]:
    """The SPEC §13 metadata an exported policy carries (the keys ``mhhtof export`` writes) for a planner config."""
    import json

    from mhhtof.runtime.observation import COG_FEATURES, WEIGHT_FEATURES

    lo, hi = np.asarray(config.lambda_min, dtype=float), np.asarray(config.lambda_max, dtype=float)
    props = {"schema_version": "1", "profile": config.profile.name, "obs_dim": str(obs_dim),
             "obs_layout": json.dumps(list(COG_FEATURES + (WEIGHT_FEATURES if obs_dim > 15 else ()))),
             "obs_bound": "5.0", "obs_normalization": "none", "action_dim": "6",
             "action_layout": json.dumps([w.replace("lambda_", "") for w in WEIGHT_FEATURES]),
             "action_low": "-1.0", "action_high": "1.0", "lambda_min": json.dumps(lo.tolist()),
             "lambda_max": json.dumps(hi.tolist()), "lambda_default": json.dumps(list(config.lambda_default)),
             "lambda_delta": json.dumps((0.1 * (hi - lo)).tolist()), "hidden_size": str(hidden), "recurrent": "true",
             "variant": "test-tiny", "algorithm": "none", "training_steps": "0", "seed": "0",
             "source_run": "tests/runtime/loop_helpers.py", "source_model": "tiny_policy"}
    return {"mhhtof." + k: v for k, v in props.items()}


def tiny_policy(path: Path, obs_dim: int = 21, hidden: int = 8, profile: str = "pedestrian") -> Path:
    """An ONNX graph of the SPEC §13 interface and metadata: action = tanh(obs W) with fixed random W,
    h_out = h + 1 (masked by episode_start), c_out = c."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    rng = np.random.default_rng(0)
    w = (0.3 * rng.standard_normal((obs_dim, 6))).astype(np.float32)
    inits = [numpy_helper.from_array(w, "w"), numpy_helper.from_array(np.ones(1, dtype=np.float32), "one")]
    nodes = [
        helper.make_node("MatMul", ["obs", "w"], ["pre"]),
        helper.make_node("Tanh", ["pre"], ["action"]),
        helper.make_node("Sub", ["one", "episode_start"], ["keep"]),
        helper.make_node("Mul", ["h", "keep"], ["h_eff"]),
        helper.make_node("Add", ["h_eff", "one"], ["h_out"]),
        helper.make_node("Identity", ["c"], ["c_out"]),
    ]
    f32 = TensorProto.FLOAT
    graph = helper.make_graph(
        nodes, "tiny_loop_policy",
        [helper.make_tensor_value_info("obs", f32, [1, obs_dim]),
         helper.make_tensor_value_info("h", f32, [1, 1, hidden]),
         helper.make_tensor_value_info("c", f32, [1, 1, hidden]),
         helper.make_tensor_value_info("episode_start", f32, [1])],
        [helper.make_tensor_value_info("action", f32, [1, 6]),
         helper.make_tensor_value_info("h_out", f32, [1, 1, hidden]),
         helper.make_tensor_value_info("c_out", f32, [1, 1, hidden])],
        inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    helper.set_model_props(model, policy_props(PlannerConfig.for_profile(profile), obs_dim, hidden))
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path
