"""The shipped models: a tiny registry (name -> file + sha256), as whisper keeps one.

``models/registry.json`` (installed as the package ``choreo.models``) lists every shipped model::

    {"format_version": 1, "default": "graph-v2",
     "models": {"graph-v2": {"file": "graph-v2.pt", "sha256": "...", "styles": "styles/graph-v2",
                             "description": "..."}, "gendance-v1": {...}, "gendance-v2": {...}}}

A registry name or a path to a ``.pt`` file both work wherever a model is asked for. A shipped file
whose sha256 does not match is refused (a truncated download or a corrupted checkout would otherwise
fail later with a confusing shape error).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .errors import ModelError
from .io_utils import sha256_file

REGISTRY_FORMAT_VERSION = 1


def models_dir() -> Path:
    """The folder of the shipped models (``models/`` in a checkout, ``choreo/models`` when installed)."""
    override = os.environ.get("CHOREO_MODELS_DIR")
    if override:
        return Path(override)
    try:
        from importlib.resources import files

        return Path(str(files("choreo.models")))
    except (ModuleNotFoundError, TypeError):  # pragma: no cover - running from a bare checkout
        return Path(__file__).resolve().parents[1] / "models"


@dataclass(frozen=True)
class ModelEntry:
    name: str
    path: Path
    sha256: str
    styles_dir: Path
    description: str


def _read_registry(folder: Path) -> dict:
    path = folder / "registry.json"
    if not path.exists():
        return {"format_version": REGISTRY_FORMAT_VERSION, "default": None, "models": {}}
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ModelError(f"{path}: unreadable model registry ({exc})") from None
    if data.get("format_version") != REGISTRY_FORMAT_VERSION:
        raise ModelError(f"{path}: registry format {data.get('format_version')!r}, expected {REGISTRY_FORMAT_VERSION}")
    return data


def registry(folder: Path | None = None) -> dict[str, ModelEntry]:
    folder = folder or models_dir()
    data = _read_registry(folder)
    return {
        name: ModelEntry(
            name=name,
            path=folder / info["file"],
            sha256=info["sha256"],
            styles_dir=folder / info.get("styles", "styles"),
            description=info.get("description", ""),
        )
        for name, info in data.get("models", {}).items()
    }


def default_model_name(folder: Path | None = None) -> str | None:
    return _read_registry(folder or models_dir()).get("default")


def available_models() -> list[str]:
    return sorted(registry())


def file_sha256(path: str | os.PathLike) -> str:
    return sha256_file(path)


@lru_cache(maxsize=8)
def _verified(path: str, mtime_ns: int, size: int, expected: str) -> bool:
    return file_sha256(path) == expected


def resolve_model(name_or_path: str | os.PathLike = "default") -> tuple[Path, ModelEntry | None]:
    """A registry name ("default" = the registry's default) or a file path -> (checkpoint path, entry).

    Registry files are checked against their sha256; anything else is a ModelError listing the names.
    """
    text = str(name_or_path)
    entries = registry()
    if text == "default":
        default = default_model_name()
        if default is None:
            raise ModelError("no default model is shipped in this install (pass --model PATH to a .pt file)")
        text = default
    if text in entries:
        entry = entries[text]
        if not entry.path.exists():
            raise ModelError(f"shipped model {text!r} is missing its file {entry.path} (reinstall choreo)")
        stat = entry.path.stat()
        if not _verified(str(entry.path), stat.st_mtime_ns, stat.st_size, entry.sha256):
            raise ModelError(f"{entry.path}: sha256 does not match the registry: the file is corrupted (reinstall choreo)")
        return entry.path, entry
    path = Path(text)
    if path.suffix == ".pt" or path.exists():
        if not path.exists():
            raise ModelError(f"{path}: no such model file")
        if path.is_dir():
            final = path / "model.pt"
            if final.exists():  # a training run folder
                return final, None
            raise ModelError(f"{path}: is a directory, expected a .pt model file or a training run folder")
        return path, None
    names = ", ".join(sorted(entries)) or "none shipped"
    raise ModelError(f"unknown model {text!r}: available models: {names}; or pass a path to a .pt file")
