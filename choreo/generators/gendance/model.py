"""The paper's family: GenDance (style learner, music encoder, autoregressive LSTM, initial-pose VAE).

Training calls ``forward(batch)`` for the loss terms (``choreo.generators.gendance.train`` runs it); inference is the
family's :meth:`GenDance.generate` (the ``choreo.generators.base.Generator`` interface), one continuous
numpy LSTM roll-out over the whole song. The style encoder is the model's own style learner, trained
jointly (:attr:`GenDance.style_encoder`).

Music input per frame (41 channels, ``choreo.conditioning``): the 36 audio features z-scored with the
training set's statistics (stored in the model) and set to 0 where there is no audio, then 5 rhythm
channels derived from beat times. Clips that only have beat times (mocap without its music) still teach
rhythm; clips with neither teach style and poses with an all-zero music input.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import torch
from torch import nn

from ...conditioning import raw_music_input
from ...constants import BEAT_CHANNEL, HAS_AUDIO, MUSIC_INPUT_DIM, NUM_AUDIO_FEATURES, NUM_JOINTS, POSE_DIM
from ...errors import ModelError
from ...style_encoder import EncoderConfig, StyleEncoder
from ...style_encoder.encoder import state_fingerprint
from ...style_encoder.network import StyleLearner, contrastive_loss, contrastive_loss_between
from ..base import CHECKPOINT_FORMAT_VERSION, UsesStyleEncoder, check_length, check_strength, checked_embedding, register_family
from .config import ModelConfig
from .losses import beat_accent_loss, motion_energy_loss, pose_spread_loss
from .nets.generator import DanceGenerator, rollout_numpy
from .nets.music import MusicEncoder
from .nets.pose_vae import PoseVAE

# ModelConfig fields newer than the first shipped model, with the value at which each changes nothing: at
# that value a field stays out of the fingerprint, so adding an option never orphans existing style files.
INERT_NEW_FIELDS = {"style_film": False, "lambda_beat": 0.0, "lambda_spread": 0.0, "lambda_style_consistency": 0.0}


# ------------------------------------------------------------------------------------------------ model
@register_family
class GenDance(UsesStyleEncoder, nn.Module):
    family = "gendance"
    uses_harmony = True  # its music encoder reads all 36 channels

    def __init__(self, config: ModelConfig | None = None):
        super().__init__()
        self.config = config = config or ModelConfig()
        self.style_learner = StyleLearner(
            POSE_DIM, tuple(config.style_conv_channels), config.style_gru_units, config.num_prototypes, config.num_heads
        )
        self.music_encoder = MusicEncoder(
            MUSIC_INPUT_DIM, config.d_model, config.music_layers, config.music_heads, config.music_ffn,
            config.music_band, config.music_dropout,
        )
        self.generator = DanceGenerator(
            config.d_model, config.style_gru_units, POSE_DIM, config.lstm_units, config.lstm_layers, film=config.style_film
        )
        self.pose_vae = PoseVAE(POSE_DIM, config.vae_hidden, config.vae_latent)
        # Data statistics, set once from the training set (gendance.train) and saved with the weights.
        self.register_buffer("music_mean", torch.zeros(NUM_AUDIO_FEATURES))
        self.register_buffer("music_std", torch.ones(NUM_AUDIO_FEATURES))
        self.register_buffer("pose_mean", torch.zeros(POSE_DIM))
        self.register_buffer("pose_std", torch.ones(POSE_DIM))
        self.extra: dict = {}
        self._encoder: StyleEncoder | None = None
        self._legacy_fingerprint: str | None = None

    # -------------------------------------------------------------------------------- normalisation
    def set_statistics(self, music_mean, music_std, pose_mean, pose_std) -> None:
        self.refresh()
        for name, value in (("music_mean", music_mean), ("music_std", music_std), ("pose_mean", pose_mean), ("pose_std", pose_std)):
            getattr(self, name).copy_(torch.as_tensor(np.asarray(value, np.float32)))

    def normalize_music(self, raw: torch.Tensor) -> torch.Tensor:
        """(..., 41) raw music input -> z-scored audio channels (0 where has_audio = 0), rhythm channels as is."""
        audio = (raw[..., :NUM_AUDIO_FEATURES] - self.music_mean) / self.music_std
        audio = audio * raw[..., HAS_AUDIO : HAS_AUDIO + 1]
        return torch.cat([audio, raw[..., NUM_AUDIO_FEATURES:]], dim=-1)

    def _to_net(self, poses: torch.Tensor) -> torch.Tensor:
        return (poses - self.pose_mean) / self.pose_std

    def _from_net(self, poses: torch.Tensor) -> torch.Tensor:
        return poses * self.pose_std + self.pose_mean

    # ------------------------------------------------------------------------------------- training
    def forward(
        self,
        batch: dict[str, torch.Tensor],
        teacher_forcing: float = 0.0,
        detach_feedback: bool = False,
        use_contrastive: bool = True,
        generator: torch.Generator | None = None,
    ) -> dict[str, torch.Tensor]:
        """Loss terms of Eq. 5 (plus choreo's velocity, energy, beat, spread and style-consistency terms) for one batch.

        batch: ``music`` (B, T, 41) raw music input; ``poses`` (B, T+1, 42) model space, frame 0 is the
        initial pose; ``mask`` (B, T+1, 42) 1 where the joint was measured; ``reference`` (B, Tr, 42) a
        different window of the same style; ``style`` (B,) int style ids.
        Returns {"loss", "pose", "velocity", "energy", "contrastive", "beat", "spread", "consistency"} (scalars; a
        term whose weight is 0 is computed only when cheap, else reported as 0).
        """
        config = self.config
        poses = self._to_net(batch["poses"])
        mask = batch["mask"]
        _, style = self.style_learner(self._to_net(batch["reference"]))
        music = self.music_encoder(self.normalize_music(batch["music"]))
        predicted, _ = self.generator(
            music, style, poses[:, 0], target=poses[:, 1:], teacher_forcing=teacher_forcing,
            detach_feedback=detach_feedback, generator=generator,
        )
        predicted = self._from_net(predicted)  # (B, T, 42) model space
        target = batch["poses"][:, 1:]
        target_mask = mask[:, 1:]
        pose_loss = ((predicted - target).abs() * target_mask).sum() / target_mask.sum().clamp(min=1)
        full = torch.cat([batch["poses"][:, :1], predicted], dim=1)
        velocity_mask = mask[:, 1:] * mask[:, :-1]
        velocity_error = (full[:, 1:] - full[:, :-1]) - (batch["poses"][:, 1:] - batch["poses"][:, :-1])
        velocity_loss = (velocity_error.abs() * velocity_mask).sum() / velocity_mask.sum().clamp(min=1)
        energy_loss = motion_energy_loss(full, batch["poses"], mask)
        if use_contrastive:
            style_loss = contrastive_loss(style, batch["style"], config.contrastive_margin)
        else:
            style_loss = style.sum() * 0.0
        spread_loss = pose_spread_loss(full, batch["poses"], mask)
        beat_loss = beat_accent_loss(full, batch["music"][..., BEAT_CHANNEL], config.beat_accent_target)
        if config.lambda_style_consistency > 0:
            # The style learner reads the generated window as a critic: its weights get no gradient from it.
            frozen = {name: p.detach() for name, p in self.style_learner.named_parameters()}
            _, generated_style = torch.func.functional_call(self.style_learner, frozen, (self._to_net(full),))
            consistency = contrastive_loss_between(
                generated_style, style.detach(), batch["style"], batch["style"], config.contrastive_margin
            )
        else:
            consistency = pose_loss.detach() * 0.0
        loss = (
            pose_loss + config.lambda_velocity * velocity_loss + config.lambda_energy * energy_loss
            + config.lambda_style * style_loss + config.lambda_beat * beat_loss + config.lambda_spread * spread_loss
            + config.lambda_style_consistency * consistency
        )
        return {"loss": loss, "pose": pose_loss, "velocity": velocity_loss, "energy": energy_loss,
                "contrastive": style_loss, "beat": beat_loss, "spread": spread_loss, "consistency": consistency}

    def vae_loss(self, poses: torch.Tensor, generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
        """Eq. 3 on single poses (B, 42) model space (computed in the network's standardised space)."""
        return self.pose_vae.loss(self._to_net(poses), self.config.vae_kl_weight, generator)

    # ------------------------------------------------------------------------------------ inference
    @property
    def style_encoder(self) -> StyleEncoder:
        """The model's style learner and pose statistics as a :class:`StyleEncoder` (weights shared)."""
        if self._encoder is None:
            c = self.config
            config = EncoderConfig(tuple(c.style_conv_channels), c.style_gru_units, c.num_prototypes, c.num_heads, c.style_window)
            encoder = StyleEncoder.from_learner(self.style_learner, config, self.pose_mean, self.pose_std)
            object.__setattr__(self, "_encoder", encoder)  # a view, not a submodule: not in state_dict()
        return self._encoder

    @property
    def device(self) -> torch.device:
        return self.music_mean.device

    @property
    def style_fingerprints(self) -> frozenset[str]:
        """Fingerprints a style file of this model may carry: the encoder's, or (files fitted before style
        encoders were artifacts of their own) the whole model's, :attr:`legacy_fingerprint`."""
        return frozenset({self.fingerprint, self.legacy_fingerprint})

    @property
    def legacy_fingerprint(self) -> str:
        """Short stable hash of the config and every weight and buffer: how style files named their model
        before the style encoder had a fingerprint of its own (computed once per loaded model)."""
        if self._legacy_fingerprint is None:
            config = asdict(self.config)
            for name, inert in INERT_NEW_FIELDS.items():
                if config[name] == inert:
                    del config[name]
            if config.get("lambda_beat", 0.0) == 0.0:
                del config["beat_accent_target"]  # no beat loss, no effect
            self._legacy_fingerprint = state_fingerprint(config, self)
        return self._legacy_fingerprint

    def refresh(self) -> None:
        """Forget cached fingerprints (after the weights changed, e.g. in training)."""
        self._legacy_fingerprint = None
        object.__setattr__(self, "_encoder", None)  # rebuilt with the current pose statistics

    def music_input(self, features: np.ndarray, beat_times: np.ndarray | None) -> torch.Tensor:
        """Music features (T, 36) from choreo.audio + beat times (s) -> normalised music input (T, 41)."""
        features = np.asarray(features, np.float32)
        if features.ndim != 2 or features.shape[1] != NUM_AUDIO_FEATURES:
            raise ModelError(f"music features must have shape (T, {NUM_AUDIO_FEATURES}), got {features.shape}")
        raw = raw_music_input(features, beat_times, len(features))
        return self.normalize_music(torch.from_numpy(raw).to(self.device))

    @torch.no_grad()
    def sample_init_pose(self, rng: int | np.random.Generator | None = None, style_embedding: np.ndarray | None = None) -> np.ndarray:
        """One initial pose (21, 2) model space from the VAE; the same seed gives the same pose. The VAE
        knows no style: ``style_embedding`` is ignored (the interface offers it to families that can)."""
        seed = int(rng.integers(2**63 - 1)) if isinstance(rng, np.random.Generator) else (0 if rng is None else int(rng))
        generator = torch.Generator().manual_seed(seed)
        latent = torch.randn(1, self.config.vae_latent, generator=generator).to(self.device)
        pose = self._from_net(self.pose_vae.decode(latent))
        return pose.view(NUM_JOINTS, 2).cpu().numpy().astype(np.float32)

    @torch.no_grad()
    def generate(
        self,
        music,
        style_embedding: np.ndarray,
        *,
        seed: int | None = None,
        init_pose: np.ndarray | None = None,
        progress=None,
        style_strength: float = 1.0,
    ) -> np.ndarray:
        """A dance for the whole song: ``music`` (``.features`` (T, 36), ``.beat_times`` s), style
        embedding (D,), init pose (21, 2) model space or None (sampled from the VAE with ``seed``) ->
        poses (T, 21, 2) model space. One continuous LSTM roll-out (``nets.generator.rollout_numpy``,
        the same maths as the training forward pass): no window boundaries for any T.
        ``style_strength`` scales the embedding (0: no style embedding, as in the paper's ablation).
        ``progress(done_frames, total_frames)`` is called now and then if given."""
        total = check_length(music)
        embedding = checked_embedding(style_embedding, self.config.style_gru_units) * check_strength(style_strength)
        was_training = self.training
        self.eval()
        try:
            encoded = self.music_encoder(self.music_input(music.features, music.beat_times)[None])  # (1, T, D)
            style = torch.from_numpy(embedding).to(self.device)
            if init_pose is None:
                init_pose = self.sample_init_pose(seed)
            init = np.asarray(init_pose, np.float32)
            if init.shape != (NUM_JOINTS, 2) or not np.isfinite(init).all():
                raise ModelError(f"init pose must be a finite ({NUM_JOINTS}, 2) array, got {init.shape}")
            previous = self._to_net(torch.from_numpy(init.reshape(POSE_DIM)).to(self.device))
            state = None
            out = np.empty((total, POSE_DIM), np.float32)
            chunk = 900  # the roll-out is one continuous state; chunks only pace the progress callback
            for start in range(0, total, chunk):
                piece, state = rollout_numpy(self.generator, encoded[0, start : start + chunk], style, previous, state)
                previous = torch.from_numpy(piece[-1])
                out[start : start + len(piece)] = piece
                if progress is not None:
                    progress(min(start + chunk, total), total)
            out = out * self.pose_std.cpu().numpy() + self.pose_mean.cpu().numpy()
        finally:
            self.train(was_training)
        return out.reshape(total, NUM_JOINTS, 2)

    # ------------------------------------------------------------------------------------ files
    def payload(self, extra: dict | None = None) -> dict:
        """The checkpoint dict (``choreo.generators.base``): family, config, weights, encoder, extra."""
        return {
            "format_version": CHECKPOINT_FORMAT_VERSION,
            "family": self.family,
            "config": asdict(self.config),
            "state": {k: v.detach().cpu() for k, v in self.state_dict().items()},
            "extra": dict(self.extra if extra is None else extra),
        }

    @classmethod
    def from_payload(cls, payload: dict, source: str) -> "GenDance":
        """Format 2 (``state``) or the format-1 files shipped before families (``model_state_dict``)."""
        state = payload.get("state", payload.get("model_state_dict"))
        if state is None or "config" not in payload:
            raise ModelError(f"{source}: not a choreo model file (no config / weights inside)")
        try:
            config = ModelConfig.from_dict(dict(payload["config"]), source)
            model = cls(config)
            model.load_state_dict(state)
        except (RuntimeError, TypeError, ValueError, KeyError) as exc:
            raise ModelError(f"{source}: weights do not match the config stored in the file ({str(exc).splitlines()[0]})") from None
        except Exception as exc:  # ChoreoError from the config
            raise ModelError(f"{source}: bad model config ({exc})") from None
        model.eval()
        return model
