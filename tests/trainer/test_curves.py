"""SPEC §11 learning-curve metrics on synthetic series whose answers are known by hand, their aggregation over
seeds, and ``mhhtof curves`` on run folders written like a training run writes them."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from mhhtof.trainer.curves import (aggregate, count_fluctuations, curve_metrics, group_runs, load_run,
                                   metrics_table, smooth)
from mhhtof.trainer.run_folder import RunPaths, write_json, write_series


def test_smooth_is_a_trailing_mean_of_five():
    np.testing.assert_allclose(smooth([5, 10, 15, 20, 25, 30, 35]), [5, 7.5, 10, 12.5, 15, 20, 25])
    np.testing.assert_allclose(smooth([1, 2, 3], window=1), [1, 2, 3])


def test_step_series_converges_where_the_smoothed_series_reaches_the_plateau():
    # 10 evaluations at 0, then 20 at 100, every 1000 steps. Smoothed: 0 (x10), 20, 40, 60, 80, then 100.
    steps = np.arange(30) * 1000.0
    values = np.r_[np.zeros(10), np.full(20, 100.0)]
    m = curve_metrics(steps, values)
    # band = 2 % of 100 + 5 = 7: 80 (step 13000) is out, 100 from step 14000 on
    assert m.cs == 14000.0
    assert (m.fp, m.cp, m.pr, m.mr, m.nf) == (100.0, 100.0, 100.0, 100.0, 0)


def test_convergence_band_and_tail_values():
    # window 1 (no smoothing) to read the rules directly: final 200 -> band 2 % * 200 + 5 = 9
    steps = np.arange(8) * 10.0
    values = np.array([0.0, 150.0, 190.0, 209.0, 195.0, 191.0, 205.0, 200.0])
    m = curve_metrics(steps, values, window=1, min_tail=3)
    # 190 is 10 away (out), 209 .. 200 within 9 -> CS at step 30
    assert m.cs == 30.0
    assert m.cp == pytest.approx(np.mean([209.0, 195.0, 191.0, 205.0, 200.0]))
    assert m.mr == 191.0 and m.pr == 209.0 and m.fp == 200.0


def test_a_tail_shorter_than_the_window_is_no_convergence():
    steps = np.arange(10.0)
    values = np.r_[np.zeros(6), [500.0, 1000.0, 1000.0, 1000.0]]  # the plateau is 3 evaluations long
    m = curve_metrics(steps, values, window=1, min_tail=5)
    assert m.cs is None and m.cp is None and m.mr is None
    assert m.fp == 1000.0 and m.pr == 1000.0
    assert curve_metrics(steps, values, window=1, min_tail=3).cs == 7.0


def test_fluctuations_count_drops_and_rearm_on_recovery():
    # PR - R0 = 100 -> threshold 10. Drops to 50 twice, each after a recovery: NF = 2. A drop to 95 is noise.
    values = [0.0, 100.0, 50.0, 100.0, 95.0, 50.0, 60.0, 100.0]
    assert curve_metrics(np.arange(8.0), values, window=1).nf == 2
    # no re-arm without recovery: 100, 50, 60, 40 is one drop
    assert count_fluctuations([0.0, 100.0, 50.0, 60.0, 40.0], threshold=10.0) == 1
    # a series that never rises above its start has none
    assert curve_metrics(np.arange(4.0), [10.0, 5.0, 0.0, -5.0], window=1).nf == 0


def test_nan_evaluations_are_dropped_and_unsorted_steps_sorted():
    m = curve_metrics([2.0, 0.0, 1.0, 3.0], [30.0, 10.0, np.nan, 40.0], window=1, min_tail=1)
    assert m.fp == 40.0 and m.pr == 40.0
    with pytest.raises(ValueError, match="no finite"):
        curve_metrics([0.0], [np.nan])


def test_aggregate_over_seeds():
    a = aggregate([500000.0, 520000.0, 540000.0])
    assert a.mean == 520000.0 and a.std == pytest.approx(20000.0)  # sample std
    assert a.text(integer=True) == "520,000 ± 20,000"
    partial = aggregate([500000.0, None, 540000.0])
    assert (partial.n, partial.of) == (2, 3) and partial.text(integer=True).endswith("(2/3)")
    assert aggregate([None, None]).text() == "—"


def _fake_run(root, name: str, variant: str, seed: int, rewards, lengths):
    paths = RunPaths(root / name)
    write_json(paths.config, {"variant": {"name": variant}, "profile": "pedestrian", "seed": seed})
    write_series(paths, [{"step": 1000 * k, "mean_reward": r, "std_reward": 0.0, "mean_length": n,
                          "goal_rate": 0.0, "collision_rate": 0.0, "mean_cost_default": None, "episodes": 1,
                          "wall_s": 0.1} for k, (r, n) in enumerate(zip(rewards, lengths))])
    return paths.root


def test_mean_band_stops_where_the_shortest_seed_stops():
    from pathlib import Path

    from mhhtof.trainer.curve_plot import mean_band
    from mhhtof.trainer.curves import RunCurves

    def run(steps, reward):
        steps = np.asarray(steps, float)
        return RunCurves(Path("r"), "v", "vehicle", 0, steps, np.asarray(reward, float), np.zeros(steps.size))

    # seed a ends at 3000, seed b has one more evaluation at 3500 far above: the mean must not jump to b alone
    a = run([0, 1000, 2000, 3000], [0, 0, 0, 0])
    b = run([0, 1000, 2000, 3000, 3500], [10, 10, 10, 10, 1000])
    empty = run([0, 1000], [np.nan, np.nan])  # a run without this series is left out, not a reason to stop
    x, mean, std, count = mean_band([a, b, empty], "reward", window=1)
    np.testing.assert_array_equal(x, [0, 1000, 2000, 3000])
    np.testing.assert_allclose(mean, 5.0)
    np.testing.assert_allclose(std, np.std([0, 10], ddof=1))
    np.testing.assert_array_equal(count, 2)
    x1, mean1, std1, _ = mean_band([b], "reward", window=1)  # one seed: its whole range, no band
    np.testing.assert_array_equal(x1, [0, 1000, 2000, 3000, 3500])
    np.testing.assert_array_equal(std1, 0.0)


def test_curves_tables_and_plot(tmp_path):
    from mhhtof.cli import _register, app

    _register()
    plateau = np.r_[np.zeros(10), np.full(20, 100.0)]
    dirs = [_fake_run(tmp_path, f"s{seed}", "lstm-resb", seed, plateau + seed, np.full(30, 147.0))
            for seed in range(3)]
    dirs.append(_fake_run(tmp_path, "mlp", "ppo-mlp", 0, np.linspace(-100, 50, 30), np.linspace(200, 150, 30)))
    groups = group_runs([load_run(d) for d in dirs])
    assert list(groups) == ["lstm-resb (pedestrian)", "ppo-mlp (pedestrian)"]
    table = metrics_table(groups, "reward")
    assert "| Algorithm | seeds | CS | FP | CP | PR | MR | NF |" in table
    assert "| lstm-resb (pedestrian) | 3 | 14,000 ± 0 | 101.000 ± 1.000 |" in table
    assert "| PEL | MEL |" in metrics_table(groups, "length")

    out = tmp_path / "curves.png"
    done = CliRunner().invoke(app, ["curves", *map(str, dirs), "--out", str(out)])
    assert done.exit_code == 0, done.output
    assert "Table 6" in done.output and "Table 7" in done.output
    assert out.is_file() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    missing = CliRunner().invoke(app, ["curves", str(tmp_path / "nothing")])
    assert missing.exit_code == 2
