"""``mhhtof train``: train a policy variant into a run folder (trainer/train.py), or resume one."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from mhhtof.cli import app


@app.command("train")
def train_command(
    variant: Optional[str] = typer.Option(None, "--variant", help="lstm-resb (default), lstm8, resb, ppo-mlp or "
                                          "frenetix-rl (SPEC §10)."),
    profile: Optional[str] = typer.Option(None, "--profile", help="vehicle or pedestrian (default pedestrian)."),
    steps: Optional[int] = typer.Option(None, "--steps", min=1, help="Environment steps in total, all "
                                        "environments together (default 1,000,000; with --resume: the new total)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed (default 0)."),
    out: Path = typer.Option(..., "--out", file_okay=False, help="Run folder (created; must not hold a run "
                             "unless --resume)."),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in OUT from its newest checkpoint "
                                "(its recorded configuration and scenarios; the step count goes on)."),
    n_envs: Optional[int] = typer.Option(None, "--n-envs", min=1, help="Parallel environments (default 2; "
                                         "where they run: --vec-env)."),
    vec_env: Optional[str] = typer.Option(None, "--vec-env", help="local-first (default: environment 0 in "
                                          "this process, the others in workers), subproc (SB3's, one worker "
                                          "each) or dummy (all in this process)."),
    eval_every: Optional[int] = typer.Option(None, "--eval-every", min=1, help="Evaluate every N steps "
                                             "(default 20,000)."),
    checkpoint_every: Optional[int] = typer.Option(None, "--checkpoint-every", min=1,
                                                   help="Checkpoint every N steps (default 50,000)."),
    patience: Optional[int] = typer.Option(None, "--patience", min=0, help="Early stop after N evaluations "
                                           "without a new best (0: never; default 10)."),
    scenarios: list[Path] = typer.Option(None, "--scenarios", help="Training scenario files or folders "
                                         "(default: the profile's, see trainer/training_data.py)."),
    val_scenarios: list[Path] = typer.Option(None, "--val-scenarios", help="Validation scenario files or "
                                             "folders (default with --scenarios: the file-name hash split)."),
    scenario_cache: Optional[Path] = typer.Option(None, "--scenario-cache", file_okay=False,
                                                  help="Cache of generated pedestrian scenarios (default "
                                                  "~/.cache/mhhtof/scenarios or $MHHTOF_CACHE)."),
    reward_baseline: Optional[str] = typer.Option(None, "--reward-baseline", help="Per-scenario baseline of the "
                                                  "training reward: none (default) or fixed (the reward less the "
                                                  "fixed weights' on the same scenario; trainer/reward_baseline.py)."),
    ppo: list[str] = typer.Option(None, "--ppo", help="PPO setting KEY=VALUE (repeatable), e.g. "
                                  "--ppo gamma=0.97 --ppo rollout_steps=4096 (trainer/train_config.py)."),
    train_set: list[str] = typer.Option(None, "--set", help="Other TrainConfig setting KEY=VALUE (repeatable), "
                                        "e.g. --set eval_max_scenarios=10."),
    env_set: list[str] = typer.Option(None, "--env", help="EnvConfig setting KEY=VALUE (repeatable), e.g. "
                                      "--env max_episode_steps=400 (trainer/env_config.py)."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress bar and evaluation lines."),
    as_json: bool = typer.Option(False, "--json", help="Print the run's summary as JSON at the end."),
) -> None:
    """Train VARIANT on PROFILE for STEPS environment steps into OUT (config, evaluation series, best model)."""
    from mhhtof.cli.extras import require_train_extra

    require_train_extra("mhhtof train")
    from mhhtof.cli.evaluate import silence_native_leak_report

    silence_native_leak_report()
    from mhhtof.trainer.train import RunFolderError, resume_run, train
    from mhhtof.trainer.training_data import NoScenariosError

    try:
        if resume:
            _refuse_changes_on_resume(out, variant=variant, profile=profile, seed=seed, n_envs=n_envs,
                                      vec_env=vec_env, eval_every=eval_every, checkpoint_every=checkpoint_every,
                                      patience=patience, scenarios=scenarios, val_scenarios=val_scenarios,
                                      reward_baseline=reward_baseline, ppo=ppo, **{"set": train_set, "env": env_set})
            result = resume_run(out, steps, progress=progress)
        else:
            config, ppo_config, env_config = _configs(variant, profile, steps, seed, n_envs, vec_env, eval_every,
                                                      checkpoint_every, patience, ppo, train_set, env_set,
                                                      reward_baseline)
            sets = None
            if scenarios:
                from mhhtof.trainer.training_data import explicit_sets
                sets = explicit_sets(scenarios, val_scenarios, config)
            elif val_scenarios:
                raise typer.BadParameter("--val-scenarios needs --scenarios", param_hint="--val-scenarios")
            result = train(config, ppo_config, out, sets, env_config=env_config, progress=progress,
                           cache_dir=scenario_cache)
    except NoScenariosError as error:
        typer.echo(f"skipped: {error}", err=True)
        raise typer.Exit(2) from None
    except (RunFolderError, ValueError) as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    summary = json.loads((Path(out) / "summary.json").read_text())
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    best = "—" if result.best_mean_reward is None else f"{result.best_mean_reward:.1f} at step {result.best_step}"
    typer.echo(f"trained {result.steps - result.start_step} steps ({result.steps_per_s:.0f} steps/s) to step "
               f"{result.steps}; best mean validation reward {best}"
               + (f"; stopped early: {result.stop_reason}" if result.stopped_early else ""))
    typer.echo(f"run folder: {result.run_dir} (best/model.zip, eval.csv, config.json)")


def _configs(variant, profile, steps, seed, n_envs, vec_env, eval_every, checkpoint_every, patience, ppo,
             train_set, env_set, reward_baseline=None):
    from mhhtof.trainer.env_config import EnvConfig
    from mhhtof.trainer.train_config import PPOConfig, TrainConfig, with_overrides
    from mhhtof.trainer.variants import get_variant

    get_variant(variant or "lstm-resb")  # ValueError naming the choices
    given = {"variant": variant, "profile": profile, "total_steps": steps, "seed": seed, "n_envs": n_envs,
             "vec_env": vec_env, "eval_every_steps": eval_every, "checkpoint_every_steps": checkpoint_every,
             "early_stop_patience_evals": patience, "reward_baseline": reward_baseline}
    config = TrainConfig(**{k: v for k, v in given.items() if v is not None})
    config = with_overrides(config, list(train_set or []))
    return config, with_overrides(PPOConfig(), list(ppo or [])), with_overrides(EnvConfig.for_profile(config.profile),
                                                                                list(env_set or []))


def _refuse_changes_on_resume(out: Path, **given) -> None:
    """A resumed run keeps its recorded configuration; only --steps may change."""
    changed = [name.replace("_", "-") for name, value in given.items() if value not in (None, [], ())]
    if changed:
        raise ValueError(f"--resume continues the recorded configuration of {out}; drop "
                         + ", ".join(f"--{c}" for c in changed) + " (only --steps may change)")


__all__ = ["train_command"]
