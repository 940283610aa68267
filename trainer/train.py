"""``mhhtof train``: one training run of a policy variant on the MhhtofEnv, into a run folder.

    envs     n_envs MhhtofEnv, each built from an EnvFactory in the process it runs in: environment 0 in this
             one, the others in workers that poll for their next command before they sleep (LocalFirstVecEnv,
             trainer/vec_env.py; "subproc" runs SB3's SubprocVecEnv, "dummy" keeps all in this process), each
             with its slice of the training files and seed ``seed + k``
    wrapper  VecNormalize: observation normalisation (saved with every model) and reward scaling for the
             updates (trainer/train_config.py)
    model    the variant (trainer/variants.py) with the PPO settings of Table 5
    logs     TensorBoard + SB3's CSV in OUT/tb; a tqdm bar with steps/s and the latest evaluation
    eval     every eval_every_steps (and at step 0): one deterministic episode per validation scenario
             (trainer/validation.py); best model, early stop and checkpoints (trainer/callbacks.py)
    folder   trainer/run_folder.py

Resume (``resume_run``) loads the newest checkpoint of a run folder with its VecNormalize statistics and run
state, rebuilds the environments from the scenario lists recorded in config.json and trains on until the new
``total_steps``; the step count continues from the checkpoint (SB3 ``reset_num_timesteps=False``). The random
state is not restored: the model and the environments are reseeded with ``seed + checkpoint step``, so a
resumed run is reproducible, but not bit for bit the run that was not interrupted.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from mhhtof.trainer.env_config import EnvConfig
from mhhtof.trainer.env_factory import EnvFactory
from mhhtof.runtime.config import PlannerConfig
from mhhtof.trainer.run_folder import (RUN_SCHEMA, RunPaths, changed_fields, command_line, env_record, git_state,
                                       jsonable, now_iso, read_json, save_model, versions, write_json)
from mhhtof.trainer.train_config import PPOConfig, TrainConfig, config_from_dict
from mhhtof.trainer.training_data import ScenarioSets, default_sets, shards
from mhhtof.trainer.variants import algorithm_class, build_model, get_variant


@dataclass(frozen=True)
class TrainResult:
    run_dir: Path
    steps: int
    """num_timesteps at the end [env steps]."""
    start_step: int
    """num_timesteps when this session started (0, or the checkpoint's step on resume) [env steps]."""
    best_step: int | None
    best_mean_reward: float | None
    stopped_early: bool
    stop_reason: str
    wall_s: float
    """Seconds of this session's learn() [s]."""
    evaluations: int

    @property
    def steps_per_s(self) -> float:
        done = self.steps - self.start_step
        return done / self.wall_s if self.wall_s > 0 else math.nan


class RunFolderError(RuntimeError):
    """The run folder cannot be used as asked (exists without --resume, nothing to resume, ...)."""


def tensorboard_available() -> bool:
    import importlib.util
    return importlib.util.find_spec("tensorboard") is not None


def make_vec_env(config: TrainConfig, env_config: EnvConfig, sets: ScenarioSets, seed: int, gamma: float = 0.99):
    """The VecEnv of the training environments (not yet normalised) and their factories. ``gamma``: the PPO
    discount, which the reward baseline (``config.reward_baseline``) discounts its end-of-episode remainder with."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from mhhtof.trainer.vec_env import LocalFirstVecEnv

    factories = [EnvFactory(files=tuple(str(p) for p in files), profile=config.profile, seed=seed + k,
                            env_config=env_config, reward_baseline=config.reward_baseline,
                            reward_baseline_gamma=gamma)
                 for k, files in enumerate(shards(sets.train, config.n_envs, config.shard_train_scenarios))]
    if config.vec_env == "local-first":
        return LocalFirstVecEnv(factories), factories
    if config.vec_env == "subproc":
        return SubprocVecEnv(factories), factories
    return DummyVecEnv(factories), factories


def _logger(paths: RunPaths, start_step: int, log: Callable[[str], None]):
    from stable_baselines3.common.logger import CSVOutputFormat, Logger, TensorBoardOutputFormat

    paths.tensorboard.mkdir(parents=True, exist_ok=True)
    formats = [CSVOutputFormat(str(paths.tensorboard / f"progress_{start_step:010d}.csv"))]
    if tensorboard_available():
        formats.append(TensorBoardOutputFormat(str(paths.tensorboard)))
    else:
        log("note: tensorboard is not installed (it is in the train extra); logging CSV only to "
            f"{paths.tensorboard}")
    return Logger(str(paths.tensorboard), formats)


def train(config: TrainConfig, ppo: PPOConfig, out_dir: Path | str, sets: ScenarioSets | None = None, *,
          env_config: EnvConfig | None = None, progress: bool = True, extra_callbacks: Sequence[Any] = (),
          cache_dir: Path | None = None, log: Callable[[str], None] | None = None) -> TrainResult:
    """A fresh run into ``out_dir`` (which must not hold a run yet). ``sets``: default_sets(config) if None;
    ``env_config``: EnvConfig.for_profile(config.profile) if None."""
    log = log or _stderr
    paths = RunPaths(out_dir)
    if paths.config.exists():
        raise RunFolderError(f"{paths.root} already holds a run (config.json); pass --resume to continue it, or "
                             "choose another --out")
    variant = get_variant(config.variant)
    if sets is None:
        sets = default_sets(config, cache_dir, _generation_progress(log))
    paths.root.mkdir(parents=True, exist_ok=True)
    return _run(config, ppo, env_config or EnvConfig.for_profile(config.profile), paths, sets, variant, resume_from=None, progress=progress,
                extra_callbacks=extra_callbacks, log=log)


def resume_run(out_dir: Path | str, total_steps: int | None = None, *, progress: bool = True,
               extra_callbacks: Sequence[Any] = (), log: Callable[[str], None] | None = None) -> TrainResult:
    """Continue the run in ``out_dir`` from its newest checkpoint up to ``total_steps`` (default: the recorded
    total). The configuration and the scenario lists are the recorded ones. The planner is today's: when its
    settings differ from the ones the run started with (config.json's env.planner_config, against
    ``PlannerConfig.for_profile``), a warning names them and the resume record keeps them ("planner_changes"), as
    a policy trained on one planner and continued on another has to be read with that in mind."""
    log = log or _stderr
    paths = RunPaths(out_dir)
    if not paths.config.is_file():
        raise RunFolderError(f"{paths.root}: no config.json, nothing to resume")
    record = read_json(paths.config)
    config = config_from_dict(TrainConfig, record["train"])
    ppo = config_from_dict(PPOConfig, record["ppo"])
    env_config = EnvConfig.from_dict(record["env_config"])
    if total_steps is not None:
        config = replace(config, total_steps=total_steps)
    latest = paths.latest_checkpoint()
    if latest is None:
        raise RunFolderError(f"{paths.root}: no checkpoint to resume from")
    step, _ = latest
    if step >= config.total_steps:
        raise RunFolderError(f"{paths.root}: the newest checkpoint is at step {step}, which is not below "
                             f"--steps {config.total_steps}; pass a larger --steps")
    sets = ScenarioSets(tuple(Path(p) for p in record["scenarios"]["train"]),
                        tuple(Path(p) for p in record["scenarios"]["val"]), record["scenarios"]["source"])
    missing = [p for p in (*sets.train, *sets.val) if not p.is_file()]
    if missing:
        raise RunFolderError(f"{paths.root}: {len(missing)} recorded scenario files are gone, e.g. {missing[0]}")
    changes = planner_changes(record, config.profile)
    if changes:
        log(f"warning: {paths.root}: the planner's settings differ from the ones this run started with "
            f"({len(changes)}): " + "; ".join(changes[:6]) + ("; ..." if len(changes) > 6 else "")
            + "; training goes on with the current planner")
    return _run(config, ppo, env_config, paths, sets, get_variant(config.variant), resume_from=latest,
                progress=progress, extra_callbacks=extra_callbacks, log=log, planner_changed=changes)


def planner_changes(record: dict[str, Any], profile: str) -> list[str]:
    """The planner settings that differ between a run's config.json (``record``; its env.planner_config) and
    today's ``PlannerConfig.for_profile(profile)`` ("field: recorded -> current"); [] when the run recorded none."""
    recorded = record.get("env", {}).get("planner_config")
    if recorded is None:
        return []
    return changed_fields(recorded, jsonable(PlannerConfig.for_profile(profile)))


def _run(config: TrainConfig, ppo: PPOConfig, env_config: EnvConfig, paths: RunPaths, sets: ScenarioSets, variant, *,
         resume_from: tuple[int, Path] | None, progress: bool, extra_callbacks: Sequence[Any],
         log: Callable[[str], None], planner_changed: Sequence[str] = ()) -> TrainResult:
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecNormalize

    from mhhtof.trainer.callbacks import ProgressCallback, RunCallback, RunState
    from mhhtof.trainer.rollout import configure_learner_torch
    from mhhtof.trainer.validation import Validator

    configure_learner_torch(config.torch_threads)
    start_step = 0 if resume_from is None else resume_from[0]
    seed = config.seed + start_step
    venv, factories = make_vec_env(config, env_config, sets, seed, gamma=ppo.gamma)
    vec_env = venv  # replaced by its VecNormalize below; closing that closes the workers
    eval_env_config = env_config if config.eval_max_episode_steps is None else \
        replace(env_config, max_episode_steps=config.eval_max_episode_steps)
    validator = Validator(EnvFactory(files=tuple(str(p) for p in sets.val), profile=config.profile,
                                     seed=config.seed, env_config=eval_env_config, monitor=False),
                          max_scenarios=config.eval_max_scenarios)
    try:
        if resume_from is None:
            vec_env = VecNormalize(venv, training=True, norm_obs=config.normalize_obs,
                                   norm_reward=config.normalize_reward, clip_obs=config.clip_obs,
                                   clip_reward=config.reward_clip, gamma=ppo.gamma)
            model = build_model(variant, vec_env, ppo, seed=config.seed, n_envs=config.n_envs, device=config.device)
            state = RunState()
            _write_config(paths, config, ppo, env_config, variant, sets, factories, validator)
        else:
            step, folder = resume_from
            vec_env = VecNormalize.load(str(folder / "vecnormalize.pkl"), venv)
            vec_env.training = True
            model = algorithm_class(variant).load(folder / "model.zip", env=vec_env, device=config.device)
            model.set_random_seed(seed)
            state = RunState.from_record(read_json(folder / "state.json")["run_state"])
            if state.stopped_early:  # resuming an early-stopped run asks for more: the patience starts again
                state.evals_without_improvement = 0
            state.stopped_early, state.stop_reason = False, ""
            _adopt_best_folder(paths, state)
            _record_resume(paths, step, config.total_steps, planner_changed)
            log(f"resuming {paths.root} from step {step} (checkpoint {folder.name}) to {config.total_steps}")
        model.set_logger(_logger(paths, start_step, log))
        bar = ProgressCallback(config.total_steps, enabled=progress)
        run_cb = RunCallback(config, paths, validator, state, progress=bar)
        t0 = time.perf_counter()
        if resume_from is None and config.eval_every_steps and not state.evaluations:
            # R_0 of the learning curve: the untrained policy, before the first rollout
            run_cb.init_callback(model)
            run_cb.evaluate()
        remaining = config.total_steps - model.num_timesteps
        if remaining > 0 and not state.stopped_early:
            model.learn(total_timesteps=remaining, callback=CallbackList([bar, run_cb, *extra_callbacks]),
                        reset_num_timesteps=resume_from is None, progress_bar=False)
        wall_s = time.perf_counter() - t0
        if state.last_eval_step != model.num_timesteps:
            run_cb.evaluate()
        save_model(paths.final, model, model.get_vec_normalize_env())
        run_cb.checkpoint()
        result = TrainResult(run_dir=paths.root, steps=int(model.num_timesteps), start_step=start_step,
                             best_step=state.best_step, best_mean_reward=state.best_mean_reward,
                             stopped_early=state.stopped_early, stop_reason=state.stop_reason, wall_s=wall_s,
                             evaluations=len(state.evaluations))
        write_json(paths.summary, {**asdict(result), "steps_per_s": result.steps_per_s, "finished": now_iso(),
                                   "final_evaluation": state.evaluations[-1] if state.evaluations else None})
        return result
    finally:
        try:
            vec_env.close()
        finally:
            validator.close()


def _write_config(paths: RunPaths, config: TrainConfig, ppo: PPOConfig, env_config: EnvConfig, variant,
                  sets: ScenarioSets, factories: Sequence[EnvFactory], validator) -> None:
    env = validator.env
    env_config.save_json(paths.root / "env_config.json")
    write_json(paths.config, {
        "schema": RUN_SCHEMA,
        "created": now_iso(),
        "command": command_line(),
        "seed": config.seed,
        "profile": config.profile,
        "variant": variant.as_record(),
        "train": asdict(config),
        "ppo": asdict(ppo),
        "env_config": env_config.to_dict(),
        "sb3": {"n_steps": ppo.n_steps(config.n_envs), "batch_size": ppo.minibatch_size(config.n_envs),
                "rollout_steps": ppo.n_steps(config.n_envs) * config.n_envs},
        "scenarios": {**sets.as_record(), "per_env": [list(f.files) for f in factories],
                      "val_loaded": env.scenario_names,
                      "val_load_errors": [[str(p), msg] for p, msg in env.load_errors]},
        "env": env_record(env),
        "versions": versions(),
        "git": git_state(),
        "resumes": [],
    })


def _record_resume(paths: RunPaths, step: int, total_steps: int, planner_changed: Sequence[str] = ()) -> None:
    record = read_json(paths.config)
    record.setdefault("resumes", []).append({"from_step": step, "total_steps": total_steps,
                                             "command": command_line(), "time": now_iso(), "git": git_state(),
                                             "planner_changes": list(planner_changed)})
    record["train"]["total_steps"] = total_steps
    write_json(paths.config, record)


def _adopt_best_folder(paths: RunPaths, state) -> None:
    """An evaluation after the checkpoint may have saved a better best/ than the checkpoint knows of."""
    best_eval = paths.best / "eval.json"
    if best_eval.is_file():
        rec = read_json(best_eval)
        if state.best_mean_reward is None or rec["mean_reward"] > state.best_mean_reward:
            state.best_mean_reward, state.best_step = rec["mean_reward"], rec["step"]


def _generation_progress(log: Callable[[str], None]) -> Callable[[int, int], None]:
    def report(done: int, total: int) -> None:
        if done == 1 or done == total or done % 50 == 0:
            log(f"generating scenarios into the cache: {done}/{total}")
    return report


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


__all__ = ["train", "resume_run", "planner_changes", "TrainResult", "RunFolderError", "make_vec_env",
           "tensorboard_available"]
