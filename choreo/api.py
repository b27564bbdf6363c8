"""The Python API under the CLI: load a model, fit and sample styles, generate and render dances.

    import choreo
    model = choreo.load_model()                      # the shipped default (sha256-checked)
    dance = choreo.generate("song.mp3", style="locking", model=model, seed=7)
    dance.save("song.locking.npy")                   # poses (T, 21, 2) + a JSON sidecar
    choreo.render(dance, "song.locking.mp4", music="song.mp3")

Every function raises :class:`choreo.ChoreoError` (with a one-line message) for bad input and prints
nothing; long work reports through an optional ``progress(done, total)`` callback.
"""

from __future__ import annotations

import json
import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Optional, Sequence, Union

import numpy as np

from . import __version__
from .errors import AudioError, ChoreoError, ModelError, MotionError, OutputError, StyleError

Progress = Optional[Callable[[int, int], None]]
StyleSpec = Union[str, os.PathLike, "Style", Sequence[tuple[str, float]]]  # noqa: F821

DANCE_FORMAT_VERSION = 1
MUSIC_SUFFIX = ".music.npz"
MAX_SAMPLES = 100_000  # most style samples drawn in one call (1e8 would need tens of GB)
FROZEN_SPEED = 0.05  # torso lengths per second: a mean joint speed below this is standing still
FROZEN_WARNING = 0.10  # `choreo generate` warns when a dance stands still for more than this share


# --------------------------------------------------------------------------------------------- models


def load_model(name_or_path: Union[str, os.PathLike] = "default"):
    """A shipped model by registry name (``"default"``) or a ``.pt`` file / training run folder.

    The checkpoint is loaded with ``torch.load(weights_only=True)`` and rebuilt from the config stored
    inside it; a shipped file whose sha256 does not match the registry is refused.
    """
    from .generators import load_generator
    from .registry import resolve_model

    path, entry = resolve_model(name_or_path)
    model = load_generator(path)
    model.choreo_source = entry.name if entry else str(path)
    model.choreo_styles_dir = _styles_dir(path, entry)
    return model


def _styles_dir(path, entry) -> Path:
    return entry.styles_dir if entry else Path(path).parent / "styles"


def model_styles_dir(name_or_path: Union[str, os.PathLike] = "default") -> Path:
    """The folder of a model's shipped styles, without loading the model (no torch): what
    :func:`load_model` sets as ``choreo_styles_dir``. An unknown model is a ModelError, as there."""
    from .registry import resolve_model

    return _styles_dir(*resolve_model(name_or_path))


def _as_model(model):
    return load_model(model) if isinstance(model, (str, os.PathLike)) else model


def accepted_fingerprints(model) -> frozenset:
    """The style-file fingerprints a model reads: its style encoder's (and legacy ones, where it has them)."""
    return frozenset(getattr(model, "style_fingerprints", None) or {model.fingerprint})


# --------------------------------------------------------------------------------------------- styles


def style_dirs(model=None) -> list[Path]:
    """Where style names are looked up: your style folder first (your own fit wins), then the model's.

    ``model``: a loaded model, or a model's name or path (then nothing is loaded: see :func:`model_styles_dir`)."""
    from .styles import user_style_dir

    dirs = [user_style_dir()]
    if isinstance(model, (str, os.PathLike)):
        dirs.append(model_styles_dir(model))
    elif model is not None and getattr(model, "choreo_styles_dir", None) is not None:
        dirs.append(Path(model.choreo_styles_dir))
    return dirs


def load_style(spec: StyleSpec, model=None):
    """A style name, a style file, a :class:`~choreo.styles.Style`, or a mix ``[(name, weight), ...]``.

    With ``model`` given, the style must belong to it (same fingerprint).
    """
    from .styles import Style, check_model, mix, parse_mix, resolve_style

    if isinstance(spec, Style):
        style = spec
    elif isinstance(spec, (list, tuple)):
        style = mix([load_style(name, model) for name, _ in spec], [w for _, w in spec])
    else:
        text = str(spec)
        if _is_mix(text):  # "popping=0.7,locking=0.3"
            return load_style(parse_mix(text), model)
        path = resolve_style(text, style_dirs(model))
        style = Style.load(path)
        if model is not None:
            check_model(style, accepted_fingerprints(model), path)
    if model is not None and not isinstance(spec, (str, os.PathLike)):
        check_model(style, accepted_fingerprints(model))
    return style


