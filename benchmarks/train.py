"""Training throughput: environment steps per second of ``mhhtof train`` including the PPO updates.

Workloads: the LSTM-ResB variant with the Table 5 settings (2352 steps per update, 5 epochs of one full batch)
on ZAM_Tjunction-1_119_T-1 (vehicle; the real scenario beside the repository, or ``MHHTOF_SCENARIOS``) and a
bundled assistive scenario (pedestrian), with 1 environment (in this process, DummyVecEnv) and 2 (as ``mhhtof
train`` runs them by default: environment 0 in this process and environment 1 in a polling worker,
trainer/vec_env.py LocalFirstVecEnv; ``vec_env="subproc"`` runs SB3's SubprocVecEnv, one worker each, to
compare); VecNormalize as in training. Each workload first
learns one rollout (environment start-up in the workers, Numba cache loads, the first update), then ``steps``
more steps are timed: wall time of ``learn`` from the first to the last step, so the episode resets and the
updates are in it. ``update_share`` is the part of that time spent in the updates (between a rollout's end and
the next rollout's start). ``learner_cpu_s`` is the CPU time of this process over the timed part (with 1
environment, and with local-first, that includes environment 0; with subproc it is the learner alone: the
policy steps, VecNormalize, the pipes to the workers, the rollout buffer, the updates), and
``steps_per_learner_cpu_s`` the throughput this process alone would allow on an idle core — a figure that a
loaded machine distorts less than wall time. No
evaluation and no checkpoints are run (they are periodic extras of a run).

``rollout``: "lean" is what ``mhhtof train`` runs (``LeanRecurrentPPO``, trainer/rollout.py: the rollout's
policy step fused into one Numba call, the update's LSTM once per batch); "stock" is sb3-contrib's own
RecurrentPPO on the same environments, to compare the learner alone in one sitting.

Target (issue 9): >= 800 steps/s with 2 environments on the vehicle T-junction (1M steps in under 25 minutes):
not met on the shared 2-core development machine. With local-first (trainer/vec_env.py) the same workload runs
1.17-1.52x as fast as with subproc, alternately in one sitting (495 / 467 / 499 against 372 / 350 / 384 steps/s
at a load of 1.1-1.7; README, Training throughput). Measured before that at a load of 6-8 (other engineers' training
runs), alternating with the branch point before this work (sb3-contrib's loop, the environment before its
speed-ups), ``--profile vehicle --n-envs 2 --steps 2352``, 3 rounds each: 77 / 209 / 153 steps/s against
48 / 60 / 50; the learner's own CPU 0.79-0.92 ms per environment step (1,090-1,260 steps per learner CPU-s)
against 2.89-3.14 ms (320-350); update share 1-3 % against 5-6 %. The full table (``--json``, 4,704 steps):
vehicle 1 environment 280 against 115 steps/s (3.3 against 5.9 CPU-ms per step, environment included),
2 environments 148 against 105. With 2 environments the learner now uses about a third of an environment step's
CPU (``mhhtof bench env``: 2.3-3.6 ms per vehicle step under that load, the planner 56-59 % of it): the
workers' environment steps, which run in lockstep with the learner, bound the throughput.
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

from mhhtof.benchmarks.scenario_paths import shared_scenarios_dir

TARGET_STEPS_PER_S = 800.0
TJUNCTION = "ZAM_Tjunction-1_119_T-1.xml"
ASSISTIVE = "ZAM_PedCrosswalk-1_1_T-1.xml"
VARIANT = "lstm-resb"


def _scenarios() -> list[tuple[str, Path | None, str]]:
    """(profile, path or None, note)."""
    from mhhtof.trainer.bundled import bundled_scenarios

    shared = shared_scenarios_dir()
    tj = shared / TJUNCTION if shared is not None and (shared / TJUNCTION).is_file() else None
    bundled = {p.name: p for p in bundled_scenarios()}
    ped = bundled.get(ASSISTIVE) or (sorted(bundled.values())[0] if bundled else None)
    return [("vehicle", tj, "" if tj else "real scenarios not found (set MHHTOF_SCENARIOS)"),
            ("pedestrian", ped, "" if ped else "no bundled scenario")]


#: ``rollout`` choices: the fused rollout step that ``mhhtof train`` uses, or sb3-contrib's own loop.
ROLLOUTS = ("lean", "stock")


def bench_workload(path: Path, profile: str, n_envs: int, steps: int, variant: str = VARIANT,
                   ppo: Any = None, rollout: str = "lean", vec_env: str | None = None) -> dict[str, Any]:
    """Steps/s of learning ``steps`` steps on ``path`` with ``n_envs`` environments (module docstring);
    ``rollout``: "lean" (LeanRecurrentPPO, as ``mhhtof train``) or "stock" (sb3-contrib's RecurrentPPO);
    ``vec_env``: how more than one environment runs (TrainConfig.vec_env; None: ``mhhtof train``'s default)."""
    if rollout not in ROLLOUTS:
        raise ValueError(f"rollout must be one of {ROLLOUTS}, got {rollout!r}")
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from mhhtof.trainer.env_config import EnvConfig
    from mhhtof.trainer.rollout import configure_learner_torch
    from mhhtof.trainer.train import make_vec_env
    from mhhtof.trainer.train_config import PPOConfig, TrainConfig
    from mhhtof.trainer.training_data import ScenarioSets
    from mhhtof.trainer.variants import build_model, get_variant

    class UpdateClock(BaseCallback):
        """Seconds between a rollout's end and the next rollout's start (the PPO update)."""

        def __init__(self) -> None:
            super().__init__()
            self.update_s = 0.0
            self._end: float | None = None

        def _on_rollout_end(self) -> None:
            self._end = time.perf_counter()

        def _on_rollout_start(self) -> None:
            if self._end is not None:
                self.update_s += time.perf_counter() - self._end
                self._end = None

        def _on_training_end(self) -> None:
            self._on_rollout_start()

        def _on_step(self) -> bool:
            return True

    ppo = ppo or PPOConfig()
    kind = "dummy" if n_envs == 1 else (vec_env or TrainConfig.vec_env)
    config = TrainConfig(variant=variant, profile=profile, n_envs=n_envs, vec_env=kind, shard_train_scenarios=False)
    configure_learner_torch(config.torch_threads)  # as mhhtof train
    sets = ScenarioSets((path,), (path,), "bench")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        venv, _ = make_vec_env(config, EnvConfig.for_profile(profile), sets, seed=0)
    vec_env = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_reward=config.reward_clip, gamma=ppo.gamma)
    try:
        spec = get_variant(variant)
        algorithm = None
        if rollout == "stock" and spec.recurrent:
            from sb3_contrib import RecurrentPPO
            algorithm = RecurrentPPO
        model = build_model(spec, vec_env, ppo, seed=0, n_envs=n_envs, algorithm=algorithm)
        with tempfile.TemporaryDirectory() as tmp:
            from stable_baselines3.common.logger import configure
            model.set_logger(configure(tmp, []))
            rollout = model.n_steps * n_envs
            model.learn(total_timesteps=rollout)  # warm-up: workers, caches, first update
            clock = UpdateClock()
            start_steps = model.num_timesteps
            cpu0, t0 = time.process_time(), time.perf_counter()
            model.learn(total_timesteps=steps, reset_num_timesteps=False, callback=clock)
            seconds = time.perf_counter() - t0
            learner_cpu_s = time.process_time() - cpu0
            done = model.num_timesteps - start_steps
    finally:
        vec_env.close()
    return {"vec_env": kind, "steps": int(done), "seconds": seconds,
            "steps_per_s": done / seconds if seconds > 0 else None, "update_share": clock.update_s / seconds if seconds > 0 else None, "rollout_steps": int(rollout),
            "updates": int(done // rollout), "learner_cpu_s": learner_cpu_s,
            "steps_per_learner_cpu_s": done / learner_cpu_s if learner_cpu_s > 0 else None}


def run(steps: int = 4704, n_envs_list: tuple[int, ...] = (1, 2),
        profiles: tuple[str, ...] = ("vehicle", "pedestrian"), ppo: Any = None,
        rollout: str = "lean", vec_env: str | None = None) -> dict[str, Any]:
    """Every (profile, n_envs) workload; see the module docstring. ``steps`` = 2 updates by default; ``ppo``:
    PPOConfig() (Table 5) by default; ``rollout``, ``vec_env``: see ``bench_workload``."""
    if rollout not in ROLLOUTS:
        raise ValueError(f"rollout must be one of {ROLLOUTS}, got {rollout!r}")
    rows = []
    for profile, path, note in _scenarios():
        if profile not in profiles:
            continue
        for n_envs in n_envs_list:
            row: dict[str, Any] = {"profile": profile, "n_envs": n_envs, "variant": VARIANT, "rollout": rollout,
                                   "scenario": path.stem if path else None}
            if path is None:
                row.update(skipped=True, note=note, steps_per_s=None)
            else:
                row.update(skipped=False, note=note,
                           **bench_workload(path, profile, n_envs, steps, ppo=ppo, rollout=rollout,
                                            vec_env=vec_env))
            rows.append(row)
    target = next((r for r in rows if r["profile"] == "vehicle" and r["n_envs"] == 2), None)
    value = None if target is None else target.get("steps_per_s")
    return {
        "workloads": rows,
        "target": {"steps_per_s_min": TARGET_STEPS_PER_S, "profile": "vehicle", "n_envs": 2,
                   "scenario": TJUNCTION[:-4], "value": value,
                   "met": None if value is None else bool(value >= TARGET_STEPS_PER_S)},
        "machine": {"cpu": platform.processor() or platform.machine(), "logical_cores": os.cpu_count(),
                    "load_avg_1min_at_start": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
                    "python": platform.python_version()},
    }


__all__ = ["run", "bench_workload", "TARGET_STEPS_PER_S", "ROLLOUTS"]
