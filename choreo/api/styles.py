"""Styles: find one by name, file or mix; fit one from coach clips (:func:`fit_style`); sample it."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Optional, Sequence, Union

import numpy as np

from ..errors import ChoreoError, StyleError
from .models import Progress, accepted_fingerprints, as_model, model_styles_dir

if TYPE_CHECKING:  # pragma: no cover
    from ..styles import Style

StyleSpec = Union[str, os.PathLike, "Style", Sequence[tuple[str, float]]]

MAX_SAMPLES = 100_000  # most style samples drawn in one call (1e8 would need tens of GB)


def style_dirs(model=None) -> list[Path]:
    """Where style names are looked up, in order: your styles for this model (``<your style folder>/<its
    fingerprint>/``, where ``choreo fit-style`` writes), your style folder itself (styles fitted before there
    was a folder per model: still read; ``choreo styles --migrate`` moves them), then the model's shipped ones.

    ``model``: a loaded model; or a model's name or path, then nothing is loaded (see
    :func:`model_styles_dir`) and your folders of every model are searched, enough to tell that a name exists
    (a loaded model reads only its own); None: your folders only."""
    from ..styles import model_style_dir, user_model_dirs, user_style_dir

    if model is None or isinstance(model, (str, os.PathLike)):
        dirs = user_model_dirs()
    else:
        own = getattr(model, "fingerprint", None)
        fingerprints = ([own] if own else []) + sorted(set(accepted_fingerprints(model)) - {own})
        dirs = [model_style_dir(fp) for fp in fingerprints]
    dirs.append(user_style_dir())
    if isinstance(model, (str, os.PathLike)):
        dirs.append(model_styles_dir(model))
    elif model is not None and getattr(model, "choreo_styles_dir", None) is not None:
        dirs.append(Path(model.choreo_styles_dir))
    return dirs


def usable_styles(model) -> list[tuple[str, Path]]:
    """``[(name, path)]`` of the styles a loaded model can dance, as ``--style NAME`` reads them (your own
    first), sorted by name: a style file fitted for another model, or one that cannot be read, is passed over."""
    from ..styles import list_styles

    found: dict[str, Path] = {}
    for folder in style_dirs(model):
        for name, path in list_styles([folder]):
            if name not in found and _belongs(path, model):
                found[name] = path
    return sorted(found.items())


def _belongs(path, model) -> bool:
    from ..styles import Style

    try:
        return Style.load(path).model_fingerprint in accepted_fingerprints(model)
    except ChoreoError:
        return False


def _resolve(text: str, model) -> Path:
    """A style name or file -> its path, for ``model``: a bare name is looked up folder by folder (yours first)
    and a file fitted for another model is passed over for a later one of that name (your old shared folder's
    ``locking.json`` of another model does not hide the shipped ``locking``); when every file of that name is
    another model's, the first is returned (and refused by the model check, with its reason)."""
    from ..styles import resolve_style

    dirs = style_dirs(model)
    loaded = model is not None and not isinstance(model, (str, os.PathLike))
    if not loaded or text.endswith(".json") or "/" in text or os.sep in text:
        return resolve_style(text, dirs)
    first = None
    for folder in dirs:
        try:
            path = resolve_style(text, [folder])
        except StyleError:
            continue
        if Path(path).parent != Path(folder):  # not in that folder (a file of that name in the current one)
            continue
        if _belongs(path, model):
            return path
        first = first or path
    return first if first is not None else resolve_style(text, dirs)


def _other_models_style(name: str, model) -> Optional[Path]:
    """Your style file ``name`` fitted for another model (in another model's folder), if there is one."""
    from ..styles import list_styles, user_model_dirs
    from ..styles.store import style_key

    mine = {str(d) for d in style_dirs(model)}
    for folder in user_model_dirs():
        if str(folder) not in mine:
            for found, path in list_styles([folder]):
                if style_key(found) == style_key(name):
                    return path
    return None


