"""The manifest beside an exported policy: the file's SHA-256 and what was checked before it was written.

``model.onnx`` has its manifest in ``model.manifest.json`` (same folder, same stem)::

    {"manifest_schema": 1, "file": "model.onnx", "sha256": "<64 hex>", "size_bytes": 123456,
     "metadata": {<the model's mhhtof.* metadata props>},
     "checks": {"onnx_checker": "passed", "parity": {"steps": 1000, "episode_starts": 12,
                "max_abs_action_diff": 3.1e-07, "tolerance": 1e-05, ...}}}

The runtime reads it with ``json`` only (nothing is ever unpickled) and, when it is present, refuses a model
whose bytes do not hash to ``sha256`` or whose manifest names another file. A manifest is optional at load (a
model copied alone still loads on its metadata), but `mhhtof export` always writes one and the bundled models
always have one.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path
from typing import Any

MANIFEST_SCHEMA = 1
MANIFEST_SUFFIX = ".manifest.json"
#: A manifest larger than this is not one of ours (it holds a hash and the metadata) [bytes].
MAX_MANIFEST_BYTES = 1 << 20
_HEX64 = re.compile(r"[0-9a-f]{64}")


class ManifestError(ValueError):
    """The manifest is unreadable or does not match its model (one line)."""


def manifest_path(model_path: str | Path) -> Path:
    """Where the manifest of ``model_path`` lives: ``<folder>/<stem>.manifest.json``."""
    path = Path(model_path)
    return path.with_name(path.stem + MANIFEST_SUFFIX)


def sha256_hex(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def build_manifest(model_bytes: bytes, file_name: str, metadata: dict[str, str],
                   checks: dict[str, Any]) -> dict[str, Any]:
    """The manifest of ``model_bytes`` to be written as ``file_name``."""
    return {"manifest_schema": MANIFEST_SCHEMA, "file": file_name, "sha256": sha256_hex(model_bytes),
            "size_bytes": len(model_bytes), "metadata": dict(metadata), "checks": checks}


def write_manifest(path: Path, manifest: dict[str, Any]) -> None:
    """Write ``manifest`` to ``path`` atomically (temporary file, then rename)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


def read_manifest(path: Path) -> dict[str, Any]:
    """The manifest at ``path``, checked for its form; ManifestError otherwise."""
    try:
        size = path.stat().st_size
        if size > MAX_MANIFEST_BYTES:
            raise ManifestError(f"manifest {path} is {size} bytes, not a policy manifest")
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as error:
        if isinstance(error, ManifestError):
            raise
        raise ManifestError(f"manifest {path} cannot be read: {type(error).__name__}: {str(error)[:120]}") from None
    if not isinstance(data, dict):
        raise ManifestError(f"manifest {path} is not a JSON object")
    if data.get("manifest_schema") != MANIFEST_SCHEMA:
        raise ManifestError(f"manifest {path}: manifest_schema {data.get('manifest_schema')!r}, expected "
                            f"{MANIFEST_SCHEMA}")
    sha = data.get("sha256")
    if not (isinstance(sha, str) and _HEX64.fullmatch(sha)):
        raise ManifestError(f"manifest {path}: sha256 must be 64 lowercase hex digits, got {str(sha)[:80]!r}")
    if not isinstance(data.get("file"), str):
        raise ManifestError(f"manifest {path}: no file name")
    return data


def verify(model_path: Path, model_bytes: bytes, manifest: dict[str, Any], where: str) -> None:
    """ManifestError when ``manifest`` is not the manifest of these bytes at ``model_path``."""
    if manifest["file"] != model_path.name:
        raise ManifestError(f"{where}: the manifest describes {manifest['file']!r}, not {model_path.name!r}")
    actual = sha256_hex(model_bytes)
    if actual != manifest["sha256"]:
        raise ManifestError(f"{where}: SHA-256 mismatch: the file hashes to {actual[:16]}..., its manifest says "
                            f"{manifest['sha256'][:16]}... (modified or corrupted)")
    size = manifest.get("size_bytes")
    if size is not None and size != len(model_bytes):
        raise ManifestError(f"{where}: size {len(model_bytes)} bytes, its manifest says {size}")


__all__ = ["ManifestError", "manifest_path", "sha256_hex", "build_manifest", "write_manifest", "read_manifest",
           "verify", "MANIFEST_SCHEMA", "MANIFEST_SUFFIX"]
