"""Style files and style folders: a style to and from a dict, reading a file, checking the model it
belongs to, the user's and the shipped folders, listing and resolving names.

A style is a JSON file ``<name>.json`` (format ``choreo-style``, version ``STYLE_FORMAT_VERSION``) bound to
the model that produced its attention weights by the model's fingerprint. Style folders: the user's, one
per model (``model_style_dir(fingerprint)``: ``<user_style_dir()>/<fingerprint>/``, so one name can be
fitted for two models), the user's folder itself (styles fitted before there was one per model: still
read, moved by :func:`migrate_user_styles`), and the shipped one (``shipped_style_dir()``); a style's name
in a folder is its file name without ``.json``.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ..errors import StyleError
from .gaussian import LOG_RATIO, SIMPLEX_TOLERANCE, STYLE_FORMAT_VERSION, WEIGHT_FLOOR, Style, is_clip_entry, style_from_parts

STYLE_FORMAT = "choreo-style"  # the "format" field of every style file


# ----------------------------------------------------------------------------------------------------
# Style files
# ----------------------------------------------------------------------------------------------------


def _style_to_dict(style: Style) -> dict[str, Any]:
    """:meth:`Style.to_dict`."""
    return {
        "format": STYLE_FORMAT,
        "format_version": int(style.format_version),
        "name": style.name,
        "description": style.description,
        "model_fingerprint": style.model_fingerprint,
        "heads": int(style.heads),
        "prototypes": int(style.prototypes),
        "log_ratio": LOG_RATIO,
        "weight_floor": WEIGHT_FLOOR,
        "n_windows": int(style.n_windows),
        "clips": [{"name": c["name"], "sha256": c["sha256"]} for c in style.clips],  # no local paths in a shared file
        **({"moves": [_encode_moves(m) for m in style.moves]} if style.moves else {}),
        "mean_attention": np.asarray(style.mean_attention, dtype=np.float64).tolist(),
        "mean_embedding": None
        if style.mean_embedding is None
        else np.asarray(style.mean_embedding, dtype=np.float64).tolist(),
        "mean": np.asarray(style.mean, dtype=np.float64).tolist(),
        "cov": np.asarray(style.cov, dtype=np.float64).tolist(),
        "fit_info": style.fit_info,
    }


def _read_style_file(path: str | os.PathLike) -> Style:
    """:meth:`Style.load`."""
    path = Path(path)
    if path.is_dir():
        raise StyleError(f"{path}: is a folder, expected a style .json file")
    if path.exists():
        from ..inputs import check_file

        check_file(path, StyleError, max_bytes=64 * 1024 * 1024, what="style file")  # no FIFO, no 10-GB "style"
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StyleError(f"{path}: no such style file") from None
    except UnicodeDecodeError:
        raise StyleError(f"{path}: not a style file (binary, not JSON text)") from None
    except OSError as exc:
        raise StyleError(f"{path}: cannot read style file ({exc.strerror or exc})") from None
    if not text.strip():
        raise StyleError(f"{path}: empty style file (refit it with choreo fit-style)")
    try:
        data = json.loads(text)
    except RecursionError:
        raise StyleError(f"{path}: malformed style file (nested too deeply to be one); refit it with choreo fit-style") from None
    except json.JSONDecodeError as exc:
        raise StyleError(
            f"{path}: malformed or truncated style file (invalid JSON at line {exc.lineno} column {exc.colno}: "
            f"{exc.msg}); refit it with choreo fit-style"
        ) from None
    return _style_from_dict(data, str(path))


def _fail(source: str, reason: str) -> StyleError:
    return StyleError(f"{source}: {reason}")


def _number_array(data: dict, key: str, shape: tuple[int, ...], source: str) -> np.ndarray:
    try:
        array = np.asarray(data[key], dtype=np.float64)
    except (TypeError, ValueError):
        raise _fail(source, f"malformed style file: '{key}' must be numbers of shape {shape}") from None
    if array.shape != shape:
        raise _fail(source, f"malformed style file: '{key}' has shape {array.shape}, expected {shape}")
    if not np.isfinite(array).all():
        raise _fail(source, f"malformed style file: '{key}' holds NaN or infinite values")
    return array


def _style_from_dict(data: Any, source: str) -> Style:
    if not isinstance(data, dict):
        raise _fail(source, f"not a choreo style file (expected a JSON object with \"format\": \"{STYLE_FORMAT}\")")
    if data.get("format") != STYLE_FORMAT:
        found = data.get("format")
        what = "no 'format' field" if found is None else f"format is {found!r}"
        raise _fail(source, f"not a choreo style file ({what}, expected {STYLE_FORMAT!r})")
    version = data.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise _fail(source, f"malformed style file: 'format_version' is {version!r}, expected an integer")
    if version > STYLE_FORMAT_VERSION:
        raise _fail(
            source,
            f"style file format version {version} is newer than this choreo reads ({STYLE_FORMAT_VERSION}); "
            "upgrade choreo",
        )
    if version < STYLE_FORMAT_VERSION:
        raise _fail(
            source,
            f"style file format version {version} is older than this choreo reads ({STYLE_FORMAT_VERSION}); "
            "refit it with choreo fit-style",
        )
    missing = [
        key
        for key in ("name", "model_fingerprint", "heads", "prototypes", "n_windows", "mean", "cov", "mean_attention")
        if key not in data
    ]
    if missing:
        raise _fail(source, f"malformed style file: missing {', '.join(repr(k) for k in missing)}")
    if data.get("log_ratio", LOG_RATIO) != LOG_RATIO:
        raise _fail(source, f"unsupported log-ratio transform {data.get('log_ratio')!r} (expected {LOG_RATIO!r})")

    def positive_int(key: str, minimum: int) -> int:
        value = data[key]
        if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
            raise _fail(source, f"malformed style file: '{key}' is {value!r}, expected an integer >= {minimum}")
        return value

    heads, prototypes = positive_int("heads", 1), positive_int("prototypes", 2)
    n_windows = positive_int("n_windows", 1)
    for key in ("name", "model_fingerprint"):
        if not isinstance(data[key], str) or not data[key]:
            raise _fail(source, f"malformed style file: '{key}' must be a non-empty string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise _fail(source, "malformed style file: 'description' must be a string")
    dim = heads * (prototypes - 1)
    mean = _number_array(data, "mean", (dim,), source)
    cov = _number_array(data, "cov", (dim, dim), source)
    if not np.allclose(cov, cov.T, rtol=1e-9, atol=1e-12):
        raise _fail(source, "malformed style file: 'cov' is not symmetric")
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        reason = "malformed style file: 'cov' is not positive definite (refit it with choreo fit-style)"
        raise _fail(source, reason) from None
    mean_attention = _number_array(data, "mean_attention", (heads, prototypes), source)
    if (mean_attention < 0).any() or np.abs(mean_attention.sum(axis=-1) - 1).max() > SIMPLEX_TOLERANCE:
        raise _fail(source, "malformed style file: 'mean_attention' rows are not on the simplex")
    mean_embedding = data.get("mean_embedding")
    if mean_embedding is not None:
        try:
            mean_embedding = np.asarray(mean_embedding, dtype=np.float64)
        except (TypeError, ValueError):
            raise _fail(source, "malformed style file: 'mean_embedding' must be a list of numbers or null") from None
        if mean_embedding.ndim != 1 or not np.isfinite(mean_embedding).all():
            raise _fail(source, "malformed style file: 'mean_embedding' must be a list of finite numbers or null")
    clips = data.get("clips", [])
    if not isinstance(clips, list) or not all(is_clip_entry(c) for c in clips):
        raise _fail(source, "malformed style file: 'clips' must be a list of {\"name\", \"sha256\"} objects")
    fit_info = data.get("fit_info", {})
    if not isinstance(fit_info, dict):
        raise _fail(source, "malformed style file: 'fit_info' must be an object")
    moves = data.get("moves", [])
    if not isinstance(moves, list):
        raise _fail(source, "malformed style file: 'moves' must be a list")
    moves = _decode_moves(moves, source)
    return style_from_parts(data["name"], mean, cov, mean_attention, mean_embedding, n_windows, clips, data["model_fingerprint"],
                            description, fit_info, format_version=version, moves=moves)  # fmt: skip


MAX_MOVE_FRAMES = 30 * 60 * 30  # 30 minutes at 30 fps: what a style file's moves may expand to, in all


def _b64(array: np.ndarray) -> str:
    import base64

    return base64.b64encode(np.ascontiguousarray(array, dtype="<f2").tobytes()).decode("ascii")


def _encode_moves(move: dict) -> dict:
    """A style's own clip, as its file carries it: model-space poses and travel in float16 (base64), its beats."""
    poses = np.asarray(move["poses"], np.float32)
    out = {"name": str(move["name"]), "sha256": str(move.get("sha256", "")), "frames": int(len(poses)),
           "poses": _b64(poses), "travel": _b64(np.asarray(move["travel"], np.float32))}
    if move.get("beats") is not None:
        out["beats"] = np.round(np.asarray(move["beats"], np.float64), 4).tolist()
    return out


