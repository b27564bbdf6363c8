"""What every dance generator family offers, the explicit registry of families, and the checkpoint format.

A family turns music and a style embedding into a dance::

    music (features (T, 36) + beat times) --+
    style embedding (D,) -------------------+--> Generator.generate(...) --> poses (T, 21, 2) model space
    seed, init pose, style strength --------+

Every family holds a :class:`~choreo.style_encoder.StyleEncoder`; the style files fitted with that
encoder serve it (and every other family that shares the encoder). A checkpoint is one dict, loaded
with ``torch.load(weights_only=True)``::

    {"format_version": 2, "family": "graph", "config": {...}, "state": {name: tensor},
     "encoder": StyleEncoder.payload(), "extra": {...}}

Checkpoints of format 1 (no ``family``) are the paper's GenDance, as shipped before families existed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, ClassVar, Optional, Protocol, runtime_checkable

import numpy as np
import torch

from ..errors import ModelError

CHECKPOINT_FORMAT_VERSION = 2
Progress = Optional[Callable[[int, int], None]]


@runtime_checkable
class MusicLike(Protocol):
    """What a generator reads of the music: ``choreo.audio.MusicFeatures`` has both."""

    features: np.ndarray  # (T, 36) per-frame audio features (choreo.audio)
    beat_times: np.ndarray  # (B,) seconds from frame 0


@runtime_checkable
class Generator(Protocol):
    family: ClassVar[str]
    style_encoder: "object"  # choreo.style_encoder.StyleEncoder
    extra: dict
    # Whether generate() reads the chroma and pitch channels. A family that does not (the motion graph)
    # says False, and its music is read without them (a third less work; see choreo.audio.music_features).
    uses_harmony: ClassVar[bool]

    def generate(
        self,
        music: MusicLike,
        style_embedding: np.ndarray,
        *,
        seed: int,
        init_pose: Optional[np.ndarray] = None,
        progress: Progress = None,
        style_strength: float = 1.0,
    ) -> np.ndarray:
        """A dance for the whole song: poses (T, 21, 2) float32 model space, T = len(music.features).

        ``style_strength`` 0 ignores the style embedding, 1 is the default, > 1 asks for more of it.
        The same arguments give the same dance."""

    def sample_init_pose(self, rng: np.random.Generator | int | None = None, style_embedding: Optional[np.ndarray] = None) -> np.ndarray:
        """A pose (21, 2) model space that a dance may start from (of the style, where the family can)."""

    def payload(self, extra: dict | None = None) -> dict:
        """The checkpoint dict (see the module docstring)."""


def uses_harmony(model) -> bool:
    """Whether ``model`` reads the music's chroma and pitch channels (True unless its family says not)."""
    return bool(getattr(model, "uses_harmony", True))


