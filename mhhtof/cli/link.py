"""``mhhtof link ...``: the serial guidance link (firmware_io/). ``mhhtof link selftest [--json]``."""

from __future__ import annotations

import json

import typer

from mhhtof.cli import app

link_app = typer.Typer(help="Serial guidance link to the belt: end-to-end selftest, slip-through rate.",
                       no_args_is_help=True)
app.add_typer(link_app, name="link")


@link_app.command("selftest")
def selftest(
    frames: int = typer.Option(10_000, min=1, help="GUIDANCE frames per phase (clean, corrupted)."),
    corrupt: float = typer.Option(0.01, min=0.0, max=1.0, help="Fraction of received bytes corrupted."),
    roundtrips: int = typer.Option(1000, min=1, help="CONFIG -> ACK round trips timed."),
    validity_ms: int = typer.Option(200, min=1, max=10_000, help="GUIDANCE validity [ms]."),
    seed: int = typer.Option(1, help="Fault injector seed."),
    motors_off_slack_ms: float = typer.Option(21.0, min=0.0, max=1000.0,
                                              help="Scheduling allowance beyond the validity [ms]."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Clean run, corrupted run, disconnect + reconnect, host-silent watchdog, against the device simulator.

    Exits 1 when an invariant breaks (frame lost on the clean link, corruption accepted beyond CRC-16
    odds, reconnect >= 1 s, motors still on after one validity period).
    """
    from mhhtof.firmware_io.selftest import SelftestConfig, run_selftest

    result = run_selftest(SelftestConfig(frames=frames, corrupt_prob=corrupt, roundtrips=roundtrips,
                                         validity_ms=validity_ms, seed=seed,
                                         motors_off_slack_ms=motors_off_slack_ms))
    failures = result.failures
    if as_json:
        typer.echo(json.dumps({**result.to_dict(), "passed": not failures, "failures": failures}))
    else:
        for key, value in result.to_dict().items():
            typer.echo(f"{key:34s} {value}")
        typer.echo("PASSED" if not failures else "FAILED: " + "; ".join(failures))
    if failures:
        raise typer.Exit(1)


@link_app.command("slip-rate")
def slip_rate(
    frames: int = typer.Option(1_000_000, min=1, help="Corrupted frames fed to the decoder."),
    kind: str = typer.Option("crc", help="'crc': damage only the CRC can catch; 'wire': line noise."),
    seed: int = typer.Option(0, help="Random seed."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Measure how often a corrupted frame slips through the decoder (CRC-16 odds: 1/65536)."""
    from mhhtof.firmware_io.slip_rate import CRC16_ODDS, measure

    try:
        r = measure(frames, kind, seed)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    out = {**r._asdict(), "crc16_odds": CRC16_ODDS, "ratio_to_crc16_odds": r.rate_at_crc / CRC16_ODDS}
    if as_json:
        typer.echo(json.dumps(out))
    else:
        for key, value in out.items():
            typer.echo(f"{key:22s} {value}")
