"""The main job behind ``mhhtof run`` (cli/run.py): recording, policy, device, link, loop, report.

:func:`run_job` is the whole job as a function (the tests call it; the command adds the option parsing):

1. the recording: ``--recording FILE``, ``--scenario XML`` (recorded first; needs the train extra), or the
   bundled ``runtime/data/demo_recording.npz``;
2. the policy: ``--model FILE``, else the bundled model of the recording's profile (``runtime.bundled_models``:
   ``runtime/data/models/<profile>.onnx`` with its manifest) when the build has one, else the fixed weights (and
   the summary says so, with the command that makes a model); ``--fixed`` forces the fixed weights;
3. the device: a real port (``--port``), or the device simulator on a pseudo-terminal; the link sends CONFIG
   (tactor count, watchdog) and waits for the ACK;
4. the loop (runtime/loop) on a :class:`~mhhtof.runtime.loop.replay.ReplaySource`, with a live status line;
5. the report: the cues the simulator logged checked against the cues the loop sent (same command counter,
   same tactor, intensity, speed cue, hazard and earcon), ``telemetry.jsonl``, ``summary.json``, ``cues.csv``
   and the plots (``run_plots.py``; skipped with one line where matplotlib is missing).
"""

from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from mhhtof.runtime.loop.telemetry import COL

#: Columns of ``cues.csv`` (and of :class:`CueTrack`), telemetry columns of every cycle.
CUE_COLUMNS = ("cycle", "t_s", "x", "y", "theta", "tactor", "intensity", "speed_cue", "hazard", "earcon",
               "validity_ms", "command_counter", "answer", "faults", "status", "cycle_ms", "plan_ms")
_CUE_COLS = [COL[name] for name in CUE_COLUMNS]


class RunError(Exception):
    """A problem with the job's inputs (one line for the user)."""


@dataclass(frozen=True)
class RunOptions:
    """The options of ``mhhtof run`` (cli/run.py documents each)."""

    port: str | None = None
    recording: Path | None = None
    scenario: Path | None = None
    profile: str = "pedestrian"
    """Ego profile a ``scenario`` is recorded for (a recording carries its own)."""
    model: Path | None = None
    fixed: bool = False
    rate_hz: float = 10.0
    budget_ms: float = 20.0
    duration_s: float | None = None
    out: Path = Path("mhhtof-run")
    live: bool = True
    link_connect_timeout_s: float = 3.0
    """How long to wait for the device's first HEARTBEAT before the loop starts anyway [s]."""
    plots: bool = True


class CueTrack:
    """A telemetry sink keeping :data:`CUE_COLUMNS` of every cycle (for cues.csv, the plots and the check)."""

    def __init__(self) -> None:
        self.rows: list[list[float]] = []

    def __call__(self, row: np.ndarray) -> None:
        self.rows.append([float(row[c]) for c in _CUE_COLS])

    def array(self) -> np.ndarray:
        return np.array(self.rows, dtype=np.float64).reshape(-1, len(CUE_COLUMNS))


def load_recording(options: RunOptions):
    """The recording the job replays (RunError with one line when it cannot be had)."""
    from mhhtof.runtime.recording import Recording, demo_recording

    if options.scenario is not None:
        from mhhtof.cli.extras import missing_modules
        missing = missing_modules((("commonroad", "commonroad-io"),))
        if missing:
            raise RunError(f"--scenario needs the train extra to read CommonRoad ({', '.join(missing)} missing): "
                           "pip install 'mhhtof[train]', or pass a recording made with `mhhtof record`")
        from mhhtof.trainer.recording_writer import recording_from_world
        from mhhtof.trainer.scenario_adapter import ScenarioError, load_scenario
        try:
            return recording_from_world(load_scenario(options.scenario, options.profile))
        except (ScenarioError, ValueError) as error:
            raise RunError(str(error)) from None
    if options.recording is not None:
        try:
            return Recording.load(options.recording)
        except FileNotFoundError:
            raise RunError(f"recording not found: {options.recording}") from None
        except ValueError as error:
            raise RunError(str(error)) from None
    return demo_recording()