class UsesStyleEncoder:
    """What every family says about its style encoder (``self.style_encoder``), in one place."""

    style_encoder: "object"

    @property
    def window_frames(self) -> int:
        """Frames of one reference window of the style encoder."""
        return self.style_encoder.window_frames

    @property
    def fingerprint(self) -> str:
        """The style encoder's fingerprint: the style files of this family name it."""
        return self.style_encoder.fingerprint

    @property
    def style_fingerprints(self) -> frozenset:
        """The fingerprints a style file of this family may carry."""
        return frozenset({self.fingerprint})

    def style_attention(self, windows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reference windows (N, T, 21, 2) model space -> (attention (N, H, P), embeddings (N, D))."""
        return self.style_encoder.style_attention(windows)

    def embed_from_attention(self, attention: np.ndarray) -> np.ndarray:
        """Attention weights (N, H, P) -> style embeddings (N, D)."""
        return self.style_encoder.embed_from_attention(attention)


FAMILIES: dict[str, type] = {}


def register_family(cls: type) -> type:
    """Class decorator: ``FAMILIES[cls.family] = cls`` (one name, one class)."""
    name = cls.family
    if name in FAMILIES and FAMILIES[name] is not cls:
        raise ValueError(f"generator family {name!r} registered twice")
    FAMILIES[name] = cls
    return cls


def family_of(payload: dict) -> str:
    return "gendance" if payload.get("format_version") == 1 else str(payload.get("family"))


def generator_from_payload(payload, source: str):
    """A checkpoint dict -> the generator of its family (rebuilt from the config stored inside)."""
    if not isinstance(payload, dict):
        raise ModelError(f"{source}: not a choreo model file")
    version = payload.get("format_version")
    if version not in (1, CHECKPOINT_FORMAT_VERSION):
        raise ModelError(f"{source}: model format version {version}, this choreo reads 1 and {CHECKPOINT_FORMAT_VERSION} (update choreo)")
    family = family_of(payload)
    if family not in FAMILIES:
        raise ModelError(f"{source}: unknown generator family {family!r} (known: {', '.join(sorted(FAMILIES))})")
    check_finite(payload, source)
    generator = FAMILIES[family].from_payload(payload, source)
    generator.extra = dict(payload.get("extra") or {})
    return generator


# Tensors in which +inf is a value, not damage: the motion graph's "no transition here" (graph/plan.py).
MAY_HOLD_INFINITY = frozenset({"transitions.cost"})


def _tensors(value, name: str = ""):
    """(name, tensor) of every tensor in a checkpoint's nested dicts and lists ("state.poses", "state.beats[3]")."""
    if isinstance(value, torch.Tensor):
        yield name, value
    elif isinstance(value, dict):
        for key, item in value.items():
            yield from _tensors(item, f"{name}.{key}" if name else str(key))
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            yield from _tensors(item, f"{name}[{i}]")


def check_finite(payload: dict, source: str) -> None:
    """Refuse a checkpoint with a NaN or an infinity in its weights, its style encoder or its motion bank,
    naming the file: such a model would fail later, far from its cause ("Probabilities contain NaN", a style
    "of another model", a song blamed for a bad init pose). About 15 ms for the default model."""
    for name, tensor in _tensors(payload):
        if not tensor.is_floating_point():
            continue
        if name in MAY_HOLD_INFINITY:
            damaged = bool(tensor.isnan().any() or (tensor == float("-inf")).any())
        else:  # a float64 sum is finite exactly when every value is (no float16/32 values can overflow it)
            damaged = not bool(torch.isfinite(tensor.sum(dtype=torch.float64)))
        if damaged:
            nan = int(tensor.isnan().sum())
            inf = int((tensor == float("-inf")).sum() if name in MAY_HOLD_INFINITY else tensor.isinf().sum())
            what = " and ".join(f"{n} {kind}" for n, kind in ((nan, "NaN"), (inf, "infinite")) if n)
            raise ModelError(f"{source}: damaged model file: {name} holds {what} value(s) (use an intact copy or train it again)")


def load_generator(path: str | Path, map_location: str = "cpu"):
    """Load any family's checkpoint file (``weights_only=True``: no code is unpickled)."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: model file not found")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # noqa: BLE001 - truncated, not a zip, not torch, unsafe pickle...
        raise ModelError(f"{path}: corrupt or not a choreo model file ({type(exc).__name__})") from None
    return generator_from_payload(payload, str(path))


def save_generator(generator, path: str | Path, extra: dict | None = None, force: bool = False) -> Path:
    """Write a generator's checkpoint atomically (temp file + rename)."""
    from ..io_utils import atomic_path

    with atomic_path(path, force) as tmp:
        torch.save(generator.payload(extra), tmp)
    return Path(path)


def check_length(music: MusicLike) -> int:
    """The frame count of the music, with a clear error for a malformed features array."""
    features = np.asarray(music.features)
    if features.ndim != 2:
        raise ModelError(f"music features must have shape (T, 36), got {features.shape}")
    return int(features.shape[0])


def checked_embedding(style_embedding: np.ndarray, dim: int) -> np.ndarray:
    embedding = np.asarray(style_embedding, np.float32).reshape(-1)
    if embedding.shape != (dim,) or not np.isfinite(embedding).all():
        raise ModelError(f"style embedding must be {dim} finite values, got shape {np.shape(style_embedding)}")
    return embedding


def check_strength(style_strength: float) -> float:
    if isinstance(style_strength, bool) or not isinstance(style_strength, (int, float, np.number)) or not np.isfinite(style_strength) or style_strength < 0:
        raise ModelError(f"--style-strength must be a finite number >= 0, got {style_strength!r}")
    return float(style_strength)
