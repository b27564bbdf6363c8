"""The cheapest family: a random real window of the style, ignoring the music. It proves the interface and
is the yardstick of the evaluation (real motion, no rhythm).

The style is the one whose centroid (mean window embedding in the bank) is nearest the style
embedding; with ``style_strength`` 0 any style may be drawn. The dance is a random stretch of a random
clip of that style (clips weighted by length); a song longer than the clip continues with another
stretch, joined by a short offset blend.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import NUM_JOINTS
from ..style_encoder import StyleEncoder
from .bank import BankFamily, ClipBank
from .base import UsesStyleEncoder, check_length, check_strength, checked_embedding, register_family

BLEND_FRAMES = 8


def blend_join(previous: np.ndarray, piece: np.ndarray, frames: int = BLEND_FRAMES, velocity: np.ndarray | None = None) -> np.ndarray:
    """``piece`` (L, 21, 2) shifted so that it starts where ``previous`` (the last pose (21, 2)) left
    off (one ``velocity`` step (21, 2) further, when given: no repeated frame), the offset fading out smoothly (half a cosine) over ``frames`` frames: no jump at the join."""
    piece = piece.copy()
    offset = previous - piece[0] if velocity is None else previous + velocity - piece[0]
    n = min(frames, len(piece))
    fade = (0.5 + 0.5 * np.cos(np.pi * np.arange(n) / max(1, frames)))[:, None, None]  # 1 -> 0, smooth
    piece[:n] += offset[None] * fade
    return piece


@dataclass(frozen=True)
class BaselineConfig:
    bank_hop: int = 15  # frames between the bank's style windows


@register_family
class BaselineGenerator(UsesStyleEncoder, BankFamily):
    config_class = BaselineConfig
    family = "baseline"
    uses_harmony = False  # it ignores the music (only its length counts)

    def __init__(self, config: BaselineConfig, encoder: StyleEncoder, bank: ClipBank):
        self.config, self.style_encoder, self.bank = config, encoder, bank
        self.extra: dict = {}
        self._centroids = bank.style_centroids()

    @classmethod
    def build(cls, data, encoder: StyleEncoder, config: BaselineConfig | None = None) -> "BaselineGenerator":
        config = config or BaselineConfig()
        return cls(config, encoder, ClipBank.from_data(data, encoder, hop=config.bank_hop))

    # ------------------------------------------------------------------------------------ interface
    def sample_init_pose(self, rng=None, style_embedding=None) -> np.ndarray:
        """A random pose of the bank (21, 2); the baseline ignores the style here."""
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        return self.bank.poses[int(rng.integers(len(self.bank.poses)))].copy()

    def generate(self, music, style_embedding, *, seed=None, init_pose=None, progress=None, style_strength=1.0) -> np.ndarray:
        total = check_length(music)
        embedding = checked_embedding(style_embedding, self.style_encoder.embedding_dim)
        strength = check_strength(style_strength)
        rng = np.random.default_rng(seed)
        distance = ((self._centroids - embedding) ** 2).sum(-1)
        if strength > 0:
            style = int(np.argmin(distance))
            clips = [k for k in range(self.bank.n_clips) if self.bank.style_of[k] == style]
        else:
            clips = list(range(self.bank.n_clips))
        lengths = np.array([len(self.bank.clip(k)) for k in clips], float)
        out = np.empty((total, NUM_JOINTS, 2), np.float32)
        done = 0
        previous = None if init_pose is None else np.asarray(init_pose, np.float32)
        while done < total:
            k = clips[int(rng.choice(len(clips), p=lengths / lengths.sum()))]
            clip = self.bank.clip(k)
            length = min(total - done, len(clip))
            start = int(rng.integers(0, len(clip) - length + 1))
            piece = clip[start : start + length]
            if previous is not None:
                piece = blend_join(previous, piece)
            out[done : done + length] = piece
            done += length
            previous = out[done - 1]
        if progress is not None:
            progress(total, total)
        return out
