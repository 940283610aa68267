"""A planning input as data: JSON schema, validation, and the built-in demo (``mhhtof plan``).

JSON schema (SI units; every field checked, errors name the field)::

    {
      "profile": "vehicle" | "pedestrian",                 # optional, default "vehicle"
      "reference_path": [[x, y], ...],                      # >= 2 distinct points [m]
      "ds_m": 0.5,                                          # optional resampling step [m]
      "corridor": {"d_left_m": 3.5, "d_right_m": -3.5},     # edge offsets [m]: numbers, or lists with one
                                                            # value per reference_path point
      "ego": {"x_m": 0, "y_m": 0, "theta_rad": 0, "v_mps": 5, "a_mps2": 0, "yaw_rate_radps": 0},
      "obstacles": [                                        # optional
        {"type": "car", "length_m": 4.5, "width_m": 1.8,
         "states": [[x, y, theta, v], ...]},                # one row per planner step (t0 + k dt), or
        {"type": "pedestrian", "length_m": 0.6, "width_m": 0.6,
         "constant_velocity": {"x_m": 20, "y_m": 3, "theta_rad": -1.57, "v_mps": 1.2}}
      ],
      "weights": [1, 1, 1, 1, 1, 1],                        # optional lambda [AE, JM, VO, OPP, RFP, SC]
      "v_desired_mps": 8.0,                                 # optional
      "budget_ms": 5.0                                      # optional
    }
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ObstacleType, ReferencePath


@dataclass(frozen=True)
class PlanningInput:
    """Everything one ``Planner.plan`` call needs, plus the config to build the planner."""

    config: PlannerConfig
    reference_path: ReferencePath
    corridor: Corridor
    ego: EgoState
    obstacles: ObstacleSet
    weights: np.ndarray
    v_desired_mps: float | None = None
    budget_ms: float | None = None


def _number(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    try:
        number = float(value)               # a JSON integer may be too large for a float (OverflowError)
    except OverflowError:
        raise ValueError(f"{name} must be a finite number, got an integer of {len(str(value))} digits") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return number


def _type_of(value, name: str) -> int:
    if isinstance(value, str):
        try:
            return int(ObstacleType[value.upper()])
        except KeyError:
            raise ValueError(f"{name} must be one of {[t.name.lower() for t in ObstacleType]}, got {value!r}") from None
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < len(ObstacleType):
        return value
    raise ValueError(f"{name} must be an obstacle type name, got {value!r}")


def _edges_on_path(values, raw_xy: np.ndarray, path: ReferencePath, name: str) -> np.ndarray:
    if isinstance(values, (int, float)) and not isinstance(values, bool):
        return np.full(path.n_points, _number(values, name))
    try:
        arr = np.asarray(values, dtype=np.float64) if isinstance(values, list) else None
    except (TypeError, ValueError, OverflowError):
        arr = None
    if arr is None or arr.shape != (raw_xy.shape[0],) or not np.isfinite(arr).all():
        raise ValueError(f"{name} must be a number or a list of {raw_xy.shape[0]} finite numbers "
                         "(one per reference_path point)")
    s_raw, _ = path.project(raw_xy[:, 0], raw_xy[:, 1])
    order = np.argsort(s_raw)
    return np.interp(path.s, s_raw[order], arr[order])


def parse_input(data: dict, profile: str | None = None) -> PlanningInput:
    """Validate a planning-input dict (module docstring) and build the world model. ValueError names the
    offending field. ``profile`` overrides the file's profile."""
    if not isinstance(data, dict):
        raise ValueError("planning input must be a JSON object")
    name = profile or data.get("profile", "vehicle")
    config = PlannerConfig.for_profile(name)
    if "reference_path" not in data:
        raise ValueError("reference_path is required")
    try:
        raw = np.asarray(data["reference_path"], dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ValueError("reference_path must be a list of [x, y] numbers") from None
    ds = _number(data.get("ds_m", 0.5), "ds_m")
    path = ReferencePath.from_points(raw, ds_m=ds)
    cor = data.get("corridor")
    if not isinstance(cor, dict) or "d_left_m" not in cor or "d_right_m" not in cor:
        raise ValueError("corridor must be an object with d_left_m and d_right_m")
    corridor = Corridor(path, _edges_on_path(cor["d_left_m"], raw, path, "corridor.d_left_m"),
                        _edges_on_path(cor["d_right_m"], raw, path, "corridor.d_right_m"))
    e = data.get("ego")
    if not isinstance(e, dict):
        raise ValueError("ego must be an object with x_m, y_m, theta_rad, v_mps")
    ego = EgoState(*(_number(e.get(k), f"ego.{k}") for k in ("x_m", "y_m", "theta_rad", "v_mps")),
                   a_mps2=_number(e.get("a_mps2", 0.0), "ego.a_mps2"),
                   yaw_rate_radps=_number(e.get("yaw_rate_radps", 0.0), "ego.yaw_rate_radps"))
    n = config.n_steps
    obs_list = data.get("obstacles", [])
    if not isinstance(obs_list, list):
        raise ValueError("obstacles must be a list")
    states = np.zeros((len(obs_list), n, 4))
    lengths = np.zeros(len(obs_list))
    widths = np.zeros(len(obs_list))
    types = np.zeros(len(obs_list), dtype=np.int64)
    for j, o in enumerate(obs_list):
        field = f"obstacles[{j}]"
        if not isinstance(o, dict):
            raise ValueError(f"{field} must be an object")
        types[j] = _type_of(o.get("type", "unknown"), f"{field}.type")
        lengths[j] = _number(o.get("length_m"), f"{field}.length_m")
        widths[j] = _number(o.get("width_m"), f"{field}.width_m")
        if "states" in o:
            try:
                st = np.asarray(o["states"], dtype=np.float64)
            except (TypeError, ValueError, OverflowError):
                raise ValueError(f"{field}.states must be a list of [x, y, theta, v]") from None
            if st.ndim != 2 or st.shape[1] != 4 or st.shape[0] < n or not np.isfinite(st).all():
                raise ValueError(f"{field}.states must be >= {n} finite rows [x, y, theta, v]")
            states[j] = st[:n]
        elif "constant_velocity" in o:
            cv = o["constant_velocity"]
            if not isinstance(cv, dict):
                raise ValueError(f"{field}.constant_velocity must be an object")
            x, y, th, v = (_number(cv.get(k), f"{field}.constant_velocity.{k}")
                           for k in ("x_m", "y_m", "theta_rad", "v_mps"))
            t = np.arange(n) * config.dt_s
            states[j, :, 0] = x + v * math.cos(th) * t
            states[j, :, 1] = y + v * math.sin(th) * t
            states[j, :, 2] = th
            states[j, :, 3] = v
        else:
            raise ValueError(f"{field} needs states or constant_velocity")
    obstacles = ObstacleSet.from_arrays(states, lengths, widths, types, dt_s=config.dt_s,
                                        sigma0_m=config.sigma0_m, sigma_rate_lon_mps=config.sigma_rate_lon_mps,
                                        sigma_rate_lat_mps=config.sigma_rate_lat_mps)
    try:
        weights = np.asarray(data.get("weights", config.lambda_default), dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        weights = np.zeros(0)
    if weights.shape != (6,) or not np.isfinite(weights).all() or (weights < 0).any():
        raise ValueError("weights must be 6 finite numbers >= 0 [AE, JM, VO, OPP, RFP, SC]")
    v_des = data.get("v_desired_mps")
    budget = data.get("budget_ms")
    return PlanningInput(config, path, corridor, ego, obstacles, weights,
                         None if v_des is None else _number(v_des, "v_desired_mps"),
                         None if budget is None else _number(budget, "budget_ms"))


def load_input(path: str | Path, profile: str | None = None) -> PlanningInput:
    """Read and validate a planning-input JSON file."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"input file {path} is not UTF-8 text (JSON): {exc}") from None
    except OSError as exc:
        raise ValueError(f"cannot read input file {path}: {exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"input file {path} is not valid JSON: {exc}") from None
    return parse_input(data, profile)


def demo_input(profile: str = "vehicle") -> dict:
    """The built-in demo as a planning-input dict: a curved path and a few obstacles."""
    if profile == "pedestrian":
        t = np.linspace(0.0, 1.2, 61)
        xy = np.column_stack((25.0 * np.sin(t), 25.0 * (1.0 - np.cos(t))))
        return {
            "profile": "pedestrian",
            "reference_path": xy.round(4).tolist(),
            "corridor": {"d_left_m": 1.5, "d_right_m": -1.5},
            "ego": {"x_m": 0.0, "y_m": 0.0, "theta_rad": 0.0, "v_mps": 1.0},
            "obstacles": [
                {"type": "pedestrian", "length_m": 0.6, "width_m": 0.6,
                 "constant_velocity": {"x_m": 4.0, "y_m": 0.4, "theta_rad": 0.0, "v_mps": 0.5}},
                {"type": "bicycle", "length_m": 1.8, "width_m": 0.6,
                 "constant_velocity": {"x_m": 9.0, "y_m": 2.2, "theta_rad": 3.0, "v_mps": 3.0}},
                {"type": "static", "length_m": 0.5, "width_m": 0.5,
                 "constant_velocity": {"x_m": 2.5, "y_m": -0.9, "theta_rad": 0.0, "v_mps": 0.0}},
            ],
        }
    t = np.linspace(0.0, 1.0, 101)
    xy = np.column_stack((80.0 * np.sin(t), 80.0 * (1.0 - np.cos(t))))
    return {
        "profile": "vehicle",
        "reference_path": xy.round(4).tolist(),
        "corridor": {"d_left_m": 5.25, "d_right_m": -1.75},
        "ego": {"x_m": 0.0, "y_m": 0.0, "theta_rad": 0.0, "v_mps": 7.0},
        "obstacles": [
            {"type": "car", "length_m": 4.5, "width_m": 1.8,
             "constant_velocity": {"x_m": 18.0, "y_m": 2.0, "theta_rad": 0.22, "v_mps": 3.0}},
            {"type": "truck", "length_m": 9.0, "width_m": 2.5,
             "constant_velocity": {"x_m": 45.0, "y_m": 17.0, "theta_rad": 3.7, "v_mps": 6.0}},
            {"type": "static", "length_m": 2.0, "width_m": 1.0,
             "constant_velocity": {"x_m": 30.0, "y_m": 3.0, "theta_rad": 0.38, "v_mps": 0.0}},
        ],
    }


__all__ = ["PlanningInput", "parse_input", "load_input", "demo_input"]