def canonical_style(spec: StyleSpec, model=None) -> StyleSpec:
    """``spec`` with each style *name* spelt as its file is ("Hip-Hop" -> "hiphop"), so file names and the
    .json say the style's own name; files, Style objects and unknown names are returned as they are."""
    from .styles import Style, parse_mix, resolve_style

    if isinstance(spec, Style) or isinstance(spec, os.PathLike):
        return spec
    if isinstance(spec, (list, tuple)):
        return [(canonical_style(name, model), w) for name, w in spec]
    text = str(spec)
    if _is_mix(text):
        return canonical_style(parse_mix(text), model)
    if text.endswith(".json") or "/" in text or os.sep in text:
        return spec
    try:
        path = resolve_style(text, style_dirs(model))
    except ChoreoError:
        return spec
    return text if Path(text) == Path(path) else path.stem


def style_sources(spec: StyleSpec, model=None) -> list[dict]:
    """The style files a spec reads: ``[{"name", "path", "sha256"}]`` (one per part of a mix; none for a
    Style object), so a dance's .json says exactly which file was used when a name is in two folders."""
    from .io_utils import sha256_file
    from .styles import Style, parse_mix, resolve_style

    if isinstance(spec, Style):
        return []
    if isinstance(spec, (list, tuple)):
        return [source for name, _ in spec for source in style_sources(name, model)]
    text = str(spec)
    if _is_mix(text):
        return style_sources(parse_mix(text), model)
    path = resolve_style(text, style_dirs(model))
    return [{"name": text, "path": str(Path(path).resolve()), "sha256": sha256_file(path)}]


def song_seed(seed: int, song: Union[str, os.PathLike]) -> int:
    """The seed of one song of a batch: from ``seed`` and the song's file name (without its extension or
    ``.music.npz``), so each song of ``generate a.wav b.wav --seed 7`` gets its own style sample and start
    pose, two copies of a song under two names get two dances, and the same name gets the same one."""
    import hashlib

    name = Path(song).name
    stem = name[: -len(MUSIC_SUFFIX)] if name.endswith(MUSIC_SUFFIX) else Path(name).stem
    digest = hashlib.sha256(f"{int(seed)}:{stem}".encode("utf-8")).digest()
    return int.from_bytes(digest[:4], "big") & 0x7FFFFFFF


def _is_mix(text: str) -> bool:
    """``"popping=0.7,locking=0.3"`` rather than a style name or file (a file name may hold a '=')."""
    return "=" in text and not Path(text).is_file()


def _check_seed(seed) -> None:
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ChoreoError(f"--seed must be a whole number >= 0, got {seed!r}")


def motion_windows(poses: np.ndarray, window: int, hop: Optional[int] = None) -> np.ndarray:
    """Half-overlapping (or ``hop``) windows of a model-space dance ``(T, 21, 2)`` -> ``(N, window, 21, 2)``
    (``choreo.metrics.cut_windows``, the one window cutter; a dance shorter than a window gives none)."""
    from .metrics import cut_windows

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
    from .motion_io import find_motion_inputs, read_motion, without_extracted_sources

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
    from .io_utils import clip_hash
    from .skeleton import normalize
    from .styles import fit_style as _fit

    model = _as_model(model)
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
        reason = "; ".join(r if r.startswith(f"{n}: ") else f"{n}: {r}" for n, r in failures[:3]) or "no coach clips found"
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
        from .generators.graph.build import distinct_seconds

        style.moves = carried
        style.fit_info["distinct_seconds"] = round(distinct_seconds([(m["poses"], m["beats"]) for m in carried]), 1)
    return style, failures


