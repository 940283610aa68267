"""The metadata an exported policy carries (SPEC §13), and the checks the runtime makes on it at load.

`mhhtof export` writes these keys as ONNX ``metadata_props`` (string -> string); the runtime reads them with
onnxruntime's ``custom_metadata_map`` (no ``onnx`` package, no torch). Lists and numbers are JSON text.

==========================  ==============================================================================
key                         value
==========================  ==============================================================================
mhhtof.schema_version       "1" (``SCHEMA_VERSION``); a runtime refuses any other
mhhtof.profile              "vehicle" or "pedestrian": the ego profile the policy was trained for
mhhtof.obs_dim              21 (o_cog + the six weights) or 15 (the paper's o_cog), SPEC §9
mhhtof.obs_layout           JSON list of the obs_dim feature names, in order (runtime/observation.py)
mhhtof.obs_bound            5.0: the raw observation lies in [-obs_bound, obs_bound] (before normalisation)
mhhtof.obs_normalization    "vecnormalize" (the graph holds (obs - mean) / sqrt(var + eps), clipped) or
                            "none"; the graph's input is the RAW observation either way
mhhtof.action_dim           6
mhhtof.action_layout        JSON list of the six weight names [ae, jm, vo, opp, rfp, sc]
mhhtof.action_low/high      -1.0 / 1.0: the deterministic action is clamped to this box inside the graph
mhhtof.lambda_min/max       JSON lists (6,): the weight bounds the policy was trained with
mhhtof.lambda_default       JSON list (6,): lambda_0
mhhtof.lambda_delta         JSON list (6,): delta = 0.1 (lambda_max - lambda_min), the step per unit action
mhhtof.hidden_size          H of the state inputs h, c [1, 1, H] (8 for LSTM-ResB; 8 for the pass-through
                            state of the non-recurrent variants; 256 for frenetix-rl)
mhhtof.recurrent            "true" or "false" (false: h_out = h, c_out = c, masked by episode_start)
mhhtof.variant              trainer variant name (lstm-resb, lstm8, resb, ppo-mlp, frenetix-rl)
mhhtof.algorithm            RecurrentPPO or PPO
mhhtof.training_steps       environment steps the exported model was trained for
mhhtof.seed                 the training run's seed
mhhtof.source_run           the run folder it came from (absolute path at export time)
mhhtof.source_model         the model inside it (best, final, checkpoints/step_N)
mhhtof.git_commit           commit of the trainer checkout that trained it ("" when unknown)
mhhtof.exported             export time (ISO 8601) and mhhtof.exporter: versions of torch/onnx/sb3
==========================  ==============================================================================

``validate`` checks a model's map against the runtime's own knowledge (schema version, sizes, layout) and
against what the caller expects (profile, observation size, weight bounds); each mismatch is one line naming
the key, the model's value and the expected value.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from mhhtof.runtime.observation import COG_FEATURES, N_COG, WEIGHT_FEATURES

#: Version of this metadata schema; bump it when a key changes meaning.
SCHEMA_VERSION = 1
PREFIX = "mhhtof."
#: Keys every exported policy has.
REQUIRED_KEYS: tuple[str, ...] = tuple(PREFIX + k for k in (
    "schema_version", "profile", "obs_dim", "obs_layout", "obs_bound", "obs_normalization", "action_dim",
    "action_layout", "action_low", "action_high", "lambda_min", "lambda_max", "lambda_default", "lambda_delta",
    "hidden_size", "recurrent", "variant", "algorithm", "training_steps", "seed", "source_run", "source_model"))
PROFILES: tuple[str, ...] = ("vehicle", "pedestrian")
ACTION_DIM = 6
#: The two observation sizes SPEC §9 defines: the paper's 15 and 15 + the six weights.
OBS_DIMS: tuple[int, ...] = (N_COG, N_COG + len(WEIGHT_FEATURES))
#: Names of the six action entries: the stage-2 weights they move, in the planner's order.
ACTION_LAYOUT: tuple[str, ...] = tuple(name.replace("lambda_", "") for name in WEIGHT_FEATURES)


class PolicyMetadataError(ValueError):
    """The model's metadata is missing, malformed or does not match what the caller needs (one line)."""


def obs_layout(obs_dim: int) -> tuple[str, ...]:
    """The feature names of an observation of ``obs_dim`` (15 or 21) entries."""
    if obs_dim not in OBS_DIMS:
        raise PolicyMetadataError(f"obs size {obs_dim} is not one this runtime builds ({' or '.join(map(str, OBS_DIMS))})")
    return COG_FEATURES + (WEIGHT_FEATURES if obs_dim > N_COG else ())