def load_policy(options: RunOptions, config) -> tuple[object | None, str]:
    """(policy or None, a note for the summary). ``--model``, else the build's bundled model of the profile
    (``runtime.bundled_models``: with its manifest, checked), else the fixed weights. The model's metadata must
    match the run (profile, weight bounds and defaults of ``config``): ``OnnxPolicy`` refuses it otherwise."""
    if options.fixed:
        return None, "fixed weights (--fixed)"
    from mhhtof.runtime.bundled_models import BundledModelMissing, bundled_model_path
    from mhhtof.runtime.onnx_policy import OnnxPolicy, PolicyConfig

    profile = config.profile.name
    required = False
    path = options.model
    if path is None:
        try:
            path = bundled_model_path(profile)
        except BundledModelMissing as missing:
            return None, f"fixed weights: {missing}"
        required = True
    try:
        policy = OnnxPolicy(path, profile=profile, lambda_min=config.lambda_min, lambda_max=config.lambda_max,
                            lambda_default=config.lambda_default, config=PolicyConfig(require_manifest=required))
    except ValueError as error:
        raise RunError(str(error)) from None
    return policy, f"ONNX policy {path}"


class StatusLine:
    """The live status line (rich), refreshed from the loop's idle time at most every ``interval_s``."""

    def __init__(self, interval_s: float = 0.25) -> None:
        from rich.console import Console
        from rich.live import Live

        self.console = Console()
        self.enabled = self.console.is_terminal
        self.live = Live(console=self.console, auto_refresh=False, transient=False) if self.enabled else None
        self.interval_ns = int(interval_s * 1e9)
        self._next = 0

    def __enter__(self) -> "StatusLine":
        if self.live is not None:
            self.live.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.live is not None:
            self.live.stop()

    def __call__(self, loop) -> None:
        if self.live is None:
            return
        now = time.perf_counter_ns()
        if now < self._next:
            return
        self._next = now + self.interval_ns
        row = loop.ring.last()
        if row is None:
            return
        self.live.update(_status_text(loop, row), refresh=True)


_SPEED_NAMES = ("GO", "KEEP", "SLOW", "STOP")


def _cue_text(tactor: float, intensity: float, speed: float, hazard: float) -> str:
    arrows = "↑↖←↙↓↘→↗"
    t = int(tactor) if math.isfinite(tactor) else 255
    where = "·" if t == 255 else (arrows[t] if t < 8 else str(t))
    name = _SPEED_NAMES[int(speed)] if math.isfinite(speed) and 0 <= int(speed) < 4 else "?"
    level = int(intensity) if math.isfinite(intensity) else 0
    return f"{where}{level} {name:4s} h{int(hazard) if math.isfinite(hazard) else 0}"


def _status_text(loop, row: np.ndarray):
    """One line (under 80 columns): cycle, time, cycle and plan ms, the cue (tactor arrow + intensity, speed
    cue, hazard), deadline misses and fallbacks."""
    from rich.text import Text

    c = loop.counters
    plan = row[COL["plan_ms"]]
    return Text(f"#{int(row[COL['cycle']]):<5d} t {row[COL['t_s']]:5.1f} s  {row[COL['cycle_ms']]:5.2f} ms "
                f"(plan {plan if math.isfinite(plan) else 0.0:5.2f})  "
                f"{_cue_text(row[COL['tactor']], row[COL['intensity']], row[COL['speed_cue']], row[COL['hazard']])}"
                f"  miss {c.deadline_misses} fb {c.fallbacks}")