def sample_style(style: StyleSpec, n: int, model="default", seed: Optional[int] = None, spread: float = 1.0):
    """Draw ``n`` attention-weight samples ``(n, H, P)`` from a style and the embeddings ``(n, D)`` they give."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_SAMPLES:
        raise StyleError(f"the number of samples must be a whole number from 1 to {MAX_SAMPLES}, got {n!r}")
    _check_seed(seed)
    model = _as_model(model)
    style = load_style(style, model)
    rng = np.random.default_rng(seed)
    attention = style.sample(n, rng, spread=spread)
    return attention, model.embed_from_attention(attention)


# --------------------------------------------------------------------------------------------- dances


@dataclass
class Dance:
    """A generated dance: ``poses (T, 21, 2)`` float32 in model space at ``fps``, and how it was made."""

    poses: np.ndarray
    fps: float = 30.0
    metadata: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        """A one-line summary (not the whole pose array): frames, length, style, seed."""
        meta = self.metadata or {}
        parts = [f"{len(self.poses)} frames", f"{self.seconds:.1f} s at {self.fps:g} fps"]
        for key in ("style", "seed", "model"):
            if key in meta:
                parts.append(f"{key}={meta[key]!r}")
        return f"Dance({', '.join(parts)})"

    @property
    def seconds(self) -> float:
        return len(self.poses) / self.fps

    def save(self, path: Union[str, os.PathLike], force: bool = False) -> Path:
        """Write ``path`` (.npy, what ``choreo render`` reads) and ``<stem>.json`` beside it, atomically.

        Both are written to temp files first and the .json is renamed into place just before the .npy:
        an interrupted write leaves neither, and a dance file never appears without its metadata."""
        from .io_utils import atomic_paths, write_json, write_npy

        path = Path(path)
        if path.suffix.lower() == ".json":
            raise OutputError(f"{path}: a dance is written as .npy (its metadata goes to the .json beside it)")
        with atomic_paths([path.with_suffix(".json"), path], force) as (tmp_meta, tmp_dance):
            write_npy(tmp_dance, self.poses.astype(np.float32))
            write_json(tmp_meta, self.metadata)
        return path


def load_music(song: Union[str, os.PathLike], progress: Progress = None, harmony: bool = True):
    """A song file, or a ``.music.npz`` written by ``choreo extract`` -> MusicFeatures.

    ``harmony=False`` reads a song without its chroma and pitch channels, which the motion-graph model
    does not use (``model.uses_harmony``); :func:`add_harmony` completes it for a model that does."""
    from .audio import MusicFeatures, extract_music

    song = Path(song)
    if song.name.endswith(MUSIC_SUFFIX):
        return MusicFeatures.load(song)
    return extract_music(song, progress=progress, harmony=harmony)


def add_harmony(music, progress: Progress = None):
    """MusicFeatures read with ``harmony=False`` -> with the chroma and pitch channels, from its song file."""
    if getattr(music, "harmony", True):
        return music
    from .audio import add_harmony as complete
    from .audio import load_audio

    if not music.source or not Path(music.source).is_file():
        raise AudioError(f"{music.source or 'the song'}: not there any more, so its harmony cannot be read")
    audio = load_audio(music.source)  # its errors name the file
    try:
        return complete(music, audio, progress=progress)
    except AudioError as exc:
        raise AudioError(f"{music.source}: {exc}") from None


def _init_pose(init_pose, model, rng: np.random.Generator, style_embedding: Optional[np.ndarray] = None) -> np.ndarray:
    """None/"random" -> the model's own sample (of the style, for families that can: the motion graph
    starts on a move of the style; GenDance's pose VAE knows no style); else :func:`read_init_pose`."""
    if init_pose is None or (isinstance(init_pose, str) and init_pose == "random"):
        return model.sample_init_pose(rng, style_embedding=style_embedding)
    return read_init_pose(init_pose)


def read_init_pose(source) -> np.ndarray:
    """The pose a dance starts from -> ``(21, 2)`` float32 in model space.

    ``source``: a ``(21, 2)`` array or ``.npy`` (taken as it is, in model space), or any dance or coach
    clip file (its first frame, normalised to model space). Anything else -> MotionError naming it.
    """
    from .io_utils import load_numpy
    from .motion_io import read_motion
    from .skeleton import normalize

    name = "initial pose"
    pose = None
    if isinstance(source, np.ndarray):
        pose = source
    else:
        path = Path(source)
        name = str(path)
        if path.suffix.lower() == ".npy" and path.is_file():
            try:
                array = load_numpy(path, archive=False)
            except (OSError, ValueError) as exc:
                raise MotionError(f"{path}: cannot read the initial pose ({exc})") from None
            if array.shape == (21, 2) and np.issubdtype(array.dtype, np.number):
                pose = array
        if pose is None:
            pose = normalize(read_motion(path).poses)[0][0]
    try:
        pose = np.asarray(pose, dtype=np.float32)
    except (TypeError, ValueError):
        pose = np.zeros(0, np.float32)
    if pose.shape != (21, 2) or not np.isfinite(pose).all():
        what = "holds NaN or inf" if pose.shape == (21, 2) else f"has shape {pose.shape}"
        raise MotionError(f"{name}: the initial pose must be 21 finite (x, y) joints, but it {what}")
    return pose


