"""A bank of real coach motion that retrieval-style families draw from (the baseline, the motion graph).

The bank keeps the TRAIN split of every clip (model space, the front view), its style, a beat grid
for it and, per style-learner window, the style encoder's embedding of that window. It is stored
inside the family's checkpoint as float16 tensors, so a shipped model needs no data at run time.

Beat grid of a clip: the music's beats where the clip has them (audio or beat times, with skipped
beats filled in); otherwise a regular grid at the dance's own dominant period, phased on its motion
beats (the moments it slows down), so that clips without music teach timing as well as poses.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np
import torch

from ..conditioning import regular_beats
from ..constants import FPS, NUM_JOINTS
from ..errors import ModelError


def motion_beat_grid(poses: np.ndarray, fps: float = FPS) -> np.ndarray:
    """A regular beat grid (s) for a dance without music: its dominant movement period, with the phase
    where its motion beats (speed minima) cluster. poses (T, 21, 2) -> beat times (B,)."""
    from ..metrics import dominant_period, motion_beats

    n = len(poses)
    period = dominant_period(poses, fps, min_bpm=60, max_bpm=180)
    if not np.isfinite(period) or period <= 0:
        period = 0.5
    while period > 1.0:  # a beat, not a bar: 60-180 BPM
        period /= 2
    events = np.asarray(motion_beats(poses, fps), float)
    phase = 0.0
    if len(events):
        angles = 2 * np.pi * events / period
        phase = float(np.angle(np.exp(1j * angles).mean()) / (2 * np.pi) * period) % period
    return np.arange(phase, n / fps, period)


def _half(array: np.ndarray) -> np.ndarray:
    return np.asarray(array, np.float32).astype(np.float16).astype(np.float32)


@dataclass
class ClipBank:
    """Real motion to draw from. ``poses`` (N, 21, 2) float32 concatenated clips; clip k is
    ``poses[starts[k]:starts[k + 1]]`` of style ``styles[style_of[k]]``; ``beats[k]`` its beat times (s
    from its frame 0); ``window_embeddings[k]`` (W_k, D) the encoder's embedding of its windows of
    ``window`` frames at ``hop`` frames, window j starting at frame j * hop."""

    poses: np.ndarray
    starts: np.ndarray
    style_of: np.ndarray
    styles: list[str]
    names: list[str]
    beats: list[np.ndarray]
    window_embeddings: list[np.ndarray]
    window: int
    hop: int
    travel: list[np.ndarray] | None = None  # per clip (T_k, 2): the dancer's 1-s average hip path, torso lengths
    contacts: list[np.ndarray] | None = None  # per clip (T_k, 2) bool: right, left foot planted
    sources: list[dict] | None = None  # per clip: {"clip": source clip id, "start_s": where it starts there, "terms": ...}
    skeleton: np.ndarray | None = None  # (S, B) per style: the one body its clips were retargeted to (graph.body)

    @property
    def n_clips(self) -> int:
        return len(self.names)

    def clip(self, k: int) -> np.ndarray:
        return self.poses[self.starts[k] : self.starts[k + 1]]

    def style_centroids(self) -> np.ndarray:
        """Mean window embedding per style (S, D)."""
        return np.stack([
            np.concatenate([e for e, s in zip(self.window_embeddings, self.style_of) if s == i]).mean(0)
            for i in range(len(self.styles))
        ])

    # ------------------------------------------------------------------------------------ building
    @classmethod
    def from_data(cls, data, encoder, hop: int = 15, max_style_frames: int | None = None) -> "ClipBank":
        """From a :class:`choreo.data.TrainingData`: every clip's train split (front view).

        ``max_style_frames`` caps the frames kept per style (longest clips first, each cut to its share),
        which bounds the size of a shipped bank; None keeps everything."""
        poses, starts, style_of, names, beats, embeddings = [], [0], [], [], [], []
        budget = {}
        if max_style_frames:
            for style, clips in data.by_style.items():
                total = sum(c.train_end for c in clips)
                budget[style] = min(1.0, max_style_frames / max(1, total))
        window = encoder.window_frames
        for clip in data.clips:
            keep = int(clip.train_end * budget.get(clip.style, 1.0))
            if keep < window + 1:
                continue
            p = clip.poses[0.0][:keep].reshape(keep, NUM_JOINTS, 2).astype(np.float32)
            if clip.beat_times is not None and len(clip.beat_times) >= 2:
                grid, _ = regular_beats(np.asarray(clip.beat_times))
                grid = grid[(grid >= 0) & (grid < keep / FPS)]
            else:
                grid = motion_beat_grid(p)
            wins = np.stack([p[s : s + window] for s in range(0, keep - window + 1, hop)])
            poses.append(p)
            starts.append(starts[-1] + keep)
            style_of.append(data.styles.index(clip.style))
            names.append(clip.name)
            beats.append(np.asarray(grid, np.float32))
            embeddings.append(encoder.embed(wins).astype(np.float32))
        if not poses:
            raise ModelError("no clip long enough for a style window: nothing to put in the bank")
        # rounded to float16 now, as they are stored: a built bank and a loaded one are the same bank
        return cls(_half(np.concatenate(poses)), np.asarray(starts, np.int64), np.asarray(style_of, np.int64), list(data.styles),
                   names, beats, [_half(e) for e in embeddings], window, hop)

    def with_clips(self, style: str, clips: list[tuple[str, np.ndarray, np.ndarray | None]], encoder) -> "ClipBank":
        """A new bank with more clips of one (new) style: ``clips`` [(name, poses (T, 21, 2) model space,
        beat times (s) or None)]. Clips shorter than one style window are left out."""
        styles = list(self.styles) + ([style] if style not in self.styles else [])
        index = styles.index(style)
        poses, starts, style_of = [self.poses], list(self.starts), list(self.style_of)
        names, beats, embeddings = list(self.names), list(self.beats), list(self.window_embeddings)
        for name, clip, beat_times in clips:
            clip = _half(clip)
            if len(clip) < self.window + 1 or not np.isfinite(clip).all():
                continue
            grid = motion_beat_grid(clip) if beat_times is None or len(beat_times) < 2 else regular_beats(np.asarray(beat_times))[0]
            wins = np.stack([clip[s : s + self.window] for s in range(0, len(clip) - self.window + 1, self.hop)])
            poses.append(clip)
            starts.append(starts[-1] + len(clip))
            style_of.append(index)
            names.append(name)
            beats.append(np.asarray(grid, np.float64))
            embeddings.append(_half(encoder.embed(wins)))
        return ClipBank(np.concatenate(poses), np.asarray(starts, np.int64), np.asarray(style_of, np.int64), styles,
                        names, beats, embeddings, self.window, self.hop)

    # ------------------------------------------------------------------------------------ files
    def state(self) -> dict:
        """Tensors and plain values for a checkpoint (poses and embeddings in float16)."""
        optional = {}
        if self.travel is not None:
            optional["travel"] = [torch.from_numpy(np.asarray(t, np.float16)) for t in self.travel]
        if self.contacts is not None:
            optional["contacts"] = [torch.from_numpy(np.asarray(c, bool)) for c in self.contacts]
        if self.sources is not None:
            optional["sources"] = [dict(s) for s in self.sources]
        if self.skeleton is not None:
            optional["skeleton"] = torch.from_numpy(np.asarray(self.skeleton, np.float32))
        return optional | {
            "poses": torch.from_numpy(self.poses.astype(np.float16)),
            "starts": torch.from_numpy(self.starts),
            "style_of": torch.from_numpy(self.style_of),
            "beats": [torch.from_numpy(b.astype(np.float32)) for b in self.beats],
            "window_embeddings": [torch.from_numpy(e.astype(np.float16)) for e in self.window_embeddings],
            "styles": list(self.styles),
            "names": list(self.names),
            "window": int(self.window),
            "hop": int(self.hop),
        }

    def check(self, source: str) -> "ClipBank":
        """Refuse a bank whose layout is damaged (a tampered or half-written checkpoint), naming the file."""
        n = self.n_clips
        problem = None
        if self.window < 1 or self.hop < 1:
            problem = f"window {self.window} and hop {self.hop} frames (both must be >= 1)"
        elif len(self.starts) != n + 1 or n == 0 or self.starts[0] != 0 or self.starts[-1] != len(self.poses) or (np.diff(self.starts) < 0).any():
            problem = f"clip starts that do not cut its {len(self.poses)} poses into its {n} clips"
        elif not (len(self.style_of) == len(self.beats) == len(self.window_embeddings) == n):
            problem = f"{n} clips but {len(self.style_of)} styles, {len(self.beats)} beat grids and {len(self.window_embeddings)} embeddings"
        elif ((self.style_of < 0) | (self.style_of >= len(self.styles))).any():
            problem = f"a clip of a style outside its {len(self.styles)} styles"
        elif self.poses.ndim != 3 or self.poses.shape[1:] != (NUM_JOINTS, 2):
            problem = f"poses of shape {self.poses.shape}, expected (N, {NUM_JOINTS}, 2)"
        if problem:
            raise ModelError(f"{source}: damaged model file: its motion bank has {problem}")
        return self

    @classmethod
    def from_state(cls, state: dict, source: str) -> "ClipBank":
        try:
            bank = cls(
                poses=state["poses"].float().numpy(),
                starts=state["starts"].numpy().astype(np.int64),
                style_of=state["style_of"].numpy().astype(np.int64),
                styles=list(state["styles"]),
                names=list(state["names"]),
                beats=[b.numpy().astype(np.float64) for b in state["beats"]],
                window_embeddings=[e.float().numpy() for e in state["window_embeddings"]],
                window=int(state["window"]),
                hop=int(state["hop"]),
                travel=[t.float().numpy() for t in state["travel"]] if "travel" in state else None,
                contacts=[c.numpy().astype(bool) for c in state["contacts"]] if "contacts" in state else None,
                sources=[dict(s) for s in state["sources"]] if "sources" in state else None,
                skeleton=state["skeleton"].numpy().astype(np.float64) if "skeleton" in state else None,
            )
        except (KeyError, AttributeError, TypeError, ValueError) as exc:
            raise ModelError(f"{source}: the motion bank in this file is incomplete ({exc})") from None
        return bank.check(source)


# Config fields of the bank families that are counts or steps (a 0 there is "slice step cannot be zero" later).
COUNTS = frozenset({"step_beats", "bank_hop", "move_beats", "states", "transitions_per_beat"})


def _check_config(config, source: str) -> None:
    """Every number of a bank family's config finite and of its field's type, every count >= 1."""
    for field in fields(config):
        value, default = getattr(config, field.name), field.default
        items = value if isinstance(value, tuple) else (value,)
        if isinstance(default, bool):
            ok = isinstance(value, bool)
        elif isinstance(default, (int, float, tuple)):
            number = int if isinstance(default, int) or field.name in COUNTS else (int, float)
            ok = len(items) > 0 and all(isinstance(v, number) and not isinstance(v, bool) and np.isfinite(v) for v in items)
            ok = ok and (field.name not in COUNTS or min(items) >= 1)
        else:
            ok = True
        if not ok:
            need = "true or false" if isinstance(default, bool) else "a whole number >= 1" if field.name in COUNTS else "a finite number"
            raise ModelError(f"{source}: damaged model file: its config's {field.name} is {value!r} (expected {need})")


class BankFamily:
    """Checkpoint handling shared by the families whose model is a bank plus a style encoder (the
    baseline, the motion graph): ``state`` is the bank, ``encoder`` the encoder's payload."""

    family: str
    config_class: type

    def __init__(self, config, encoder, bank: ClipBank):  # pragma: no cover - each family has its own
        raise NotImplementedError

    def payload(self, extra: dict | None = None) -> dict:
        from .base import CHECKPOINT_FORMAT_VERSION

        return {
            "format_version": CHECKPOINT_FORMAT_VERSION,
            "family": self.family,
            "config": asdict(self.config),
            "state": self.bank.state(),
            "encoder": self.style_encoder.payload(),
            "extra": dict(self.extra if extra is None else extra),
        }

    @classmethod
    def parts_from_payload(cls, payload: dict, source: str):
        """(config, style encoder, bank) of a checkpoint's payload."""
        from ..style_encoder import StyleEncoder

        if "encoder" not in payload or "state" not in payload:
            raise ModelError(f"{source}: a {cls.family} checkpoint needs its style encoder and motion bank")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in dict(payload.get("config", {})).items()}
        try:
            config = cls.config_class(**values)
        except TypeError as exc:
            raise ModelError(f"{source}: bad {cls.family} config ({exc})") from None
        _check_config(config, source)
        return config, StyleEncoder.from_payload(payload["encoder"], source), ClipBank.from_state(payload["state"], source)

    @classmethod
    def from_payload(cls, payload: dict, source: str):
        return cls(*cls.parts_from_payload(payload, source))
