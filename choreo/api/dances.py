"""Dances: generate one for a song in a style (:func:`generate`), the :class:`Dance` it returns, the music it
reads (:func:`load_music`), and its video (:func:`render`)."""

from __future__ import annotations

import json
import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Union

import numpy as np

from .. import __version__
from ..errors import AudioError, ChoreoError, ModelError, MotionError, OutputError, StyleError
from .models import Progress, as_model
from .styles import StyleSpec, canonical_style, check_seed, load_style, style_label, style_sources

DANCE_FORMAT_VERSION = 1
MUSIC_SUFFIX = ".music.npz"
FROZEN_SPEED = 0.05  # torso lengths per second: a mean joint speed below this is standing still
FROZEN_WARNING = 0.10  # `choreo generate` warns when a dance stands still for more than this share


def song_seed(seed: int, song: Union[str, os.PathLike]) -> int:
    """The seed of one song of a batch: from ``seed`` and the song's file name (without its extension or
    ``.music.npz``), so each song of ``generate a.wav b.wav --seed 7`` gets its own style sample and start
    pose, two copies of a song under two names get two dances, and the same name gets the same one."""
    import hashlib

    name = Path(song).name
    stem = name[: -len(MUSIC_SUFFIX)] if name.endswith(MUSIC_SUFFIX) else Path(name).stem
    digest = hashlib.sha256(f"{int(seed)}:{stem}".encode("utf-8")).digest()
    return int.from_bytes(digest[:4], "big") & 0x7FFFFFFF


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
        from ..io_utils import atomic_paths, write_json, write_npy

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
    from ..audio import MusicFeatures, extract_music

    song = Path(song)
    if song.name.endswith(MUSIC_SUFFIX):
        return MusicFeatures.load(song)
    return extract_music(song, progress=progress, harmony=harmony)


def add_harmony(music, progress: Progress = None):
    """MusicFeatures read with ``harmony=False`` -> with the chroma and pitch channels, from its song file."""
    if getattr(music, "harmony", True):
        return music
    from ..audio import add_harmony as complete
    from ..audio import load_audio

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
    from ..io_utils import load_numpy
    from ..motion_io import read_motion
    from ..skeleton import normalize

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
    Seeds, one rule for this function and ``choreo generate --seed``: the random draws use
    :func:`song_seed` of ``seed`` and the song's file name (``song_seed`` in the metadata, beside ``seed``), so
    the same song, style and seed give the same dance here and on the command line, and one seed over a
    batch of songs gives each song its own dance. Without a seed a fresh one is drawn and recorded.
    ``music`` may pass pre-extracted MusicFeatures (then ``song`` only names it).
    ``style_strength`` S: 0 ignores the style, 1 is the default, > 1 asks for more of it (what it does
    exactly is the model family's: guidance for the motion-graph family, a scaled embedding for GenDance).
    ``seed_salt``: the name to derive the song's seed from instead of ``song``'s file name (recorded as
    ``seed_salt``), e.g. for ``music`` read from a file of another name.
    ``structure``: repeated sections of the song get the same moves (None: the model's default; the
    motion-graph family plans that, the others ignore it). The motion graph also records in the metadata
    the frames where one move hands over to another (``joins``) and the source clips its moves came from,
    with the seconds used and their terms (``sources``).
    """
    from ..metrics import frozen_share

    check_seed(seed)
    if not isinstance(spread, (int, float, np.number)) or spread < 0 or not np.isfinite(spread):
        raise StyleError(f"--spread must be a finite number >= 0, got {spread}")
    model = as_model(model)
    style_obj = load_style(style, model)
    label = style_label(canonical_style(style, model))
    style_files = _style_sources_or_empty(style, model)
    source = getattr(model, "choreo_source", "?")
    if hasattr(model, "with_style"):  # families that dance real moves add a user style's own clips
        model = model.with_style(style_obj)
    from ..generators.base import uses_harmony

    music = music if music is not None else load_music(song, harmony=uses_harmony(model))
    if not getattr(music, "harmony", True) and uses_harmony(model):
        raise ModelError(f"{song}: the music was read without harmony (chroma, pitch), which this model "
                         "uses: read it with load_music(song) (harmony=True), or api.add_harmony(music)")
    if seed is None:
        seed = secrets.randbits(31)
    salt = str(seed_salt) if seed_salt is not None else Path(song).name
    draw_seed = song_seed(seed, salt)  # the one seed rule (the CLI's too): the seed and the song's file name
    rng = np.random.default_rng(draw_seed)
    attention = style_obj.sample(1, rng, spread=spread)  # (1, H, P)
    embedding = model.embed_from_attention(attention)[0]
    pose0 = _init_pose(init_pose, model, rng, embedding)
    from ..generators.base import check_strength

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
        "seed_salt": salt,
        "song_seed": draw_seed,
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
    from ..video import render_video

    if isinstance(dance, Dance):
        poses = dance.poses
        if music is None and is_audio_song(dance.metadata.get("song")):
            music = dance.metadata["song"]
    elif isinstance(dance, np.ndarray):
        poses = dance
    else:
        from ..motion_io import read_motion

        poses = read_motion(dance).poses
    return render_video(poses, out, music=music, force=force, progress=progress, **options)
