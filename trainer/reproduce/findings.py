"""Plain sentences comparing our numbers with the paper's, generated from the tables' rows (never written by
hand, so they cannot go stale): for each of the paper's claims (issue 12) what the paper reports, what we
measured, whether it is reproduced, and where it is not, the reasons as far as they are known — each reason is
a fact of this sweep (its steps, seeds, scenarios, the cost function) that the sentence states with its number.

The claims (vehicle profile, the paper's domain; ``lstm-resb`` against ``ppo-mlp`` as the paper's baseline):
convergence in about half the steps (CS 520k vs 1M), average cost -30.3 %, cost variance -53.3 %, ego risk
-77.2 %, obstacle risk -80.6 %, the goal reached on every Table 10 scenario where the baseline fails on one. Then,
for both profiles, issue 9's criterion against the fixed-weight planner: a higher goal rate, or the same with a
lower cost, and no more collisions. A difference within the spread over seeds (one std, combined for two
learned variants) is reported as such, not as a result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from mhhtof.trainer.reproduce import paper
from mhhtof.trainer.reproduce.sweep import FIXED
from mhhtof.trainer.reproduce.tables import Table

OURS, BASELINE = "lstm-resb", "ppo-mlp"


@dataclass(frozen=True)
class Context:
    """Facts of the sweep that the reasons quote."""

    steps_per_run: int | None
    """The largest number of steps any run of the profile trained [env steps]."""
    eval_every_steps: int | None
    seeds: int
    n_val: int
    n_report: int
    n_train: int


def _pct(x: float) -> str:
    return f"{100.0 * x:+.1f} %"


def _row(table: Table, algorithm: str, source: str = "ours", **match: Any) -> dict[str, Any] | None:
    for row in table.rows:
        if row["algorithm"] == algorithm and row["source"] == source and all(row.get(k) == v for k, v in match.items()):
            return row
    return None


def _mean(row: dict[str, Any] | None, key: str) -> float | None:
    if row is None:
        return None
    value = row.get(f"{key}_mean")
    return None if value is None or (isinstance(value, float) and not math.isfinite(value)) else float(value)


def _std(row: dict[str, Any] | None, key: str) -> float:
    value = None if row is None else row.get(f"{key}_std")
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else 0.0


def _n(row: dict[str, Any] | None, key: str) -> int:
    return 0 if row is None else int(row.get(f"{key}_n") or 0)


def convergence(table6: Table, ctx: Context) -> str:
    """CS of lstm-resb against ppo-mlp beside the paper's 520,000 vs 1,000,000."""
    claim = ("Paper: LSTM-ResB PPO converges at 520,000 steps, its PPO baseline at 1,000,000 (Table 6, ratio "
             "0.52).")
    ours, base = _row(table6, OURS), _row(table6, BASELINE)
    if ours is None or base is None:
        return claim + f" Not compared: the sweep has no {OURS if ours is None else BASELINE} runs."
    cs_o, cs_b = _mean(ours, "CS"), _mean(base, "CS")
    text = (f"{claim} Ours: {OURS} converged in {_n(ours, 'CS')} of {ours['seeds']} seeds"
            + (f" (CS {cs_o:,.0f} steps on average)" if cs_o is not None else "")
            + f", {BASELINE} in {_n(base, 'CS')} of {base['seeds']}"
            + (f" (CS {cs_b:,.0f})" if cs_b is not None else "") + ".")
    if cs_o is not None and cs_b is not None and cs_b > 0:
        ratio = cs_o / cs_b
        verdict = "reproduced" if ratio < 1.0 else "not reproduced"
        text += f" Ratio {ratio:.2f}: {verdict}."
        if ratio >= 1.0:
            text += " " + _reasons_training(ctx)
        return text
    return text + " Not comparable. " + _reasons_training(ctx)


def _reasons_training(ctx: Context) -> str:
    steps = "an unknown number of" if ctx.steps_per_run is None else f"{ctx.steps_per_run:,}"
    window = "" if ctx.eval_every_steps is None else (
        f" (convergence needs the smoothed reward to stay in its band for 5 evaluations, 5 × "
        f"{ctx.eval_every_steps:,} = {5 * ctx.eval_every_steps:,} steps before the end)")
    return (f"Reason as far as known: our runs trained {steps} steps each, the paper more than 1,000,000 (its CS "
            f"reach 1,560,000){window}; {ctx.seeds} seed(s) here, one run in the paper.")