@dataclass(frozen=True)
class PolicyMetadata:
    """The parsed metadata of an exported policy (module table)."""

    schema_version: int
    profile: str
    obs_dim: int
    obs_layout: tuple[str, ...]
    obs_bound: float
    obs_normalization: str
    action_dim: int
    action_layout: tuple[str, ...]
    action_low: float
    action_high: float
    lambda_min: tuple[float, ...]
    lambda_max: tuple[float, ...]
    lambda_default: tuple[float, ...]
    lambda_delta: tuple[float, ...]
    hidden_size: int
    recurrent: bool
    variant: str
    algorithm: str
    training_steps: int
    seed: int
    source_run: str
    source_model: str
    extra: dict[str, str]
    """Every other ``mhhtof.*`` key (provenance: git commit, export time, versions, ...)."""

    def as_props(self) -> dict[str, str]:
        """The ONNX metadata_props of this metadata (the inverse of ``parse``)."""
        props = {
            "schema_version": str(self.schema_version), "profile": self.profile, "obs_dim": str(self.obs_dim),
            "obs_layout": json.dumps(list(self.obs_layout)), "obs_bound": repr(float(self.obs_bound)),
            "obs_normalization": self.obs_normalization, "action_dim": str(self.action_dim),
            "action_layout": json.dumps(list(self.action_layout)), "action_low": repr(float(self.action_low)),
            "action_high": repr(float(self.action_high)),
            "lambda_min": json.dumps(list(self.lambda_min)), "lambda_max": json.dumps(list(self.lambda_max)),
            "lambda_default": json.dumps(list(self.lambda_default)),
            "lambda_delta": json.dumps(list(self.lambda_delta)), "hidden_size": str(self.hidden_size),
            "recurrent": "true" if self.recurrent else "false", "variant": self.variant,
            "algorithm": self.algorithm, "training_steps": str(self.training_steps), "seed": str(self.seed),
            "source_run": self.source_run, "source_model": self.source_model,
        }
        out = {PREFIX + k: v for k, v in props.items()}
        out.update({k if k.startswith(PREFIX) else PREFIX + k: str(v) for k, v in self.extra.items()})
        return out


def _get(props: dict[str, str], key: str, where: str) -> str:
    value = props.get(PREFIX + key)
    if value is None:
        raise PolicyMetadataError(f"{where}: metadata key {PREFIX + key} missing")
    return value


def _int(props: dict[str, str], key: str, where: str) -> int:
    text = _get(props, key, where)
    try:
        return int(text)
    except ValueError:
        raise PolicyMetadataError(f"{where}: metadata {PREFIX + key} = {text!r} is not an integer") from None


def _float(props: dict[str, str], key: str, where: str) -> float:
    text = _get(props, key, where)
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise PolicyMetadataError(f"{where}: metadata {PREFIX + key} = {text!r} is not a finite number")
    return value


def _json_list(props: dict[str, str], key: str, where: str, length: int, kind: type) -> tuple:
    text = _get(props, key, where)
    try:
        value = json.loads(text)
    except ValueError:
        value = None
    ok = isinstance(value, list) and len(value) == length and all(
        isinstance(v, str) if kind is str else (isinstance(v, (int, float)) and not isinstance(v, bool)
                                                and math.isfinite(v)) for v in value)
    if not ok:
        what = "names" if kind is str else "finite numbers"
        raise PolicyMetadataError(f"{where}: metadata {PREFIX + key} must be a JSON list of {length} {what}, "
                                  f"got {text[:80]!r}")
    return tuple(value) if kind is str else tuple(float(v) for v in value)


