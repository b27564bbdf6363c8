"""The style encoder: the paper's style learner plus its prototype codebook, as an artifact of its own.

A style file (``choreo.styles``) is a Gaussian over this encoder's attention weights, so it is bound to
the encoder, not to a generator: every generator that shares an encoder (same :attr:`fingerprint`)
reads the same style files. The encoder is

    reference window (N, T, 21, 2) model space -> standardise -> StyleLearner -> attention (N, H, P)
                                                                             -> embedding (N, D)  (Eq. 1)

It is trained on its own with the contrastive loss (Eq. 2, :func:`train_style_encoder`) or, in the
paper's recipe, jointly with GenDance (whose encoder is :meth:`StyleEncoder.from_learner` over the
model's own style learner and pose statistics).
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from typing import Callable, Optional

import numpy as np
import torch
from torch import nn

from ..constants import NUM_JOINTS, POSE_DIM
from ..errors import ModelError
from .network import StyleLearner, contrastive_loss

ENCODER_FORMAT_VERSION = 1


def state_fingerprint(config: dict, module: nn.Module) -> str:
    """Short stable hash (16 hex digits) of ``config`` (as sorted JSON) and every tensor of ``module``'s state
    dict, by name: how a style encoder (and, before encoders had their own, a GenDance model) is named."""
    digest = hashlib.sha256(json.dumps(config, sort_keys=True).encode())
    for name, tensor in sorted(module.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()[:16]


@dataclass(frozen=True)
class EncoderConfig:
    """Sizes of the style learner (paper section 4.1)."""

    conv_channels: tuple[int, ...] = (16, 32, 64)  # 3x3 stride-2 conv stack over the motion-shift image
    gru_units: int = 128  # the GRU whose last state is z_motion; also the embedding size D
    num_prototypes: int = 10  # rows of the codebook W
    num_heads: int = 4  # H: attention heads of Eq. 1
    window: int = 120  # frames of a reference window (4 s)

    @classmethod
    def tiny(cls) -> "EncoderConfig":
        return cls(conv_channels=(8, 8, 8), gru_units=32, num_prototypes=4, num_heads=4, window=48)

    @classmethod
    def from_dict(cls, values: dict) -> "EncoderConfig":
        values = dict(values)
        values["conv_channels"] = tuple(values.get("conv_channels", cls.conv_channels))
        try:
            return cls(**values)
        except TypeError as exc:
            raise ModelError(f"bad style encoder config ({exc})") from None


class StyleEncoder(nn.Module):
    """The style learner with the pose standardisation it was trained with; numpy in, numpy out."""

    def __init__(self, config: EncoderConfig | None = None, learner: StyleLearner | None = None):
        super().__init__()
        self.config = config = config or EncoderConfig()
        self.learner = learner or StyleLearner(
            POSE_DIM, tuple(config.conv_channels), config.gru_units, config.num_prototypes, config.num_heads
        )
        self.register_buffer("pose_mean", torch.zeros(POSE_DIM))
        self.register_buffer("pose_std", torch.ones(POSE_DIM))
        self._fingerprint: str | None = None

    @classmethod
    def from_learner(cls, learner: StyleLearner, config: EncoderConfig, pose_mean: torch.Tensor, pose_std: torch.Tensor) -> "StyleEncoder":
        """An encoder view of a style learner that lives inside a generator (GenDance): weights shared."""
        encoder = cls(config, learner)
        encoder.pose_mean.copy_(pose_mean)
        encoder.pose_std.copy_(pose_std)
        return encoder

    # ------------------------------------------------------------------------------------ numbers
    @property
    def window_frames(self) -> int:
        return self.config.window

    @property
    def embedding_dim(self) -> int:
        return self.config.gru_units

    @property
    def attention_shape(self) -> tuple[int, int]:
        return self.config.num_heads, self.config.num_prototypes

    @property
    def fingerprint(self) -> str:
        """Short stable hash of the config, the learner's weights and the pose statistics.

        Computed once (the weights of a loaded encoder do not change); call :meth:`refresh` after training."""
        if self._fingerprint is None:
            self._fingerprint = state_fingerprint({"style-encoder": asdict(self.config)}, self)
        return self._fingerprint

    def refresh(self) -> None:
        self._fingerprint = None

    # ------------------------------------------------------------------------------------ torch side
    def standardise(self, poses: torch.Tensor) -> torch.Tensor:
        """(..., 42) model space -> the learner's standardised input."""
        return (poses - self.pose_mean) / self.pose_std

    def forward(self, poses: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, T, 42) model space -> (attention (B, H, P), embedding (B, D))."""
        return self.learner(self.standardise(poses))

    # ------------------------------------------------------------------------------------ numpy side
    def _windows(self, windows: np.ndarray) -> torch.Tensor:
        windows = np.asarray(windows, np.float32)
        if windows.ndim != 4 or windows.shape[2:] != (NUM_JOINTS, 2) or windows.shape[1] < 2:
            raise ModelError(f"style windows must have shape (N, T, {NUM_JOINTS}, 2) with T >= 2, got {windows.shape}")
        if not np.isfinite(windows).all():
            raise ModelError("style windows contain NaN or inf: fill missing joints first")
        return torch.from_numpy(windows.reshape(len(windows), windows.shape[1], POSE_DIM)).to(self.pose_mean.device)

    @torch.no_grad()
    def style_attention(self, windows: np.ndarray, batch: int = 256) -> tuple[np.ndarray, np.ndarray]:
        """Reference windows (N, T, 21, 2) model space -> (attention (N, H, P), embeddings (N, D)), numpy."""
        tensor = self._windows(windows)
        was_training = self.training
        self.eval()
        try:
            parts = [self(tensor[i : i + batch]) for i in range(0, len(tensor), batch)]
        finally:
            self.train(was_training)
        if not parts:
            heads, prototypes = self.attention_shape
            return np.zeros((0, heads, prototypes), np.float32), np.zeros((0, self.embedding_dim), np.float32)
        return torch.cat([a for a, _ in parts]).cpu().numpy(), torch.cat([e for _, e in parts]).cpu().numpy()

    def embed(self, windows: np.ndarray) -> np.ndarray:
        """Reference windows (N, T, 21, 2) model space -> style embeddings (N, D)."""
        return self.style_attention(windows)[1]

    @torch.no_grad()
    def embed_from_attention(self, attention: np.ndarray) -> np.ndarray:
        """Attention weights (N, H, P) -> style embeddings (N, D): the exact map of Eq. 1."""
        attention = np.asarray(attention, np.float32)
        if attention.ndim != 3 or attention.shape[1:] != self.attention_shape:
            heads, prototypes = self.attention_shape
            raise ModelError(f"attention must have shape (N, {heads}, {prototypes}), got {attention.shape}")
        embedding = self.learner.embed_from_attention(torch.from_numpy(attention).to(self.pose_mean.device))
        return embedding.cpu().numpy()

    # ------------------------------------------------------------------------------------ files
    def payload(self) -> dict:
        return {
            "format_version": ENCODER_FORMAT_VERSION,
            "config": asdict(self.config),
            "state": {k: v.detach().cpu() for k, v in self.state_dict().items()},
        }

    @classmethod
    def from_payload(cls, payload, source: str) -> "StyleEncoder":
        if not isinstance(payload, dict) or payload.get("format_version") != ENCODER_FORMAT_VERSION:
            raise ModelError(f"{source}: no style encoder of format {ENCODER_FORMAT_VERSION} inside")
        encoder = cls(EncoderConfig.from_dict(payload["config"]))
        try:
            encoder.load_state_dict(payload["state"])
        except (RuntimeError, KeyError) as exc:
            raise ModelError(f"{source}: style encoder weights do not match its config ({str(exc).splitlines()[0]})") from None
        encoder.eval()
        return encoder


def load_encoder(path) -> StyleEncoder:
    """A style encoder file (``torch.save(encoder.payload())``, as ``scripts/train_encoder.py`` writes it),
    loaded with ``weights_only=True``; a missing or corrupt file is a one-line ModelError."""
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: style encoder file not found (train one with scripts/train_encoder.py)")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - truncated, not a zip, not torch, unsafe pickle...
        raise ModelError(f"{path}: corrupt or not a style encoder file ({type(exc).__name__})") from None
    return StyleEncoder.from_payload(payload, str(path))


def train_style_encoder(
    data,
    config: EncoderConfig | None = None,
    steps: int = 1500,
    batch_size: int = 48,
    lr: float = 1e-3,
    margin: float = 2.0,
    seed: int = 0,
    on_step: Optional[Callable[[int, dict], None]] = None,
) -> StyleEncoder:
    """Train a style encoder alone with the contrastive loss (Eq. 2) on style-balanced, augmented
    train-split windows of ``data`` (a :class:`choreo.data.TrainingData`). Deterministic for a seed."""
    config = config or EncoderConfig()
    torch.manual_seed(seed)
    encoder = StyleEncoder(config)
    _, _, pose_mean, pose_std = data.statistics()
    encoder.pose_mean.copy_(torch.from_numpy(pose_mean))
    encoder.pose_std.copy_(torch.from_numpy(pose_std))
    optimizer = torch.optim.AdamW(encoder.learner.parameters(), lr=lr, weight_decay=1e-4)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimizer, max_lr=lr, total_steps=max(1, steps), pct_start=0.1)
    encoder.train()
    started = time.time()
    for step in range(steps):
        rng = np.random.default_rng([seed, step])
        batch = data.sample_batch(rng, batch_size, window=2, reference_window=config.window)
        poses = torch.from_numpy(batch["reference"])
        labels = torch.from_numpy(batch["style"])
        _, embedding = encoder(poses)
        loss = contrastive_loss(embedding, labels, margin)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(encoder.learner.parameters(), 1.0)
        optimizer.step()
        schedule.step()
        if on_step is not None:
            on_step(step, {"contrastive": float(loss.detach()), "seconds": time.time() - started})
    encoder.eval()
    encoder.refresh()
    return encoder
