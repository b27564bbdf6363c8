"""The clips of a training directory: the coach pack (``manifest.json`` naming each clip's style, audio and
``audio_offset_s``) or a plain layout made by hand: ``DATA/<style>/<clip>.<motion>`` with an optional
``<clip>.<audio>`` of the same stem (offset 0); and their music features, cached by file hash."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from ..errors import ChoreoError, DataError
from ..motion_io import find_motion_inputs

AUDIO_EXTENSIONS = (".wav", ".flac", ".mp3", ".ogg", ".m4a", ".aac", ".opus")


@dataclass
class ClipSource:
    name: str
    style: str
    motion_path: Path
    audio_path: Optional[Path]
    audio_offset_s: Optional[float]


def list_sources(data_dir: str | Path) -> list[ClipSource]:
    """The clips of a training directory: the pack's manifest, or ``<style>/<clip>.<motion>`` folders."""
    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        raise DataError(f"{data_dir}: training data folder not found")
    manifest = data_dir / "manifest.json"
    if manifest.is_file():
        try:
            clips = json.loads(manifest.read_text())["clips"]
            return [
                ClipSource(
                    c["id"], c["style"], data_dir / c["file"],
                    (data_dir / c["audio"]) if c.get("audio") else None,
                    float(c["audio_offset_s"]) if c.get("audio_offset_s") is not None else None,
                )
                for c in clips
            ]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise DataError(f"{manifest}: not a readable clip manifest ({type(exc).__name__}: {exc})") from None
    sources = []
    for style_dir in sorted(p for p in data_dir.iterdir() if p.is_dir() and not p.name.startswith(".")):
        found = find_motion_inputs(style_dir)
        if not found:
            raise DataError(f"{style_dir}: style folder with no motion file (expected <clip>.npz, .bvh, .json, ...)")
        for motion_path in found:
            motion_path = Path(motion_path)
            stem = motion_path.with_suffix("") if motion_path.is_file() else motion_path
            if stem.name.endswith(".motion"):  # <clip>.motion.npz pairs with <clip>.<audio>
                stem = stem.with_name(stem.name[: -len(".motion")])
            audio = next((stem.with_suffix(ext) for ext in AUDIO_EXTENSIONS if stem.with_suffix(ext).is_file()), None)
            sources.append(ClipSource(f"{style_dir.name}/{stem.name}", style_dir.name, motion_path, audio, 0.0 if audio else None))
    if not sources:
        raise DataError(f"{data_dir}: no clips found (expected a manifest.json or <style>/<clip>.<motion> folders)")
    return sources


def _file_hash(path: Path) -> str:
    from ..io_utils import sha256_file

    return sha256_file(path)[:20]


def load_music_features(path: Path, cache_dir: Optional[Path]):
    """choreo.audio.extract_music(path), cached in ``cache_dir`` by file hash (and feature layout)."""
    from .. import audio

    if cache_dir is None:
        return audio.extract_music(path)
    layout = hashlib.sha256(json.dumps([audio.FORMAT_VERSION, *audio.FEATURE_NAMES]).encode()).hexdigest()[:8]
    cached = Path(cache_dir) / f"{_file_hash(path)}-{layout}.npz"
    if cached.exists():
        try:
            return audio.MusicFeatures.load(cached)
        except Exception:  # noqa: BLE001 - a broken cache entry is recomputed
            pass
    features = audio.extract_music(path)
    try:
        cached.parent.mkdir(parents=True, exist_ok=True)
        if cached.exists():
            cached.unlink()
        features.save(cached)
    except (OSError, ChoreoError):
        pass
    return features