def _decode_moves(entries: list, source: str) -> list[dict]:
    """The moves of a style file, checked: shapes, finite values, and at most MAX_MOVE_FRAMES frames in all."""
    import base64
    import binascii

    out, total = [], 0
    for entry in entries:
        if not (isinstance(entry, dict) and isinstance(entry.get("name"), str) and isinstance(entry.get("frames"), int)
                and isinstance(entry.get("poses"), str) and isinstance(entry.get("travel"), str)):
            raise _fail(source, "malformed style file: each of 'moves' needs name, frames, poses and travel")
        frames = entry["frames"]
        total += max(frames, 0)
        if frames < 1 or total > MAX_MOVE_FRAMES:
            raise _fail(source, f"malformed style file: its moves hold {total} frames (at most {MAX_MOVE_FRAMES})")
        try:
            poses, travel = base64.b64decode(entry["poses"], validate=True), base64.b64decode(entry["travel"], validate=True)
        except (binascii.Error, ValueError):
            raise _fail(source, f"malformed style file: the moves of {entry['name']!r} are not base64") from None
        if len(poses) != frames * 42 * 2 or len(travel) != frames * 2 * 2:
            raise _fail(source, f"malformed style file: the moves of {entry['name']!r} do not hold {frames} frames")
        poses = np.frombuffer(poses, "<f2").astype(np.float32).reshape(frames, 21, 2)
        travel = np.frombuffer(travel, "<f2").astype(np.float32).reshape(frames, 2)
        if not (np.isfinite(poses).all() and np.isfinite(travel).all()):
            raise _fail(source, f"malformed style file: the moves of {entry['name']!r} hold NaN or infinite values")
        beats = entry.get("beats")
        if beats is not None:
            try:
                beats = np.asarray(beats, np.float64)
            except (TypeError, ValueError):
                raise _fail(source, f"malformed style file: the beats of {entry['name']!r} must be numbers") from None
            if beats.ndim != 1 or not np.isfinite(beats).all() or len(beats) > frames:
                raise _fail(source, f"malformed style file: the beats of {entry['name']!r} must be a list of finite numbers")
        out.append({"name": entry["name"], "sha256": str(entry.get("sha256", "")), "poses": poses, "travel": travel, "beats": beats})
    return out