def style_label(spec: StyleSpec) -> str:
    """A short name for file names: "locking", "popping70-locking30", or the style file's stem."""
    from .styles import Style, parse_mix

    if isinstance(spec, Style):
        return spec.name.replace("/", "-").replace(os.sep, "-")
    if isinstance(spec, (list, tuple)):
        total = sum(w for _, w in spec) or 1.0
        return "-".join(f"{style_label(n)}{round(100 * w / total)}" for n, w in spec)
    text = str(spec)
    if _is_mix(text):
        return style_label(parse_mix(text))
    if isinstance(spec, os.PathLike) or text.endswith(".json") or "/" in text or os.sep in text:
        return Path(text).name[: -len(".json")] if text.endswith(".json") else Path(text).name  # a file: its stem
    return text


SHORT_STYLE_SECONDS = 30.0  # a style with less distinct material than this gets a warning (fit-style, generate)


def generate(
    song: Union[str, os.PathLike],
    style: StyleSpec,
    model="default",
    seed: Optional[int] = None,
    spread: float = 1.0,
    init_pose=None,
    music=None,
    style_strength: float = 1.0,
    *,
    seed_salt: Optional[str] = None,
    structure: Optional[bool] = None,
) -> Dance:
    """A new dance for the whole ``song`` in ``style``.

    One attention-weight vector is drawn from the style's Gaussian (``spread`` scales its spread: 0 gives
    the style's mean), turned into a style embedding, and the generator dances the whole song with it,
    continuously, from an initial pose (unless ``init_pose`` is given, one the model draws: a move of the style
    for the motion graph, a pose-VAE sample for GenDance).
    Same ``seed``, same dance; without one a fresh seed is drawn and recorded in the metadata.
    ``music`` may pass pre-extracted MusicFeatures (then ``song`` only names it).
    ``style_strength`` S: 0 ignores the style, 1 is the default, > 1 asks for more of it (what it does
    exactly is the model family's: guidance for the motion-graph family, a scaled embedding for GenDance).
    ``seed_salt`` (what ``choreo generate`` passes: the song's file name): the random draws use
    :func:`song_seed` of ``seed`` and the salt's name, recorded as ``song_seed`` beside ``seed``.
    ``structure``: repeated sections of the song get the same moves (None: the model's default; the
    motion-graph family plans that, the others ignore it). The motion graph also records in the metadata
    the frames where one move hands over to another (``joins``) and the source clips its moves came from,
    with the seconds used and their terms (``sources``).
    """
    from .metrics import frozen_share

    _check_seed(seed)
    if not isinstance(spread, (int, float, np.number)) or spread < 0 or not np.isfinite(spread):
        raise StyleError(f"--spread must be a finite number >= 0, got {spread}")
    model = _as_model(model)
    style_obj = load_style(style, model)
    label = style_label(canonical_style(style, model))
    style_files = _style_sources_or_empty(style, model)
    source = getattr(model, "choreo_source", "?")
    if hasattr(model, "with_style"):  # families that dance real moves add a user style's own clips
        model = model.with_style(style_obj)
    from .generators.base import uses_harmony

    music = music if music is not None else load_music(song, harmony=uses_harmony(model))
    if not getattr(music, "harmony", True) and uses_harmony(model):
        raise ModelError(f"{song}: the music was read without harmony (chroma, pitch), which this model "
                         "uses: read it with load_music(song) (harmony=True), or api.add_harmony(music)")
    if seed is None:
        seed = secrets.randbits(31)
    draw_seed = song_seed(seed, seed_salt) if seed_salt is not None else int(seed)
    rng = np.random.default_rng(draw_seed)
    attention = style_obj.sample(1, rng, spread=spread)  # (1, H, P)
    embedding = model.embed_from_attention(attention)[0]
    pose0 = _init_pose(init_pose, model, rng, embedding)
    from .generators.base import check_strength

    try:
        style_strength = check_strength(style_strength)
    except ChoreoError as exc:
        raise StyleError(str(exc)) from None
    options = {} if structure is None or not getattr(model, "plans_structure", False) else {"structure": bool(structure)}
    poses = model.generate(music, embedding, seed=draw_seed, init_pose=pose0, style_strength=style_strength, **options)
    plan = dict(getattr(model, "last_plan", None) or {})
    metadata = {
        "format_version": DANCE_FORMAT_VERSION,
        "choreo_version": __version__,
        "song": str(Path(song).resolve()) if Path(song).exists() else str(song),
        **_song_source(song, music),
        "style": label,
        "style_name": style_obj.name,
        "style_files": style_files,
        "attention": np.asarray(attention[0]).round(6).tolist(),
        "spread": spread,
        "style_strength": style_strength,
        "seed": int(seed),
        **({"seed_salt": str(seed_salt), "song_seed": draw_seed} if seed_salt is not None else {}),
        "init_pose": _init_pose_label(init_pose),
        "model": source,
        "model_family": getattr(model, "family", "?"),
        "model_fingerprint": model.fingerprint,
        "fps": 30.0,
        "frames": int(len(poses)),
        "tempo_bpm": float(getattr(music, "tempo", float("nan"))),
        "frozen_share": round(float(frozen_share(poses, FROZEN_SPEED)), 4),
        **({"style_seconds": plan["style_seconds"]} if "style_seconds" in plan else {}),
        **({"structure": plan["structure"], "repeated_steps": plan.get("repeated_steps", 0)} if "structure" in plan else {}),
        **({"joins": plan["joins"]} if "joins" in plan else {}),
        **({"sources": plan["sources"]} if "sources" in plan else {}),
    }
    return Dance(poses=np.asarray(poses, dtype=np.float32), metadata=metadata)