def _cost_scale(ours: float, theirs: float) -> str:
    ratio = ours / theirs if theirs else math.nan
    return (f"our figure is {ratio:.3g}× the paper's: our cost is λ₀·φ, the six normalised stage-2 terms of SPEC §7 "
            "at the default weights, a different function from the paper's (whose own Tables 8 and 10 are on "
            "two scales, 0.12–0.17 and 5–53), so only the relative change is compared")


def relative(table8: Table, key: str, what: str, claimed: float, ctx: Context) -> str:
    """A Table 8 figure of lstm-resb relative to ppo-mlp (and to the fixed planner) beside the paper's change."""
    index = {"mean_avg_cost": 0, "mean_var_cost": 1, "mean_avg_ego_risk": 2, "mean_avg_obstacle_risk": 3}[key]
    theirs = paper.TABLE8["LSTM-ResB PPO"][index]
    text = f"Paper: {what} {_pct(claimed)} (LSTM-ResB PPO against its PPO baseline, Table 8)."
    ours_row, base_row = _row(table8, OURS), _row(table8, BASELINE)
    ours, base, fixed = (_mean(_row(table8, a), key) for a in (OURS, BASELINE, FIXED))
    if ours is None:
        return text + f" Not compared: no {OURS} evaluation."
    parts = []
    reproduced = False
    if base is not None and base != 0:
        change = paper.relative_change(ours, base)
        spread = math.hypot(_std(ours_row, key), _std(base_row, key))
        within = abs(ours - base) <= spread
        reproduced = (change < 0) == (claimed < 0) and not within
        parts.append(f"{OURS} against {BASELINE} {_pct(change)}"
                     + (f" (the difference, {abs(ours - base):.3g}, is within the spread over seeds, {spread:.3g})"
                        if within else "" if (change < 0) == (claimed < 0) else " (the other direction)"))
    elif base is not None:
        parts.append(f"{BASELINE} has {what} 0, no relative change")
    if fixed is not None and fixed != 0:
        parts.append(f"against the fixed-weight planner {_pct(paper.relative_change(ours, fixed))}")
    text += " Ours (vehicle, held-out scenarios): " + ("; ".join(parts) if parts else "no baseline") + "."
    if base is None:
        text += f" Not comparable: no {BASELINE} evaluation."
    elif not reproduced:
        text += (f" Not reproduced. Reason as far as known: the held-out scenarios differ ({ctx.n_val} validation "
                 f"files and {ctx.n_report} Table 10 scenarios, one of them a substitute), and "
                 + _reasons_training(ctx)[len("Reason as far as known: "):])
    else:
        text += " Reproduced in direction (beyond the spread over seeds)."
    if key in ("mean_avg_cost", "mean_var_cost") and theirs > 0:
        text += " Scale: " + _cost_scale(ours, theirs) + "."
    return text


def goals(table10: Table) -> str:
    """Table 10: the goal reached by lstm-resb and ppo-mlp per scenario, against the paper's."""
    text = ("Paper: LSTM-ResB PPO reaches the goal on all three Table 10 scenarios; its baseline fails on "
            "DEU_Lengede-21_1_T-15 (Table 10).")
    parts = []
    for scenario in paper.TABLE10:
        shown = []
        for algorithm in (FIXED, OURS, BASELINE):
            row = _row(table10, algorithm, scenario=scenario)
            value = _mean(row, "goal_reached")
            if value is not None:
                shown.append(f"{algorithm} {value:.2f}")
        if shown:
            sub = paper.SUBSTITUTES.get(scenario)
            parts.append(f"{scenario}{' (for ' + sub + ')' if sub else ''}: " + ", ".join(shown))
    if not parts:
        return text + " Not compared: no Table 10 scenario was evaluated."
    text += " Ours, share of seeds that reached the goal: " + "; ".join(parts) + "."
    ours_all = all((_mean(_row(table10, OURS, scenario=s), "goal_reached") or 0.0) == 1.0 for s in paper.TABLE10
                   if _row(table10, OURS, scenario=s) is not None)
    text += (" Reproduced for LSTM-ResB (every seed reaches every goal)." if ours_all else
             " Not reproduced: LSTM-ResB misses a goal there. Reason as far as known: DEU_Salzwedel-80_1_T-2 is a "
             "different scenario from the paper's Lengede, and our planner's limits (SPEC §1) and goal handling are "
             "our own; the fixed-weight planner's row shows what the planner alone does.")
    return text


