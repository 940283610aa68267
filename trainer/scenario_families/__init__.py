"""The everyday families of the assistive scenario generator (issue 9, "Training data").

Five families an assistive device meets every day, each with three difficulty levels; the level of a seed
is ``seed % 3`` (0 easy, 1 medium, 2 hard: the validation seeds 0-4 hold every level, the training seeds
spread evenly over them). Each family's module documents its levels in a table.

* ``crowd`` (``crowd.py``): a pedestrian zone with 10-40 walkers simulated with jupedsim: against the user,
  with it (slower ones ahead, faster ones overtaking), across from side streets.
* ``shared_path`` (``shared_path.py``): cyclists and e-scooters at 4-7 m/s on a shared foot and cycle path,
  overtaking and oncoming, with some walkers.
* ``parked_obstacles`` (``parked_obstacles.py``): bins, poles, signs and a car parked on the kerb narrow the
  sidewalk, with walkers (jupedsim) coming the other way; the narrowest gap is at least 1.3 m (the ego's
  0.7 m plus 0.3 m each side).
* ``turning_cars`` (``turning_cars.py``): the user crosses a side street at its mouth while cars turn into it
  from the main road across the crosswalk, yielding or not by level.
* ``bus_stop`` (``bus_stop.py``): a bus pulls in at the kerb, people alight and board across the user's path
  (jupedsim).

Solvable in principle, by construction: every draw is checked by ``free_path.check_free_path`` (a walk to
the goal within its window at the comfort speed, keeping the planner's personal space to people and
riders, 0.3 m to vehicles, nothing on the ego's start) and drawn again from the same random stream when it
fails (``MAX_DRAWS``), so the scenario of a seed is still one deterministic function of it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mhhtof.trainer.scenario_families.parts import N_LEVELS, FamilyDraw, level_of
from mhhtof.trainer.scenario_generator import EVERYDAY_FAMILIES

#: The everyday families (the generator lists them after the original four).
FAMILIES: tuple[str, ...] = EVERYDAY_FAMILIES
#: Draws tried per seed before the generator gives up (a failure is a generator bug, reported as such).
MAX_DRAWS = 8


class UnsolvableDraw(RuntimeError):
    """No draw of a family for a seed passed the free-path check (a generator bug)."""


def _builder(family: str) -> Callable[[int, int, np.random.Generator], FamilyDraw | None]:
    import importlib
    return importlib.import_module(f"mhhtof.trainer.scenario_families.{family}").build


def build(family: str, seed: int, rng: np.random.Generator) -> FamilyDraw:
    """The first draw of ``family`` at the level of ``seed`` that passes the free-path check."""
    from mhhtof.trainer.scenario_families.free_path import check_free_path
    if family not in FAMILIES:
        raise ValueError(f"family must be one of {FAMILIES}, got {family!r}")
    builder = _builder(family)
    level = level_of(seed)
    reasons = []
    for _ in range(MAX_DRAWS):
        draw = builder(int(seed), level, rng)
        if draw is None:  # the builder rejected its own draw (e.g. a crowd with too few walkers placed)
            reasons.append("draw rejected by the family")
            continue
        result = check_free_path(draw.lanelets, draw.route_ids, draw.obstacles,
                                 draw.problem.planning_problem_dict[1])
        if result.ok:
            return draw
        reasons.append(result.reason)
    raise UnsolvableDraw(f"{family} seed {seed}: no solvable draw in {MAX_DRAWS} tries ({'; '.join(reasons)})")


__all__ = ["FAMILIES", "N_LEVELS", "MAX_DRAWS", "FamilyDraw", "UnsolvableDraw", "build", "level_of"]