def _song_source(song, music) -> dict:
    """For a dance made from a ``.music.npz``: "song" is the audio it was extracted from when that file is
    still there unchanged ("music_features" names the .npz), else "song_note" says why there is no audio."""
    if not Path(song).name.endswith(MUSIC_SUFFIX) or not hasattr(music, "source_song"):
        return {}
    features = str(Path(song).resolve()) if Path(song).exists() else str(song)
    audio, why = music.source_song()
    if audio is None:
        return {"music_features": features, "song_note": f"no audio: {why}"}
    return {"song": str(audio), "song_sha256": music.source_sha256, "music_features": features}


def _style_sources_or_empty(style, model) -> list[dict]:
    try:
        return style_sources(style, model)
    except ChoreoError:
        return []


def _init_pose_label(init_pose) -> str:
    if init_pose is None or (isinstance(init_pose, str) and init_pose == "random"):
        return "random"
    return "array" if isinstance(init_pose, np.ndarray) else str(init_pose)


def sidecar_song(dance_path: Union[str, os.PathLike]) -> Optional[Path]:
    """The ``song`` named in the JSON sidecar ``<stem>.json`` that :meth:`Dance.save` writes beside a dance.

    A relative name is taken from the sidecar's folder. None when there is no readable sidecar or it
    names no song; the path returned may no longer exist, and may be a ``.music.npz`` (features, no audio).
    """
    dance_path = Path(dance_path)
    sidecar = dance_path.with_suffix(".json")
    if sidecar == dance_path or not sidecar.is_file():
        return None
    try:
        song = json.loads(sidecar.read_text()).get("song")
    except (OSError, ValueError, AttributeError):
        return None
    if not song or not isinstance(song, str):
        return None
    song = Path(song)
    return song if song.is_absolute() else sidecar.parent / song


def is_audio_song(song) -> bool:
    """A song file that can be muxed into a video: it exists and is not a ``.music.npz`` of features."""
    return song is not None and Path(song).is_file() and not Path(song).name.endswith(MUSIC_SUFFIX)


def render(dance, out: Union[str, os.PathLike], music=None, force: bool = False, progress: Progress = None, **options):
    """Render a Dance, a ``(T, 21, 2)`` array or a dance file to a stick-figure MP4 (music muxed in)."""
    from .video import render_video

    if isinstance(dance, Dance):
        poses = dance.poses
        if music is None and is_audio_song(dance.metadata.get("song")):
            music = dance.metadata["song"]
    elif isinstance(dance, np.ndarray):
        poses = dance
    else:
        from .motion_io import read_motion

        poses = read_motion(dance).poses
    return render_video(poses, out, music=music, force=force, progress=progress, **options)
