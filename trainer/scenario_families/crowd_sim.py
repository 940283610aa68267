"""Walkers simulated with jupedsim (pedestrian dynamics), resampled to the scenario's time step.

``simulate_walkers(area, walkers, n_steps)`` runs jupedsim's Collision Free Speed Model (V2: per-agent
parameters; Tordeux et al. 2016, arXiv:1512.05597) on the walkable polygon ``area`` (shapely, holes allowed:
bins, poles and parked cars are holes) and returns each walker's positions at every scenario step it is in the
simulation.

* Each walker has a spawn step, a start position, waypoints it walks through in order (reached within
  ``WAYPOINT_TOLERANCE_M``), an exit polygon where it leaves the simulation, a desired speed, a radius and a
  time gap. It may wait at its start position until a release step (people waiting at a bus stop).
* A walker that cannot be placed at its spawn step (someone stands there) is placed at the first later step
  where it fits; one that never fits is left out (``WalkerTrack.xy`` is None).
* The model is deterministic (no random numbers inside), so the same inputs give the same tracks.
* Resampling: the simulation steps at ``SIM_DT_S`` = 0.02 s (first-order model; 5 iterations per 0.1 s
  scenario step) and a walker's position is read at every multiple of the scenario's dt, so the tracks are its
  positions at the scenario's time steps, not an interpolation. Against jupedsim's default 0.01 s (twice the
  cost), on a 40-walker crowd: median deviation 2 cm, at most 0.2 m where walkers meet; 0.05 s gave 0.14 m
  and 2 m. The walkable polygon is simplified to 5 cm first (``GEOMETRY_TOLERANCE_M``): 153 -> 28 vertices
  made it 2-8x faster at 2.6 cm deviation.
* The courtesy agent ("the ego's shadow"). Real people give way to a person walking with a white cane; the
  generated walkers are non-reactive (their tracks are fixed in the file). So that the scenario does not
  force the user against people who would have stepped aside, an extra agent walks the ego's nominal route
  at its nominal speed with a radius of ``courtesy_radius_m`` (the ego's 0.35 m plus the room people leave):
  walkers avoid it, and it is not written to the file. The hard levels use a smaller radius (less room).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mhhtof.trainer.scenario_generator import DT_S

#: jupedsim's iteration step [s] (module docstring).
SIM_DT_S = 0.02
#: The walkable polygon is simplified to this tolerance for jupedsim [m] (its cost grows with the vertices).
GEOMETRY_TOLERANCE_M = 0.05
#: Distance within which a waypoint counts as reached [m].
WAYPOINT_TOLERANCE_M = 0.8


@dataclass(frozen=True)
class Walker:
    """One simulated walker (all positions in the scenario's frame [m])."""

    spawn_step: int
    """Scenario step at which it appears."""
    position: tuple[float, float]
    waypoints: tuple[tuple[float, float], ...]
    """Visited in order before the exit."""
    exit_polygon: object
    """shapely Polygon inside the walkable area: the walker leaves the simulation when it gets there."""
    desired_speed_mps: float
    radius_m: float
    time_gap_s: float = 1.0
    """How closely it follows the walker ahead [s] (the model's T)."""
    release_step: int = 0
    """It stands at its start position until this scenario step (0: walks at once)."""


@dataclass(frozen=True)
class WalkerTrack:
    """Where a walker was: positions (m, 2) [m] from ``start_step`` on, one per scenario step."""

    start_step: int
    xy: np.ndarray | None
    """None: it could not be placed at all."""


def simulate_walkers(area, walkers: Sequence[Walker], n_steps: int, courtesy: Walker | None = None,
                     courtesy_radius_m: float = 0.6) -> list[WalkerTrack]:
    """Tracks of ``walkers`` over scenario steps 0 .. n_steps - 1 (module docstring); ``courtesy`` is the
    ego's shadow (its radius ``courtesy_radius_m``), simulated but not returned."""
    try:
        import jupedsim as jps
    except ModuleNotFoundError:
        raise ModuleNotFoundError("jupedsim is not installed: the crowd, parked_obstacles and bus_stop scenario "
                                  "families need it (pip install 'mhhtof[train]')") from None
    import shapely

    sim = jps.Simulation(model=jps.CollisionFreeSpeedModelV2(), geometry=walkable_geometry(area), dt=SIM_DT_S)
    per_step = int(round(DT_S / SIM_DT_S))
    everyone = list(walkers) + ([courtesy] if courtesy is not None else [])
    radii = [w.radius_m for w in walkers] + ([courtesy_radius_m] if courtesy is not None else [])
    exits: dict[int, int] = {}  # id(polygon) -> exit stage (walkers share their exits)
    journeys = [_journey(sim, jps, shapely, w, exits) for w in everyone]
    pending = sorted(range(len(everyone)), key=lambda i: (everyone[i].spawn_step, i))
    agent_of: dict[int, int] = {}        # walker index -> jupedsim agent id
    waiting: dict[int, int] = {}         # walker index -> its waiting-set stage, while it waits
    xy: list[list[tuple[float, float]]] = [[] for _ in everyone]
    first = [-1] * len(everyone)
    for step in range(n_steps):
        still = []
        for i in pending:
            w = everyone[i]
            if w.spawn_step > step:
                still.append(i)
                continue
            journey_id, stage_id, wait_stage = journeys[i]
            params = jps.CollisionFreeSpeedModelV2AgentParameters(
                position=tuple(w.position), desired_speed=float(w.desired_speed_mps), radius=float(radii[i]),
                time_gap=float(w.time_gap_s), journey_id=journey_id, stage_id=stage_id)
            try:
                agent_of[i] = sim.add_agent(params)
            except RuntimeError:  # someone stands where it would appear: try again next step
                still.append(i)
                continue
            first[i] = step
            if wait_stage is not None:
                waiting[i] = wait_stage
        pending = still
        for i in [i for i, stage in waiting.items() if everyone[i].release_step <= step]:
            sim.get_stage(waiting.pop(i)).state = jps.WaitingSetState.INACTIVE
        live = {a.id: a for a in sim.agents()}
        for i, aid in agent_of.items():
            agent = live.get(aid)
            if agent is not None:
                xy[i].append(tuple(agent.position))
        if not pending and not live:
            break  # everyone has left
        sim.iterate(per_step)
    tracks = []
    for i in range(len(walkers)):
        if first[i] < 0 or len(xy[i]) < 2:
            tracks.append(WalkerTrack(max(first[i], 0), None))
        else:
            tracks.append(WalkerTrack(first[i], np.asarray(xy[i], dtype=np.float64)))
    return tracks


def walkable_geometry(area):
    """``area`` as jupedsim takes it: slivers and spikes where the pieces of the walkable area meet removed
    (a 1 cm morphological closing and opening), then simplified to ``GEOMETRY_TOLERANCE_M``. jupedsim refuses a
    polygon whose boundary touches itself, which a simplified union can do where a spike doubles back."""
    import shapely
    clean = area.buffer(0.01, join_style="mitre").buffer(-0.02, join_style="mitre").buffer(0.01, join_style="mitre")
    simple = clean.simplify(GEOMETRY_TOLERANCE_M).buffer(0)
    if not isinstance(simple, shapely.Polygon):
        simple = max(simple.geoms, key=lambda g: g.area)
    return simple


def trim_to(tracks: Sequence[WalkerTrack], area) -> list[WalkerTrack]:
    """Each track cut to the steps from its first to its last position inside ``area`` (shapely): the parts
    where a walker is still on its way in or already far off the map are left out of the file (they only
    cost states). A track never inside becomes None."""
    import shapely
    out = []
    for track in tracks:
        if track.xy is None:
            out.append(track)
            continue
        inside = np.flatnonzero(shapely.contains_xy(area, track.xy[:, 0], track.xy[:, 1]))
        if inside.size < 2:
            out.append(WalkerTrack(track.start_step, None))
            continue
        a, b = int(inside[0]), int(inside[-1]) + 1
        out.append(WalkerTrack(track.start_step + a, track.xy[a:b]))
    return out


def _journey(sim, jps, shapely, walker: Walker, exits: dict[int, int]) -> tuple[int, int, int | None]:
    """(journey id, first stage id, waiting-set stage id or None) of one walker's route."""
    stages = []
    wait_stage = None
    if walker.release_step > walker.spawn_step:
        wait_stage = sim.add_waiting_set_stage([tuple(walker.position)])
        stages.append(wait_stage)
    stages.extend(sim.add_waypoint_stage(tuple(p), WAYPOINT_TOLERANCE_M) for p in walker.waypoints)
    exit_polygon = walker.exit_polygon
    if not isinstance(exit_polygon, shapely.Polygon):
        raise ValueError(f"exit_polygon must be a shapely Polygon, got {type(exit_polygon).__name__}")
    if id(exit_polygon) not in exits:  # jupedsim wants convex exits
        exits[id(exit_polygon)] = sim.add_exit_stage(exit_polygon.convex_hull)
    stages.append(exits[id(exit_polygon)])
    journey = jps.JourneyDescription(stages)
    for a, b in zip(stages[:-1], stages[1:]):
        journey.set_transition_for_stage(a, jps.Transition.create_fixed_transition(b))
    return sim.add_journey(journey), stages[0], wait_stage


__all__ = ["Walker", "WalkerTrack", "simulate_walkers", "trim_to", "SIM_DT_S", "WAYPOINT_TOLERANCE_M"]