def parse(props: dict[str, str], where: str = "model") -> PolicyMetadata:
    """The metadata of ``props`` (an ONNX model's metadata map), checked for completeness and for what this
    runtime knows (schema version, profile names, sizes and layouts); PolicyMetadataError otherwise."""
    if not any(k.startswith(PREFIX) for k in props):
        raise PolicyMetadataError(f"{where} has no mhhtof metadata (no {PREFIX}* keys): not a policy written by "
                                  "`mhhtof export`")
    version = _int(props, "schema_version", where)
    if version != SCHEMA_VERSION:
        raise PolicyMetadataError(f"{where}: metadata schema version {version}, this runtime reads version "
                                  f"{SCHEMA_VERSION}")
    missing = [k for k in REQUIRED_KEYS if k not in props]
    if missing:
        raise PolicyMetadataError(f"{where}: metadata key(s) {', '.join(missing)} missing")
    profile = _get(props, "profile", where)
    if profile not in PROFILES:
        raise PolicyMetadataError(f"{where}: metadata profile {profile!r} is not one of {', '.join(PROFILES)}")
    obs_dim = _int(props, "obs_dim", where)
    if obs_dim not in OBS_DIMS:
        raise PolicyMetadataError(f"{where}: metadata obs size {obs_dim} is not one this runtime builds "
                                  f"({' or '.join(map(str, OBS_DIMS))})")
    layout = _json_list(props, "obs_layout", where, obs_dim, str)
    if layout != obs_layout(obs_dim):
        raise PolicyMetadataError(f"{where}: metadata obs layout {list(layout)} differs from the runtime's "
                                  f"{list(obs_layout(obs_dim))}")
    action_dim = _int(props, "action_dim", where)
    if action_dim != ACTION_DIM:
        raise PolicyMetadataError(f"{where}: metadata action size {action_dim}, the planner takes {ACTION_DIM}")
    action_layout = _json_list(props, "action_layout", where, ACTION_DIM, str)
    if action_layout != ACTION_LAYOUT:
        raise PolicyMetadataError(f"{where}: metadata action layout {list(action_layout)} differs from the "
                                  f"runtime's {list(ACTION_LAYOUT)}")
    normalization = _get(props, "obs_normalization", where)
    if normalization not in ("vecnormalize", "none"):
        raise PolicyMetadataError(f"{where}: metadata obs_normalization {normalization!r} is not vecnormalize "
                                  "or none")
    recurrent = _get(props, "recurrent", where)
    if recurrent not in ("true", "false"):
        raise PolicyMetadataError(f"{where}: metadata recurrent {recurrent!r} is not true or false")
    hidden = _int(props, "hidden_size", where)
    if hidden < 1:
        raise PolicyMetadataError(f"{where}: metadata hidden_size {hidden} must be >= 1")
    lambdas = {k: _json_list(props, k, where, ACTION_DIM, float)
               for k in ("lambda_min", "lambda_max", "lambda_default", "lambda_delta")}
    known = set(REQUIRED_KEYS)
    extra = {k: v for k, v in props.items() if k.startswith(PREFIX) and k not in known}
    return PolicyMetadata(
        schema_version=version, profile=profile, obs_dim=obs_dim, obs_layout=layout,
        obs_bound=_float(props, "obs_bound", where), obs_normalization=normalization, action_dim=action_dim,
        action_layout=action_layout, action_low=_float(props, "action_low", where),
        action_high=_float(props, "action_high", where), hidden_size=hidden, recurrent=recurrent == "true",
        variant=_get(props, "variant", where), algorithm=_get(props, "algorithm", where),
        training_steps=_int(props, "training_steps", where), seed=_int(props, "seed", where),
        source_run=_get(props, "source_run", where), source_model=_get(props, "source_model", where),
        extra=extra, **lambdas)


def _same(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return len(a) == len(b) and all(math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12) for x, y in zip(a, b))


def check_expected(meta: PolicyMetadata, where: str, *, profile: str | None = None, obs_dim: int | None = None,
                   lambda_min=None, lambda_max=None, lambda_default=None) -> None:
    """PolicyMetadataError naming the first difference between the model and what the caller runs it with
    (any argument left None is not checked)."""
    if profile is not None and meta.profile != profile:
        raise PolicyMetadataError(f"{where}: profile differs: the model is for {meta.profile!r}, this run is "
                                  f"{profile!r}")
    if obs_dim is not None and meta.obs_dim != obs_dim:
        raise PolicyMetadataError(f"{where}: obs size differs: the model takes {meta.obs_dim}, this run gives "
                                  f"{obs_dim}")
    for name, value in (("lambda_min", lambda_min), ("lambda_max", lambda_max), ("lambda_default", lambda_default)):
        if value is None:
            continue
        expected = tuple(float(v) for v in value)
        if not _same(getattr(meta, name), expected):
            raise PolicyMetadataError(f"{where}: {name} differs: the model was trained with "
                                      f"{list(getattr(meta, name))}, this planner uses {list(expected)}")


__all__ = ["PolicyMetadata", "PolicyMetadataError", "parse", "check_expected", "obs_layout", "SCHEMA_VERSION",
           "REQUIRED_KEYS", "PREFIX", "OBS_DIMS", "ACTION_DIM", "ACTION_LAYOUT", "PROFILES"]
