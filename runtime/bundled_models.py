"""The default policy models shipped as package data: ``runtime/data/models/<profile>.onnx`` + manifest.

``mhhtof evaluate --policy bundled`` (and later the runtime loop) takes the model of the run's profile from
here. A build carries a profile's model only once one has been trained and exported for it; until then the
lookup answers with one line saying how to make it:

    mhhtof train --variant lstm-resb --profile pedestrian --steps 1000000 --seed 0 --out runs/ped-lstm-resb-s0
    mhhtof export runs/ped-lstm-resb-s0 --install-bundled

(``--install-bundled`` runs the same checks as any export, then writes ``<profile>.onnx`` and
``<profile>.manifest.json`` into this folder; the profile comes from the run's metadata.) A bundled model must
come with its manifest: the loader verifies its SHA-256.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from mhhtof.runtime.model_manifest import manifest_path
from mhhtof.runtime.policy_metadata import PROFILES

MODELS_SUBDIR = ("data", "models")


class BundledModelMissing(ValueError):
    """No bundled model for a profile in this build (one line, with the command that makes one)."""


def bundled_models_dir() -> Path:
    """The package-data folder of the bundled models (in the source tree for an editable install)."""
    folder = resources.files("mhhtof.runtime")
    for part in MODELS_SUBDIR:
        folder = folder / part
    return Path(str(folder))


def install_hint(profile: str) -> str:
    short = {"pedestrian": "ped", "vehicle": "veh"}.get(profile, profile)
    run = f"runs/{short}-lstm-resb-s0"
    return (f"mhhtof train --variant lstm-resb --profile {profile} --seed 0 --out {run} && "
            f"mhhtof export {run} --install-bundled")


def bundled_model_path(profile: str, folder: Path | None = None) -> Path:
    """The bundled model of ``profile`` (in ``folder``, default the package data); BundledModelMissing when this
    build has none (or it lacks its manifest)."""
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; choose {' or '.join(PROFILES)}")
    path = (bundled_models_dir() if folder is None else Path(folder)) / f"{profile}.onnx"
    if not path.is_file():
        raise BundledModelMissing(f"no bundled {profile} model in this build; train and export one: "
                                  f"{install_hint(profile)}")
    if not manifest_path(path).is_file():
        raise BundledModelMissing(f"the bundled {profile} model has no manifest {manifest_path(path).name}; "
                                  f"re-export it: {install_hint(profile)}")
    return path


__all__ = ["bundled_model_path", "bundled_models_dir", "install_hint", "BundledModelMissing"]
