"""Dataclass configs of the GenDance network and of its training, stored inside every checkpoint.

``ModelConfig()`` is the paper's model (section 5.1); ``ModelConfig.tiny()`` is the same code with tiny
sizes, for tests and smoke runs. ``TrainConfig`` holds everything the paper leaves open (window length,
batch, optimiser, scheduled sampling, augmentation); its window and augmentation fields are the shared
``choreo.data.DataConfig``'s. Both load from JSON with ``from_file`` so that
``choreo train --config FILE`` can override any field.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ...data import DataConfig, dataclass_from_dict as _from_dict
from ...errors import ChoreoError


@dataclass(frozen=True)
class ModelConfig:
    """Sizes of the four networks. Defaults are the paper's (AAAI 2023, section 5.1)."""

    # --- style embedding learner (section 4.1) ---
    style_conv_channels: tuple[int, ...] = (16, 32, 64)  # 3x3 stride-2 conv stack over the motion-shift image
    style_gru_units: int = 128  # d_gru: the 1-layer GRU whose last state is z_motion
    num_prototypes: int = 10  # d_w: rows of the codebook W (prototype motion patterns)
    num_heads: int = 4  # H: attention heads of Eq. 1
    style_window: int = 120  # frames of a reference window the style learner reads (4 s at 30 fps)
    # --- music encoder (section 4.3) ---
    music_layers: int = 4  # transformer layers
    d_model: int = 128  # must equal style_gru_units (the paper says so; the two are concatenated per step)
    music_heads: int = 4  # attention heads of each transformer layer
    music_ffn: int = 256  # feed-forward width of each transformer layer
    music_band: int = 60  # local attention: each frame sees +-music_band frames (2 s) per layer
    music_dropout: float = 0.1  # dropout inside the transformer layers (training only)
    # --- dance generator ---
    lstm_layers: int = 3  # stacked LSTM layers
    lstm_units: int = 128  # hidden units per LSTM layer (FC lstm_units -> 42 after it)
    # --- initial-pose VAE (Eq. 3) ---
    vae_hidden: int = 128  # 42 -> 128 -> 16 and 16 -> 128 -> 42
    vae_latent: int = 16
    # --- losses (Eq. 2, 5) ---
    lambda_style: float = 1.0  # weight of the contrastive loss
    contrastive_margin: float = 2.0  # m in Eq. 2
    lambda_velocity: float = 1.0  # weight of the L1 loss on frame-to-frame velocities (not in the paper: against frozen poses)
    lambda_energy: float = 1.0  # weight of the motion-energy loss: relative error of each joint's mean speed and mean
    # acceleration over the window (not in the paper; phase-free, so uncertainty about timing cannot shrink it to 0)
    vae_kl_weight: float = 0.01  # weight of the KL term next to the per-coordinate L1 reconstruction of the VAE
    # --- choreo's additions (all off in the paper config, gendance-v1; on in ModelConfig.choreo(), gendance-v2) ---
    style_film: bool = False  # FiLM: the style embedding also scales and shifts the output of every LSTM layer,
    # so the generator cannot ignore it (the paper only concatenates it to the first layer's input)
    lambda_beat: float = 0.0  # weight of the beat-accent loss: joint speed at the music's beat frames relative to
    # the window's mean speed (movement "hits" the beat; the pack's own dances are not phase-locked to the beat)
    beat_accent_target: float = 0.5  # ...counted only above this ratio (real dances: 0.97; 0 = full stops, which an
    # unbounded loss drives the model to: a third of the frames frozen in a trial run)
    lambda_spread: float = 0.0  # weight of the pose-spread loss: relative error of each joint's spread (std of its
    # position over the window) against the target's; phase-free like the energy loss, against the small-amplitude
    # "average dance" of small movements around a mean pose (gendance-v1's)
    lambda_style_consistency: float = 0.0  # weight of Eq. 2 between generated windows (read by the style learner as
    # a critic: no gradient flows into its weights through that reading) and the batch's reference embeddings

    def __post_init__(self):
        if self.d_model != self.style_gru_units:
            raise ChoreoError(f"model config: d_model ({self.d_model}) must equal style_gru_units ({self.style_gru_units})")
        if self.d_model % self.music_heads:
            raise ChoreoError(f"model config: d_model ({self.d_model}) must be divisible by music_heads ({self.music_heads})")

    @classmethod
    def paper(cls) -> "ModelConfig":
        return cls()

    @classmethod
    def choreo(cls) -> "ModelConfig":
        """The paper's sizes plus choreo's additions: FiLM style conditioning, beat-accent,
        pose-spread and style-consistency losses. The shipped default model (see the README for the comparison)."""
        return cls(style_film=True, lambda_beat=1.0, lambda_spread=1.0, lambda_style_consistency=0.5)

    @classmethod
    def tiny(cls) -> "ModelConfig":
        """Same code, tiny sizes: tests and smoke runs in seconds."""
        return cls(
            style_conv_channels=(8, 8, 8),
            style_gru_units=32,
            num_prototypes=4,
            num_heads=4,
            style_window=48,
            music_layers=1,
            d_model=32,
            music_heads=4,
            music_ffn=32,
            music_band=16,
            music_dropout=0.0,
            lstm_layers=1,
            lstm_units=32,
            vae_hidden=32,
            vae_latent=4,
        )

    @classmethod
    def from_dict(cls, values: dict[str, Any], source: str = "model config") -> "ModelConfig":
        return _from_dict(cls, values, source)


