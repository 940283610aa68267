"""``EnvConfig``: every tuning value of the training environment in one typed, frozen config (issue 9).

The environment (``trainer/env.py``) used to keep these as module globals (``CORRIDOR_MARGIN_M``,
``GOAL_TAPER_M``, ``START_HOLD_M``, ``START_FADE_M``) and constructor keywords (``reward_config``,
``max_episode_steps``, ``paper_obs``, ``corridor_margin_m``). A training run must record exactly the
environment it trained in, so they are one dataclass now, which ``MhhtofEnv`` takes (default
``EnvConfig()``, the behaviour before) and which a run folder saves as JSON (``to_dict`` / ``from_dict``,
``save_json`` / ``load_json``). The planner's own settings stay in ``PlannerConfig`` (runtime side).

What each value means is documented on its field; ``env.py``'s module docstring says why the corridor is
shaped as it is, ``termination.py`` how the late-arrival grace period ends an episode, ``reward.py`` the reward.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from mhhtof.runtime.planning_context import CorridorShaping
from mhhtof.runtime.profiles import EgoProfile
from mhhtof.trainer.reward import RewardConfig

#: Bumped when a field changes its meaning; ``from_dict`` refuses a dictionary of another version.
ENV_CONFIG_VERSION = 1


@dataclass(frozen=True)
class EnvConfig:
    """Tuning values of ``MhhtofEnv`` (SPEC §9); the defaults reproduce the environment of issue 8."""

    corridor_margin_m: float = 0.1
    """Narrowing of the planner's corridor on each side for a rectangular ego [m]: a small tracking margin on
    top of the planner's footprint-corridor check (0.25 m cost DEU_Salzwedel-80_1 its goal; env.py docstring)."""
    disc_corridor_margin_m: float = 0.1
    """The same for a disc ego [m]: no heading overhang, but the lane-edge offsets are measured along normals
    of the reference path and miss an inner corner's vertex by a few centimetres in tight turns."""
    goal_taper_m: float = 20.0
    """Goal narrowing (the corridor kept within the goal region's lateral extent) tapers in over this distance
    from the entry of the goal's stretch of path, at most over half the stretch [m]."""
    start_hold_m: float = 10.0
    """Start widening (an ego that starts across a lane edge): full width within this distance of the ego's
    start [m] ..."""
    start_fade_m: float = 30.0
    """... then a linear fade back to the lane over this distance ahead [m]."""
    late_arrival_grace_s: float = 2.0
    """Grace period after the goal's time window [s]: reaching the goal (every condition but the time) within
    it ends the episode as a late arrival (reward -300), after it the episode times out (-8000). Counted in
    scenario steps, ceil(grace / dt) (20 at 0.1 s). 0: no grace, a late arrival cannot happen. 2 s, not the
    window's length: most windows here are one or two steps (0.1-0.2 s), too short to be late in; 2 s is
    about 28 m at the vehicle's v_max (3.6 m at the pedestrian's), a near miss of the window, not a detour."""
    max_episode_steps: int | None = None
    """Truncate an episode after this many steps (reason "step_limit"); None: the scenario decides (goal,
    failure or timeout always end it)."""
    paper_obs: bool = False
    """True: the paper's 15 observation features; False: those plus the current six weights (21, SPEC §9)."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    """Weights of the hierarchical reward and the no-feasible limit (``trainer/reward.py``)."""

    def __post_init__(self) -> None:
        for name in ("corridor_margin_m", "disc_corridor_margin_m"):
            value = getattr(self, name)
            if not (_is_number(value) and 0.0 <= value < 5.0):
                raise ValueError(f"EnvConfig.{name} must be a number in [0, 5) [m], got {value!r}")
        for name in ("goal_taper_m", "start_fade_m"):
            value = getattr(self, name)
            if not (_is_number(value) and 0.0 < value < 1e4):
                raise ValueError(f"EnvConfig.{name} must be a number in (0, 1e4) [m], got {value!r}")
        if not (_is_number(self.start_hold_m) and 0.0 <= self.start_hold_m < 1e4):
            raise ValueError(f"EnvConfig.start_hold_m must be a number in [0, 1e4) [m], got {self.start_hold_m!r}")
        if not (_is_number(self.late_arrival_grace_s) and 0.0 <= self.late_arrival_grace_s <= 600.0):
            raise ValueError(f"EnvConfig.late_arrival_grace_s must be a number in [0, 600] [s], "
                             f"got {self.late_arrival_grace_s!r}")
        steps = self.max_episode_steps
        if steps is not None and not (isinstance(steps, int) and not isinstance(steps, bool) and steps >= 1):
            raise ValueError(f"EnvConfig.max_episode_steps must be None or an int >= 1, got {steps!r}")
        if not isinstance(self.paper_obs, bool):
            raise ValueError(f"EnvConfig.paper_obs must be a bool, got {self.paper_obs!r}")
        if not isinstance(self.reward, RewardConfig):
            raise ValueError(f"EnvConfig.reward must be a RewardConfig, got {type(self.reward).__name__}")

    @classmethod
    def for_profile(cls, profile: str, **changes: Any) -> EnvConfig:
        """The default environment of ego profile ``profile`` (a name): ``EnvConfig()`` with the profile's
        reward (``RewardConfig.for_profile``: lambda_risk 0.01 for the pedestrian, reward.py docstring), then
        ``changes`` applied."""
        values: dict[str, Any] = {"reward": RewardConfig.for_profile(profile)}
        values.update(changes)
        return cls(**values)

    def late_grace_steps(self, dt_s: float) -> int:
        """The grace period in scenario steps of ``dt_s`` [s]: ceil(late_arrival_grace_s / dt_s)."""
        if not (_is_number(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be a positive number [s], got {dt_s!r}")
        return int(math.ceil(self.late_arrival_grace_s / dt_s - 1e-9))  # 2.0 / 0.1 is 20.000000000000004

    def corridor_margin_for(self, profile: EgoProfile) -> float:
        """The corridor margin [m] for ``profile`` (a disc or a rectangle)."""
        return float(self.disc_corridor_margin_m if profile.disc else self.corridor_margin_m)

    def corridor_shaping(self, profile: EgoProfile) -> CorridorShaping:
        """The planner corridor's shaping for ``profile`` (``runtime/planning_context.py``): its margin, the goal
        taper, the start hold and fade."""
        return CorridorShaping(margin_m=self.corridor_margin_for(profile), goal_taper_m=float(self.goal_taper_m),
                               start_hold_m=float(self.start_hold_m), start_fade_m=float(self.start_fade_m))

    # --- persistence ------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary (the reward nested under "reward", plus "version")."""
        data = asdict(self)
        data["version"] = ENV_CONFIG_VERSION
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EnvConfig:
        """The config ``to_dict`` wrote; unknown keys or another version raise ValueError (a typo must not
        fall back to a default silently). Missing keys take their defaults."""
        if not isinstance(data, dict):
            raise ValueError(f"EnvConfig.from_dict needs a dict, got {type(data).__name__}")
        data = dict(data)
        version = data.pop("version", ENV_CONFIG_VERSION)
        if version != ENV_CONFIG_VERSION:
            raise ValueError(f"EnvConfig version {version!r} is not {ENV_CONFIG_VERSION} (this code's)")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"EnvConfig: unknown keys {unknown}; known: {sorted(known)}")
        reward = data.pop("reward", None)
        if reward is not None:
            if not isinstance(reward, dict):
                raise ValueError(f"EnvConfig.reward must be a dict of RewardConfig fields, got {reward!r}")
            reward_known = {f.name for f in fields(RewardConfig)}
            reward_unknown = sorted(set(reward) - reward_known)
            if reward_unknown:
                raise ValueError(f"EnvConfig.reward: unknown keys {reward_unknown}")
            data["reward"] = RewardConfig(**reward)
        return cls(**data)

    def save_json(self, path: str | Path) -> Path:
        """Write ``to_dict()`` as indented JSON to ``path`` (e.g. ``RUN_DIR/env_config.json``)."""
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=2, sort_keys=True) + "\n")
        return path

    @classmethod
    def load_json(cls, path: str | Path) -> EnvConfig:
        """The config ``save_json`` wrote."""
        return cls.from_dict(json.loads(Path(path).read_text()))


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


__all__ = ["EnvConfig", "ENV_CONFIG_VERSION"]