def check_model(style: Style, fingerprint, path: str | os.PathLike | None = None) -> None:
    """Refuse a style fitted with another style encoder (its attention weights mean nothing to this one).

    ``fingerprint``: the encoder's fingerprint, or a collection of the fingerprints a model accepts
    (``Generator.style_fingerprints``: the encoder's and, for GenDance, its legacy whole-model one)."""
    accepted = {fingerprint} if isinstance(fingerprint, str) else set(fingerprint)
    if style.model_fingerprint not in accepted:
        fingerprint = fingerprint if isinstance(fingerprint, str) else sorted(accepted)[0]
        where = str(path) if path is not None else f"style '{style.name}'"
        raise StyleError(
            f"{where}: style '{style.name}' belongs to another model (fingerprint {style.model_fingerprint[:12]}, "
            f"this model is {str(fingerprint)[:12]}); refit it with choreo fit-style using this model"
        )


# ----------------------------------------------------------------------------------------------------
# Style folders
# ----------------------------------------------------------------------------------------------------


def user_style_dir() -> Path:
    """The user's style folder: ``$CHOREO_STYLE_DIR``, else ``$XDG_CONFIG_HOME/choreo/styles``, else
    ``~/.config/choreo/styles``. It need not exist yet."""
    explicit = os.environ.get("CHOREO_STYLE_DIR")
    if explicit:
        return Path(explicit).expanduser()
    config = os.environ.get("XDG_CONFIG_HOME")
    base = Path(config).expanduser() if config else Path.home() / ".config"
    return base / "choreo" / "styles"