#: Seeds a learned variant needs before ``against_fixed`` judges it (issue 9: at least 3) [-].
MIN_SEEDS = 3


def against_fixed(profile: str, table8: Table, which: str = "") -> list[str]:
    """Issue 9's criterion for every learned variant of ``profile``: a goal counts when it was reached safely
    (no collision, and for the pedestrian profile no pass closer than 0.3 m to a person: a failure even without
    contact), and the learned policy must have no more collisions and no more close passes. ``which`` names the
    scenario set ``table8`` holds (said in every sentence)."""
    fixed = _row(table8, FIXED)
    if fixed is None:
        return [f"{profile}: no fixed-weight evaluation to compare with."]
    keys = ("success_rate", "mean_avg_cost", "collision_rate", "close_pass_rate")
    out = []
    fg, fc, fk, fp = (_mean(fixed, k) for k in keys)
    for row in table8.rows:
        if row["source"] != "ours" or row["algorithm"] == FIXED:
            continue
        g, c, k, p = (_mean(row, key) for key in keys)
        if None in (g, c, k, p, fg, fc, fk, fp):
            out.append(f"{profile}, {row['algorithm']}: not compared (a figure is missing).")
            continue
        tol = 1e-9
        no_worse = k <= fk + tol and p <= fp + tol
        seeds = int(row.get("seeds") or 0)
        if seeds < MIN_SEEDS:
            verdict = (f"not judged: {seeds} seed(s), fewer than {MIN_SEEDS} (no spread to compare the difference "
                       "with)")
        elif g > fg + tol and no_worse:
            verdict = "beats it (a higher safe goal rate, no more collisions or close passes)"
        elif abs(g - fg) <= tol and c < fc - _std(row, "mean_avg_cost") and no_worse:
            verdict = "beats it (the same safe goal rate at a lower cost, no more collisions or close passes)"
        elif abs(g - fg) <= tol and c < fc and no_worse:
            verdict = (f"does not beat it: the same safe goal rate, and its lower cost is within the spread over "
                       f"seeds ({_std(row, 'mean_avg_cost'):.3g})")
        else:
            verdict = "does not beat it"
        out.append(f"{profile}, {row['algorithm']} ({row['seeds']} seeds) against the fixed-weight planner"
                   + (f" on the {which} scenarios" if which else "") + ": safe "
                   f"goal rate {g:.3f} vs {fg:.3f}, cost {c:.4g} vs {fc:.4g}, collision rate {k:.3f} vs {fk:.3f}, "
                   f"close-pass rate {p:.3f} vs {fp:.3f}: {verdict}.")
    return out


def vehicle_findings(table6: Table | None, table8: Table | None, table10: Table | None, ctx: Context) -> list[str]:
    out = []
    if table6 is not None:
        out.append(convergence(table6, ctx))
    if table8 is not None:
        for key, what, claimed in (("mean_avg_cost", "the average cost", -0.303),
                                   ("mean_var_cost", "the cost variance", -0.533),
                                   ("mean_avg_ego_risk", "the ego risk", -0.772),
                                   ("mean_avg_obstacle_risk", "the obstacle risk", -0.806)):
            out.append(relative(table8, key, what, claimed, ctx))
    if table10 is not None:
        out.append(goals(table10))
    return out


def reward_scale(table6: Table, profile: str) -> str | None:
    """Our final validation reward of lstm-resb beside the paper's 861, with the fixed planner's level."""
    ours, fixed = _row(table6, OURS), _row(table6, FIXED)
    fp, level = _mean(ours, "FP"), _mean(fixed, "FP")
    if fp is None:
        return None
    text = (f"Reward scale ({profile}): our {OURS} ends at a mean validation reward of {fp:.1f}, the paper's at "
            "861.1 (Table 6)")
    if level is not None:
        text += f"; the fixed-weight planner scores {level:.1f} on the same episodes"
    text += (". Our reward is SPEC §9's (the paper's Table 4 terms and defaults) summed over whole episodes on our "
             "validation scenarios")
    if fp < 0:
        text += (": a negative mean means failed episodes among them (a timeout or off-road costs −8,000, a "
                 "collision −10,000), where a success earns +1,000 and at most +300 early")
    return text + "."


__all__ = ["Context", "convergence", "relative", "goals", "against_fixed", "vehicle_findings", "reward_scale"]
