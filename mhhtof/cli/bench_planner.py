"""``mhhtof bench planner``: our planner vs frenetix 0.4.0 and commonroad-reactive-planner (benchmarks/planner.py)."""

from __future__ import annotations

import json
from typing import Any, Optional

import typer

from mhhtof.cli import bench_app


def _fmt(value: Optional[float], digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _ms(value: Optional[float]) -> str:
    """Three significant figures (0.954, 12.5, 117)."""
    if value is None:
        return "—"
    return f"{value:.3g}" if value < 100 else f"{value:.0f}"


def _print_table(result: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(width=max(Console().width, 170))
    # "\\[ms]": a bare "[ms]" is rich markup and would vanish from the title.
    table = Table(title="Planner cycle time \\[ms], median and p99 — one core, one thread each",
                  caption="fx = frenetix 0.4.0 (physical limits, costs on all); fxm = frenetix matched (our "
                          "comfort limits, costs on feasible only); full = our full MHHTOF cycle")
    for column in ("grid", "candidates", "ours med", "ours p99", "fx med", "fx p99", "fx/ours",
                   "fxm med", "fxm p99", "fxm/ours", "full med", "full p99", "full/fx", "feasible ours|fx|fxm"):
        table.add_column(column, justify="right", no_wrap=column.startswith("feasible"))
    for w in result["workloads"]:
        table.add_row(
            w["name"], str(w["candidates"]), _ms(w["ours_ms_median"]), _ms(w["ours_ms_p99"]),
            _ms(w["frenetix_ms_median"]), _ms(w["frenetix_ms_p99"]), f"{_fmt(w['frenetix_over_ours'], 1)}x",
            _ms(w.get("frenetix_matched_ms_median")), _ms(w.get("frenetix_matched_ms_p99")),
            f"{_fmt(w.get('frenetix_matched_over_ours'), 1)}x",
            _ms(w["full_cycle_ms_median"]), _ms(w["full_cycle_ms_p99"]),
            f"{_fmt(w['full_cycle_over_frenetix'], 2)}x",
            f"{w['ours_counts'].get('feasible')}|{w['frenetix_counts'].get('feasible')}|"
            f"{w.get('frenetix_matched_feasible')}")
    console.print(table)

    if result["reactive_planner_ms_median"] is not None:
        console.print(f"commonroad-reactive-planner on ZAM_Tjunction-1_119_T-1, "
                      f"{result['reactive_planner_candidates']} candidates {result['reactive_planner_grid']}: "
                      f"{_fmt(result['reactive_planner_ms_median'])} ms median, "
                      f"{_fmt(result['reactive_planner_ms_p99'])} ms p99")
    else:
        console.print(f"commonroad-reactive-planner: {result['reactive_planner_note']}")

    targets = Table(title="Targets")
    for column in ("ratio", "value", "target", "met"):
        targets.add_column(column, justify="right")
    for key, t in result["targets"].items():
        bound = f">= {t['target_min']}" if "target_min" in t else f"<= {t['target_max']}"
        met = "—" if t["met"] is None else ("yes" if t["met"] else "NO")
        targets.add_row(key, _fmt(t["value"], 2), bound, met)
    console.print(targets)

    first = result["first_call"]
    for key, label in (("cold_cache", "first call, empty Numba cache (compiles)"),
                       ("warm_cache_after_cold", "first call, cache just written"),
                       ("warm_cache", "first call, project's Numba cache")):
        if key in first:
            f = first[key]
            console.print(f"{label}: import {f['import_ms']:.0f} ms, construct {f['construct_ms']:.0f} ms, "
                          f"first plan {f['first_plan_ms']:.0f} ms, warm-up of the other paths "
                          f"{f['warmup_rest_ms']:.0f} ms, process {f['process_wall_ms']:.0f} ms")
    w0 = result["workloads"][0]
    for label in ("ours", "full_cycle"):
        alloc = w0.get(f"{label}_allocation")
        if alloc:
            console.print(f"allocation per steady-state cycle ({label}, {w0['name']}): "
                          f"tracemalloc peak {alloc['tracemalloc_peak_bytes_per_cycle']} B, retained "
                          f"{alloc['tracemalloc_retained_bytes_per_cycle']:.1f} B, Numba NRT allocations "
                          f"{alloc['numba_nrt_allocations_per_cycle']}")
    m = result["machine"]
    console.print(f"machine: {m['cpu']}, {m['logical_cores']} logical cores, pinned to core {m.get('pinned_core')}, "
                  f"load {m.get('load_avg_1min_at_start')}; python {m['python']}, numba {m.get('numba')}, "
                  f"frenetix {m.get('frenetix')}")


@bench_app.command("planner")
def bench_planner(
    json_output: bool = typer.Option(False, "--json", help="Print one JSON object instead of tables."),
    quick: bool = typer.Option(False, "--quick", help="Few repeats, no cold compile: a smoke test."),
    repeats: Optional[int] = typer.Option(None, "--repeats", min=1,
                                          help="Timed cycles of ours and frenetix at 800 candidates "
                                               "(larger grids get proportionally fewer)."),
    rounds: Optional[int] = typer.Option(None, "--rounds", min=1,
                                         help="Rounds of all processes; each planner's quietest is reported "
                                              "(default 3, 1 with --quick)."),
    no_reactive: bool = typer.Option(False, "--no-reactive", help="Skip commonroad-reactive-planner."),
    no_cold_compile: bool = typer.Option(False, "--no-cold-compile",
                                         help="Skip the first call with an empty Numba cache."),
    core: Optional[int] = typer.Option(None, "--core", help="Core to pin to (default: the last allowed one)."),
) -> None:
    """Our planner side by side with frenetix 0.4.0 and commonroad-reactive-planner: median, p99, ratios."""
    from mhhtof.benchmarks.planner import BenchPlannerOptions, run_benchmark

    flags = [flag for flag, on in (("--json", json_output), ("--quick", quick), ("--no-reactive", no_reactive),
                                   ("--no-cold-compile", no_cold_compile)) if on]
    flags += [f"--repeats {repeats}"] if repeats is not None else []
    flags += [f"--core {core}"] if core is not None else []
    overrides: dict[str, Any] = {"reactive": not no_reactive, "core": core,
                                 "extra": {"command": " ".join(["mhhtof bench planner", *flags])}}
    if no_cold_compile:
        overrides["cold_compile"] = False
    if rounds is not None:
        overrides["rounds"] = rounds
        flags.append(f"--rounds {rounds}")
        overrides["extra"]["command"] = " ".join(["mhhtof bench planner", *flags])
    if repeats is not None:
        overrides["ours_repeats_800"] = repeats
        overrides["frenetix_repeats_800"] = repeats
    try:
        options = BenchPlannerOptions.quick(**overrides) if quick else BenchPlannerOptions(**overrides)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None

    def progress(message: str) -> None:
        if not json_output:
            typer.echo(f"... {message}", err=True)

    result = run_benchmark(options, progress)
    if json_output:
        typer.echo(json.dumps(result))
    else:
        _print_table(result)