_FINGERPRINT = re.compile(r"[0-9A-Za-z_-]{1,64}")  # what may name a model's style folder


def model_style_dir(fingerprint: str, root: str | os.PathLike | None = None) -> Path:
    """Your styles for the model whose style encoder has this fingerprint: ``<user_style_dir()>/<fingerprint>``
    (``choreo fit-style`` writes there). The fingerprint, not the model's name: a model named by its registry
    name or by its file finds the same styles, and so does another model with the same style encoder."""
    if not isinstance(fingerprint, str) or not _FINGERPRINT.fullmatch(fingerprint):
        raise StyleError(f"model fingerprint {fingerprint!r} cannot name a style folder")
    return Path(root if root is not None else user_style_dir()) / fingerprint


def user_model_dirs(root: str | os.PathLike | None = None) -> list[Path]:
    """The per-model folders under your style folder (every model's), sorted."""
    root = Path(root if root is not None else user_style_dir())
    if not root.is_dir():
        return []
    return sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".") and _FINGERPRINT.fullmatch(p.name))


def legacy_user_styles(root: str | os.PathLike | None = None) -> list[tuple[str, Path]]:
    """``[(name, path)]`` of the style files directly in your style folder, from before one folder per model."""
    return list_styles([Path(root if root is not None else user_style_dir())])


def migrate_user_styles(root: str | os.PathLike | None = None) -> tuple[list[tuple[Path, Path]], list[tuple[Path, str]]]:
    """Move each style file directly in your style folder into its model's folder (by the fingerprint the
    file names), under the same file name. Nothing is overwritten or lost: a file whose place is taken by
    another file is left where it is (a byte-identical copy there: the old one is removed), as is a file
    that cannot be read. Returns ``(moved [(old, new)], left [(path, why)])``."""
    moved, left = [], []
    for _, path in legacy_user_styles(root):
        try:
            style = Style.load(path)
            target = model_style_dir(style.model_fingerprint, path.parent) / path.name
        except StyleError as exc:
            left.append((path, str(exc)))
            continue
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            if target.exists():
                if target.read_bytes() == path.read_bytes():
                    path.unlink()
                    moved.append((path, target))
                else:
                    left.append((path, f"{target} is another file of that name: rename one of them"))
                continue
            try:
                os.link(path, target)  # never replaces a file that appeared meanwhile
            except FileExistsError:
                left.append((path, f"{target} appeared meanwhile: run it again"))
                continue
            except OSError:  # no hard links here (some file systems): a rename, the target just checked absent
                os.rename(path, target)
            else:
                path.unlink()
            moved.append((path, target))
        except OSError as exc:
            left.append((path, f"cannot move it ({exc.strerror or exc})"))
    return moved, left


def shipped_style_dir() -> Path | None:
    """The folder of the styles shipped with choreo (the ``models/`` package), or None if absent."""
    import importlib.util

    try:
        spec = importlib.util.find_spec("choreo.models")
    except (ImportError, ValueError):
        return None
    locations = list(spec.submodule_search_locations or []) if spec else []
    return Path(locations[0]) if locations else None


def default_style_dirs() -> list[Path]:
    """The folders searched for style names, in order: the user's first (so a user's style of the same
    name shadows a shipped one), then the shipped one."""
    dirs = [user_style_dir()]
    shipped = shipped_style_dir()
    if shipped is not None:
        dirs.append(shipped)
    return dirs


