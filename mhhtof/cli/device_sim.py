"""``mhhtof device-sim``: the simulated belt on a pseudo-terminal, until Ctrl-C (firmware_io/device_sim.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from mhhtof.cli import app


@app.command("device-sim")
def device_sim(
    tactors: int = typer.Option(8, min=1, max=32, help="Tactors on the belt."),
    drop: float = typer.Option(0.0, min=0.0, max=1.0, help="Probability that a received byte is lost."),
    corrupt: float = typer.Option(0.0, min=0.0, max=1.0, help="Probability that a received byte is changed."),
    delay_ms: float = typer.Option(0.0, min=0.0, max=60_000.0, help="Delay of received bytes [ms]."),
    seed: int = typer.Option(0, help="Fault injector seed."),
    watchdog_ms: int = typer.Option(1000, min=1, max=65535, help="Upper bound on GUIDANCE validity [ms]."),
    quiet: bool = typer.Option(False, "--quiet", help="Print only the port, not every cue."),
    log: Optional[Path] = typer.Option(None, help="Also append every cue as a JSON line to this file."),
) -> None:
    """Run the device simulator; prints the port to connect to (a stable symlink), then one line per cue."""
    import time

    from mhhtof.firmware_io.device_model import BeltConfig
    from mhhtof.firmware_io.device_sim import DeviceSim, DeviceSimConfig, FaultConfig

    try:
        faults = FaultConfig(drop_prob=drop, corrupt_prob=corrupt, delay_ms=delay_ms, seed=seed)
        config = DeviceSimConfig(belt=BeltConfig(tactor_count=tactors, watchdog_ms=watchdog_ms))
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    import json
    import signal

    def _terminate(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _terminate)  # `kill` stops it as cleanly as Ctrl-C
    # and Ctrl-C stops it even when the process was started with SIGINT ignored (a disposition children
    # inherit: pytest-xdist's workers and a shell's background jobs have it, and the simulator then ran on
    # after Ctrl-C until it was killed)
    signal.signal(signal.SIGINT, _terminate)
    sim = DeviceSim(config, faults)
    try:
        sim.start()
        typer.echo(sim.port)
        typer.echo(f"device simulator: {tactors} tactors, drop {drop}, corrupt {corrupt}, delay {delay_ms} ms; "
                   "Ctrl-C to stop", err=True)
        t0 = time.perf_counter_ns()
        last_t = -1
        log_file = log.open("a", encoding="utf-8") if log is not None else None
        try:
            while True:
                time.sleep(0.2)
                fresh = [e for e in list(sim.cue_log) if e.t_ns > last_t]
                if fresh:
                    last_t = fresh[-1].t_ns
                for e in fresh:
                    if log_file is not None:
                        log_file.write(json.dumps({**e._asdict(), "t_s": (e.t_ns - t0) / 1e9}) + "\n")
                    if not quiet:
                        detail = (f"tactor={e.tactor_index} intensity={e.intensity} speed={e.speed_cue} "
                                  f"hazard={e.hazard} earcon={e.earcon_id} counter={e.command_counter}"
                                  if e.kind == "guidance" else
                                  f"earcon={e.earcon_id}" if e.kind == "earcon" else e.reason)
                        typer.echo(f"{(e.t_ns - t0) / 1e9:10.4f} s  {e.kind:10s} {detail}")
                if log_file is not None:
                    log_file.flush()
        finally:
            if log_file is not None:
                log_file.close()
    except KeyboardInterrupt:
        pass
    finally:
        sim.stop()
        typer.echo(str(sim.stats()), err=True)