def load_style(spec: StyleSpec, model=None):
    """A style name, a style file, a :class:`~choreo.styles.Style`, or a mix ``[(name, weight), ...]``.

    With ``model`` given, the style must belong to it (same fingerprint).
    """
    from ..styles import Style, check_model, mix, parse_mix

    if isinstance(spec, Style):
        style = spec
    elif isinstance(spec, (list, tuple)):
        style = mix([load_style(name, model) for name, _ in spec], [w for _, w in spec])
    else:
        text = str(spec)
        if is_mix(text):  # "popping=0.7,locking=0.3"
            return load_style(parse_mix(text), model)
        try:
            path = _resolve(text, model)
        except StyleError:
            other = None if model is None or isinstance(model, (str, os.PathLike)) else _other_models_style(text, model)
            if other is None:
                raise
            raise StyleError(f"style '{text}' is fitted for another model ({other}); fit it for this one: "
                             f"choreo fit-style CLIPS --name {text} --model {getattr(model, 'choreo_source', 'MODEL')}") from None
        style = Style.load(path)
        if model is not None:
            check_model(style, accepted_fingerprints(model), path)
            dim = None if isinstance(model, (str, os.PathLike)) else getattr(getattr(model, "style_encoder", None), "embedding_dim", None)
            if dim and style.mean_embedding is not None and len(style.mean_embedding) != dim:
                raise StyleError(f"{path}: malformed style file: 'mean_embedding' has {len(style.mean_embedding)} values, "
                                 f"this model's style embeddings have {dim}")
    if model is not None and not isinstance(spec, (str, os.PathLike)):
        check_model(style, accepted_fingerprints(model))
    return style


def canonical_style(spec: StyleSpec, model=None) -> StyleSpec:
    """``spec`` with each style *name* spelt as its file is ("Hip-Hop" -> "hiphop"), so file names and the
    .json say the style's own name; files, Style objects and unknown names are returned as they are."""
    from ..styles import Style, parse_mix

    if isinstance(spec, Style) or isinstance(spec, os.PathLike):
        return spec
    if isinstance(spec, (list, tuple)):
        return [(canonical_style(name, model), w) for name, w in spec]
    text = str(spec)
    if is_mix(text):
        return canonical_style(parse_mix(text), model)
    if text.endswith(".json") or "/" in text or os.sep in text:
        return spec
    try:
        path = _resolve(text, model)
    except ChoreoError:
        return spec
    return text if Path(text) == Path(path) else path.stem


def style_sources(spec: StyleSpec, model=None) -> list[dict]:
    """The style files a spec reads: ``[{"name", "path", "sha256"}]`` (one per part of a mix; none for a
    Style object), so a dance's .json says exactly which file was used when a name is in two folders."""
    from ..io_utils import sha256_file
    from ..styles import Style, parse_mix

    if isinstance(spec, Style):
        return []
    if isinstance(spec, (list, tuple)):
        return [source for name, _ in spec for source in style_sources(name, model)]
    text = str(spec)
    if is_mix(text):
        return style_sources(parse_mix(text), model)
    path = _resolve(text, model)
    return [{"name": text, "path": str(Path(path).resolve()), "sha256": sha256_file(path)}]


def is_mix(text: str) -> bool:
    """``"popping=0.7,locking=0.3"`` rather than a style name or file (a file name may hold a '=')."""
    return "=" in text and not Path(text).is_file()


def check_seed(seed) -> None:
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ChoreoError(f"--seed must be a whole number >= 0, got {seed!r}")


