"""``mhhtof bench link``: encode + write per frame and CONFIG -> ACK round trip (benchmarks/link.py)."""

from __future__ import annotations

import json

import typer

from mhhtof.cli import bench_app


@bench_app.command("link")
def bench_link(
    samples: int = typer.Option(20_000, min=10, help="Encodes / encode+writes / send_guidance calls timed."),
    roundtrips: int = typer.Option(1000, min=10, help="CONFIG -> ACK round trips timed."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Serial link latency over a pseudo-terminal against the device simulator (p50 / p99)."""
    from mhhtof.benchmarks.link import LinkBenchConfig, run

    result = run(LinkBenchConfig(encode_samples=samples, roundtrip_samples=roundtrips))
    if as_json:
        typer.echo(json.dumps(result))
        return
    for key, value in result.items():
        if isinstance(value, dict):
            typer.echo(f"{key:22s} p50 {value['p50']:>10}  p99 {value['p99']:>10}  mean {value['mean']:>10}  "
                       f"n {value['n']}")
        else:
            typer.echo(f"{key:22s} {value}")