def _is_style_candidate(path: Path) -> bool:
    """A ``.json`` that is a style file, or that cannot be parsed at all (so a broken style still shows up
    and fails with its own message); valid JSON of another kind (a model config, a registry) is skipped."""
    if not path.is_file():
        return False
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError):
        return False
    except (json.JSONDecodeError, RecursionError):
        return True
    return isinstance(data, dict) and data.get("format") == STYLE_FORMAT


def list_styles(dirs: Iterable[str | os.PathLike] | None = None) -> list[tuple[str, Path]]:
    """``[(name, path)]`` of the style files in ``dirs`` (default :func:`default_style_dirs`), sorted by
    name. A name is the file name without ``.json``; when several folders hold the same name, the
    earlier folder wins. Missing folders are skipped; hidden files (e.g. half-written temp files) too."""
    found: dict[str, Path] = {}
    for folder in default_style_dirs() if dirs is None else dirs:
        folder = Path(folder)
        if not folder.is_dir():
            continue
        for path in sorted(folder.glob("*.json")):
            if path.name.startswith(".") or not path.is_file() or path.stem in found:
                continue
            if _is_style_candidate(path):
                found[path.stem] = path
    return sorted(found.items())


def style_key(name: str) -> str:
    """A style name as compared loosely: case, '-', '_', '.' and spaces ignored ("Hip-Hop" ~ "hiphop")."""
    return "".join(ch for ch in str(name).casefold() if ch not in "-_. ")


def suggest_style(name: str, known: Iterable[str]) -> str | None:
    """The known style name nearest to ``name`` (for "did you mean"), or None when none is near."""
    import difflib

    keys = {style_key(k): k for k in known}
    near = difflib.get_close_matches(style_key(name), list(keys), n=1, cutoff=0.6)
    return keys[near[0]] if near else None


def resolve_style(name_or_path: str | os.PathLike, dirs: Iterable[str | os.PathLike] | None = None) -> Path:
    """A style name (looked up in ``dirs``) or a path to a style ``.json`` -> the file's path.

    Anything ending in ``.json`` or containing a path separator is a path and must exist; a bare name
    is looked up in the folders first, then as a file; an unknown name -> StyleError listing the known
    ones and the folders searched.
    """
    text = str(name_or_path)
    dirs = default_style_dirs() if dirs is None else [Path(d) for d in dirs]
    looks_like_path = isinstance(name_or_path, os.PathLike) or text.endswith(".json") or os.sep in text or "/" in text
    if looks_like_path:
        path = Path(text).expanduser()
        if not path.is_file():
            raise StyleError(f"{path}: no such style file")
        return path
    styles = dict(list_styles(dirs))
    if text in styles:
        return styles[text]
    loose = [name for name in styles if style_key(name) == style_key(text)]
    if len(loose) == 1:  # "Hip-Hop", "hip_hop", "HIPHOP" -> hiphop
        return styles[loose[0]]
    if Path(text).is_file():
        return Path(text)
    folders = ", ".join(str(d) for d in dirs) or "(none)"
    if styles:
        near = suggest_style(text, styles)
        hint = f"did you mean '{near}'? " if near else ""
        raise StyleError(f"unknown style '{text}' ({hint}available: {', '.join(sorted(styles))}; searched {folders})")
    raise StyleError(f"unknown style '{text}': no styles found in {folders} (fit one with choreo fit-style)")


def load_style(
    name_or_path: str | os.PathLike,
    dirs: Iterable[str | os.PathLike] | None = None,
    model_fingerprint: str | None = None,
) -> Style:
    """Resolve, load and (when ``model_fingerprint`` is given) check a style in one call."""
    path = resolve_style(name_or_path, dirs)
    style = Style.load(path)
    if model_fingerprint is not None:
        check_model(style, model_fingerprint, path)
    return style


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes (for the ``clips`` list of a style)."""
    from ..io_utils import sha256_file

    try:
        return sha256_file(path)
    except OSError as exc:
        raise StyleError(f"{path}: cannot read to hash it ({exc.strerror or exc})") from None