def motion_windows(poses: np.ndarray, window: int, hop: Optional[int] = None) -> np.ndarray:
    """Half-overlapping (or ``hop``) windows of a model-space dance ``(T, 21, 2)`` -> ``(N, window, 21, 2)``
    (``choreo.metrics.cut_windows``, the one window cutter; a dance shorter than a window gives none)."""
    from ..metrics import cut_windows

    windows = cut_windows(poses, window, hop or max(1, window // 2), keep_short=False)
    if not windows:
        return np.zeros((0, window) + poses.shape[1:], dtype=np.float32)
    return np.stack(windows).astype(np.float32)


def read_clips(inputs: Iterable[Union[str, os.PathLike]], progress: Progress = None, *, layout: Optional[str] = None,
               source_fps: Optional[float] = None, trim_start: Optional[float] = None, trim_end: Optional[float] = None,
               person=None):
    """Every coach clip under ``inputs`` (files, videos or folders) -> list of (path, Motion) and failures.

    ``layout`` and ``source_fps``: the joint order and frame rate of clips that do not store them (.npy,
    OpenPose), as ``choreo extract``'s and ``render``'s ``--layout`` / ``--source-fps``. A BVH's calibration
    T-pose is trimmed; ``trim_start``/``trim_end`` (seconds) override that, for every clip. ``person``: the
    dancer of each video (default: the largest and most central; N: the N-th from the left); a video's
    poses are extracted once and cached by its content hash."""
    from ..motion_io import find_motion_inputs, read_motion, without_extracted_sources

    paths: list[Path] = []
    failures: list[tuple[str, str]] = []
    for item in inputs:
        try:
            paths.extend(find_motion_inputs(Path(item)))
        except ChoreoError as exc:
            failures.append((str(item), str(exc)))
    paths = list(dict.fromkeys(without_extracted_sources(paths)))  # `coach/*` as `coach/`: each dance once
    clips = []
    for i, path in enumerate(paths):
        try:
            clips.append((path, read_motion(path, layout=layout, fps=source_fps, trim_start=trim_start, trim_end=trim_end,
                                            person=person)))
        except ChoreoError as exc:
            failures.append((str(path), str(exc)))
        if progress:
            progress(i + 1, len(paths))
    return clips, failures


def fit_style(
    inputs: Iterable[Union[str, os.PathLike]],
    name: str,
    model="default",
    description: str = "",
    progress: Progress = None,
    *,
    layout: Optional[str] = None,
    source_fps: Optional[float] = None,
    trim_start: Optional[float] = None,
    trim_end: Optional[float] = None,
    person=None,
    moves: bool = True,
):
    """Fit a style from coach clips (or dance videos: ``person`` picks the dancer): the Gaussian of the style learner's attention weights (paper 5.4).

    Each clip is normalised to model space, cut into the style learner's windows (half overlap),
    and every window's attention weights (4 heads x 10 prototypes) are collected.
    ``moves``: the style carries its clips' motion (model-space poses and travel in float16, and beats), which
    the motion-graph family dances, so the style file needs nothing else (a moved or deleted video changes
    nothing); ``fit_info["distinct_seconds"]`` says how much distinct material that is.
    Returns ``(style, failures)``: unreadable clips are skipped and reported, not fatal.
    """
    from ..io_utils import clip_hash
    from ..skeleton import normalize
    from ..styles import fit_style as _fit

    model = as_model(model)
    inputs = list(inputs)
    clips, failures = read_clips(inputs, progress, layout=layout, source_fps=source_fps, trim_start=trim_start,
                                 trim_end=trim_end, person=person)
    windows, used, carried = [], [], []
    for path, motion in clips:
        poses, params = normalize(motion.poses)
        w = motion_windows(poses, model.window_frames)
        if len(w) == 0:
            failures.append((str(path), f"shorter than one style window ({model.window_frames} frames)"))
            continue
        windows.append(w)
        sha = clip_hash(path)
        used.append({"name": motion.name, "sha256": sha, "path": str(Path(path).resolve()), "windows": int(len(w))})
        root = np.asarray(params.root_trajectory, np.float64)
        half = lambda x: np.asarray(x, np.float32).astype(np.float16).astype(np.float32)  # noqa: E731 - as the file stores it
        carried.append({"name": motion.name, "sha256": sha, "poses": half(poses), "travel": half((root - root[:1]) / params.scale),
                        "beats": None if motion.beat_times is None else np.asarray(motion.beat_times, np.float64)})
    if not windows:
        reason = "; ".join(r if r.startswith(f"{n}: ") else f"{n}: {r}" for n, r in failures[:3]) or ("no coach clips found in " + ", ".join(str(p) for p in inputs[:3]) + (" ..." if len(inputs) > 3 else ""))
        raise StyleError(f"no usable coach clip for style {name!r} ({reason})")
    all_windows = np.concatenate(windows)
    attention, embeddings = model.style_attention(all_windows)
    style = _fit(
        attention,
        name=name,
        model_fingerprint=model.fingerprint,
        embeddings=embeddings,
        clips=used,
        description=description or f"fitted from {len(used)} clip(s), {len(all_windows)} windows",
    )
    if moves:
        from ..generators.graph.build import distinct_seconds

        style.moves = carried
        style.fit_info["distinct_seconds"] = round(distinct_seconds([(m["poses"], m["beats"]) for m in carried]), 1)
    return style, failures


def sample_style(style: StyleSpec, n: int, model="default", seed: Optional[int] = None, spread: float = 1.0):
    """Draw ``n`` attention-weight samples ``(n, H, P)`` from a style and the embeddings ``(n, D)`` they give."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_SAMPLES:
        raise StyleError(f"the number of samples must be a whole number from 1 to {MAX_SAMPLES}, got {n!r}")
    check_seed(seed)
    model = as_model(model)
    style = load_style(style, model)
    rng = np.random.default_rng(seed)
    attention = style.sample(n, rng, spread=spread)
    return attention, model.embed_from_attention(attention)


def style_label(spec: StyleSpec) -> str:
    """A short name for file names: "locking", "popping70-locking30", or the style file's stem."""
    from ..styles import Style, parse_mix

    if isinstance(spec, Style):
        return spec.name.replace("/", "-").replace(os.sep, "-")
    if isinstance(spec, (list, tuple)):
        total = sum(w for _, w in spec) or 1.0
        return "-".join(f"{style_label(n)}{round(100 * w / total)}" for n, w in spec)
    text = str(spec)
    if is_mix(text):
        return style_label(parse_mix(text))
    if isinstance(spec, os.PathLike) or text.endswith(".json") or "/" in text or os.sep in text:
        return Path(text).name[: -len(".json")] if text.endswith(".json") else Path(text).name  # a file: its stem
    return text