def check_cues(sent: np.ndarray, received: list) -> dict:
    """The device's cue log against the commands the loop sent: every received command must be one that was
    sent (same counter), with the same tactor, intensity, speed cue, hazard and earcon."""
    by_counter = {int(r[CUE_COLUMNS.index("command_counter")]): r for r in sent}
    matched = mismatched = unknown = 0
    first_bad = None
    idx = [CUE_COLUMNS.index(n) for n in ("tactor", "intensity", "speed_cue", "hazard", "earcon")]
    for event in received:
        row = by_counter.get(int(event.command_counter))
        if row is None:
            unknown += 1
            continue
        want = tuple(int(row[i]) for i in idx)
        got = (event.tactor_index, event.intensity, event.speed_cue, event.hazard, event.earcon_id)
        if want == got:
            matched += 1
        else:
            mismatched += 1
            if first_bad is None:
                first_bad = {"command_counter": int(event.command_counter), "sent": want, "received": got}
    return {"cues_received": len(received), "cues_matched": matched, "cues_mismatched": mismatched + unknown,
            "first_mismatch": first_bad}


def run_job(options: RunOptions, echo: Callable[[str], None] | None = print) -> dict:
    """The whole job (module docstring); returns the summary dict."""
    from mhhtof.firmware_io.device_sim import DeviceSim, DeviceSimConfig
    from mhhtof.firmware_io.link import Link, LinkConfig, LinkState
    from mhhtof.firmware_io.messages_generated import Config
    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.runtime.loop import LoopConfig, ReplaySource, RuntimeLoop
    from mhhtof.runtime.loop.telemetry import JsonlSink

    t_start = time.perf_counter_ns()
    say = echo or (lambda _line: None)
    try:
        loop_config = LoopConfig(rate_hz=options.rate_hz, budget_ms=options.budget_ms,
                                 min_budget_ms=min(0.5, options.budget_ms), duration_s=options.duration_s)
    except ValueError as error:
        raise RunError(str(error)) from None
    rec = load_recording(options)
    config = PlannerConfig.for_profile(rec.profile)
    policy, policy_note = load_policy(options, config)
    out = Path(options.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise RunError(f"cannot create the output folder {out}: {error}") from None
    source = ReplaySource(rec, config)
    track = CueTrack()
    jsonl = JsonlSink(out / "telemetry.jsonl")
    sim = None
    link = None
    interrupted = False
    summary: dict = {}
    try:
        if options.port is None:
            sim = DeviceSim(DeviceSimConfig()).start()
            port = sim.port
        else:
            port = options.port
        try:
            link = Link(LinkConfig(port)).start()
        except ValueError as error:
            raise RunError(str(error)) from None
        connected = link.wait_for_state(LinkState.CONNECTED, options.link_connect_timeout_s)
        guidance = None
        config_ok = False
        if connected:
            from mhhtof.runtime.guidance import GuidanceConfig
            guidance = GuidanceConfig.for_profile(rec.profile)
            result = link.send_config(Config(1, guidance.tactor_count, (0, 90, 170, 255), 1000), timeout_s=1.0)
            config_ok = bool(result.ok)
        else:
            import sys
            print(f"warning: no device heartbeat on {port} within {options.link_connect_timeout_s:g} s; running "
                  "anyway (the link keeps reconnecting)", file=sys.stderr)
        status = StatusLine() if options.live else None
        loop = RuntimeLoop(config, link=link, policy=policy, config=loop_config, guidance=guidance,
                           sinks=(jsonl, track), on_idle=status)
        loop.start_ns = t_start
        say(f"mhhtof run: {rec.name} ({rec.profile}), {policy_note}, {options.rate_hz:g} Hz, budget "
            f"{options.budget_ms:g} ms, device {'simulator ' + port if sim is not None else port}")
        try:
            if status is not None:
                with status:
                    summary = loop.run(source)
            else:
                summary = loop.run(source)
        except KeyboardInterrupt:
            interrupted = True
            loop.ring.drain(loop.sinks)
            summary = loop.summary(source)
        summary["start_to_first_cue_s"] = (None if loop.first_cue_ns is None
                                           else round((loop.first_cue_ns - t_start) * 1e-9, 4))
        from mhhtof.runtime import kernel_backend
        summary["kernels"] = kernel_backend.active()
        summary["kernels_source"] = kernel_backend.reason()
        # what the device got: let the link hand over what it holds, then the simulator decode it
        link.flush(1.0)
        cues = track.array()
        if sim is not None:
            received = _settled_cue_log(sim, int(summary["cues_sent"]))
            summary.update(check_cues(cues, received))
            summary["device"] = {"watchdog_expiries": sim.stats().watchdog_expiries,
                                 "earcons_played": sim.stats().earcons_played}
        else:
            summary.update({"cues_received": None, "cues_matched": None, "cues_mismatched": None})
        lc = link.counters
        summary["link"] = {"config_acked": config_ok, "connected_at_start": connected,
                           "guidance_dropped": lc.guidance_dropped, "guidance_expired": lc.guidance_expired,
                           "tx_discarded": lc.tx_discarded, "reconnects": lc.reconnects, "losses": lc.losses}
    finally:
        if link is not None:
            link.close()
        if sim is not None:
            sim.stop()
        jsonl.close()
    import sys
    summary.update({"policy_note": policy_note, "recording": rec.name, "interrupted": interrupted,
                    "port": options.port or "simulator", "out": str(out), "torch_loaded": "torch" in sys.modules})
    cues = track.array()
    _write_cues(out / "cues.csv", cues)
    plot_note = None
    if options.plots:
        from mhhtof.cli.run_plots import write_plots
        plot_note = write_plots(out, source, cues, rec)
    summary["plots"] = plot_note or "trajectory.png, cues.png"
    with open(out / "summary.json", "w", encoding="utf-8") as fh:
        json.dump(summary, fh, indent=2)
    if echo is not None:
        _print_summary(summary, echo)
        if plot_note:
            echo(plot_note)
    return summary


def _settled_cue_log(sim, expected: int, timeout_s: float = 1.0) -> list:
    """The simulator's guidance log once it holds ``expected`` commands, or after ``timeout_s``."""
    deadline = time.perf_counter() + timeout_s
    while True:
        log = [e for e in list(sim.cue_log) if e.kind == "guidance"]
        if len(log) >= expected or time.perf_counter() > deadline:
            return log
        time.sleep(0.02)


def _write_cues(path: Path, cues: np.ndarray) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(CUE_COLUMNS)
        for row in cues:
            writer.writerow(["" if not math.isfinite(v) else (int(v) if float(v).is_integer() else round(v, 5))
                             for v in row])


def _fmt(value) -> str:
    return "-" if value is None else f"{value:.3f}"


def _print_summary(summary: dict, echo: Callable[[str], None]) -> None:
    echo(f"cycles {summary['cycles']}  deadline misses {summary['deadline_misses']}  cues sent "
         f"{summary['cues_sent']}  received {summary.get('cues_received')}  mismatched "
         f"{summary.get('cues_mismatched')}  fallbacks {summary['fallbacks']}  goal reached "
         f"{summary.get('goal_reached')} ({summary.get('end_reason')}, t = {summary.get('scenario_time_s')} s)")
    echo(f"faults: bad states {summary['bad_states']}, policy errors {summary['policy_errors']}, no feasible "
         f"{summary['no_feasible']}, plan errors {summary['plan_errors']}, emergencies {summary['emergencies']}, "
         f"link down {summary['link_down_cycles']} cycles; start to first cue {summary.get('start_to_first_cue_s')} s")
    echo(f"{'stage':12s} {'p50 ms':>8s} {'p99 ms':>8s} {'max ms':>8s}")
    for name, s in summary["stages_ms"].items():
        echo(f"{name:12s} {_fmt(s['p50']):>8s} {_fmt(s['p99']):>8s} {_fmt(s['max']):>8s}")
    echo(f"{'cycle':12s} {_fmt(summary['cycle_ms_p50']):>8s} {_fmt(summary['cycle_ms_p99']):>8s} "
         f"{_fmt(summary['cycle_ms_max']):>8s}")
    echo(f"{summary['policy_note']}; kernels: {summary.get('kernels_source')}; output in {summary['out']}/")


__all__ = ["run_job", "RunOptions", "RunError", "CueTrack", "check_cues", "load_recording", "load_policy",
           "CUE_COLUMNS"]