@dataclass(frozen=True)
class TrainConfig(DataConfig):
    """How GenDance is trained: the training windows (``DataConfig``'s fields) plus the loop's settings. The
    paper is silent on all of this; see the README for why these values."""

    batch_size: int = 32  # windows per optimiser step (per process under torchrun)
    lr: float = 1e-3  # AdamW learning rate (cosine decay to lr_min over the run after warmup)
    lr_min: float = 1e-5
    warmup_steps: int = 200
    weight_decay: float = 1e-4
    grad_clip: float = 1.0  # max gradient norm
    steps: int = 3000  # optimiser steps of the main training (overridden by --steps / --epochs); ~1 h here
    teacher_forcing_start: float = 0.5  # probability to feed the true previous pose at step 0 of training...
    teacher_forcing_end_frac: float = 0.3  # ...decaying linearly to 0 at this fraction of the run (free-running after)
    detach_feedback: bool = False  # detach the fed-back prediction (the authors' demo does); False = BPTT through it
    use_contrastive: bool = True  # False = the "no contrastive loss" ablation (paper Table 2)
    vae_steps: int = 1000  # pre-training steps of the initial-pose VAE
    vae_batch: int = 256
    vae_lr: float = 2e-3
    checkpoint_minutes: float = 3.0  # write a checkpoint at least this often
    log_every: int = 25  # steps between log lines
    eval_every: int = 250  # steps between held-out losses (free-running, on fixed test-split windows)
    eval_windows: int = 64  # test-split windows in that held-out loss
    num_threads: int = 0  # torch threads per process (0 = leave torch's default)

    @classmethod
    def from_dict(cls, values: dict[str, Any], source: str = "train config") -> "TrainConfig":
        return _from_dict(cls, values, source)


@dataclass(frozen=True)
class RunConfig:
    """A model config plus a train config, as read from ``--config``."""

    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)


def tiny_train_config() -> TrainConfig:
    """Training settings matching ``ModelConfig.tiny()``: short windows, small batches, few steps."""
    return TrainConfig(window=48, batch_size=8, steps=200, warmup_steps=10, vae_steps=100, vae_batch=64, log_every=10)


def from_file(path: str | Path) -> RunConfig:
    """Read ``{"base": "choreo"|"paper"|"tiny", "model": {...}, "train": {...}}`` (every key optional; base
    defaults to choreo, the recipe of the shipped default model) from JSON."""
    path = Path(path)
    try:
        values = json.loads(path.read_text())
    except FileNotFoundError:
        raise ChoreoError(f"{path}: config file not found (use --config paper, choreo, tiny or a JSON file)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise ChoreoError(f"{path}: not a readable JSON config ({exc})") from None
    if not isinstance(values, dict):
        raise ChoreoError(f"{path}: a config must be a JSON object with keys base, model, train")
    unknown = sorted(set(values) - {"base", "model", "train"})
    if unknown:
        raise ChoreoError(f"{path}: unknown config key(s) {', '.join(unknown)} (known: base, model, train)")
    base = named_config(values.get("base", "choreo"))
    model = _from_dict(ModelConfig, {**asdict(base.model), **values.get("model", {})}, str(path))
    train = _from_dict(TrainConfig, {**asdict(base.train), **values.get("train", {})}, str(path))
    return RunConfig(model, train)


def named_config(name: str) -> RunConfig:
    """``choreo`` (the default of `choreo train`: paper sizes + choreo's additions), ``paper``, ``tiny``, or a JSON file."""
    if name == "paper":
        return RunConfig(ModelConfig(), TrainConfig())
    if name == "choreo":
        return RunConfig(ModelConfig.choreo(), TrainConfig())
    if name == "tiny":
        return RunConfig(ModelConfig.tiny(), tiny_train_config())
    if name.endswith(".json") or Path(name).exists():
        return from_file(name)
    raise ChoreoError(f"unknown config {name!r}: use paper, choreo, tiny or a path to a JSON file")
