"""The "tokens" generator family: a VQ-VAE motion tokenizer plus an autoregressive token prior
(Bailando-style discrete motion tokens), with classifier-free guidance on the style.

    music (features (T, 36) + beats) -> raw music input (T, 41) -> per-token-step music features --+
    style embedding (128) -------------------------------------------------------------------------+
    init pose -> its token y_{-1} -----------------------------------------------------------------+
        -> TokenPrior, one token per 4 frames, sliding context + KV cache, top-k / temperature sampling,
           logits = uncond + S * (cond - uncond) (S = style_strength)
        -> token ids (T/4,) -> MotionTokenizer.decode (one conv pass over the whole song) -> (T, 21, 2)

Weights are stored as float16 in the checkpoint (cast back to float32 on load); the generator rounds its
own weights to float16 precision when it is built, so a saved and re-loaded model dances exactly alike.
The style encoder is stored as it is (its fingerprint binds the style files).
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass
from typing import Optional

import numpy as np
import torch

from ...conditioning import raw_music_input
from ...constants import NUM_AUDIO_FEATURES, NUM_JOINTS, POSE_DIM
from ...errors import ModelError
from ...style_encoder import StyleEncoder
from ..base import CHECKPOINT_FORMAT_VERSION, UsesStyleEncoder, check_length, check_strength, checked_embedding, register_family
from .prior import TokenPrior, rope_matrices
from .tokenizer import MotionTokenizer

POSE_BANK = 256  # train-split poses kept in the checkpoint for sample_init_pose


@dataclass(frozen=True)
class TokensConfig:
    """Sizes of the tokenizer and the prior, and how the prior samples."""

    # --- tokenizer (VQ-VAE) ---
    levels: int = 2  # stride-2 levels of the conv encoder: one token per 2**levels frames (4 = 133 ms)
    tok_channels: int = 64  # conv channels of the encoder and decoder
    code_dim: int = 64  # size of a codebook vector
    num_codes: int = 512  # K, size of each codebook
    groups: int = 2  # codebooks per token step (product quantisation: the latent is split in this many parts)
    ema_decay: float = 0.99  # codebook EMA decay
    dead_threshold: float = 0.5  # a code whose EMA usage count falls below this is restarted on a random latent
    commitment: float = 0.1  # weight of the commitment loss |z - sg(q)|^2
    velocity_weight: float = 1.0  # weight of the L1 loss on frame-to-frame velocities next to the pose L1
    # --- prior (GPT) ---
    d_model: int = 128  # transformer width
    layers: int = 4  # transformer blocks
    heads: int = 4  # attention heads
    ffn_mult: int = 3  # feed-forward width = ffn_mult * d_model
    context: int = 48  # tokens each token attends to (48 = 6.4 s), in training and in generation
    dropout: float = 0.1  # dropout in the blocks (training only)
    music_lookahead: int = 2  # token steps of future music the music conv sees (2 = 267 ms)
    # --- conditioning dropout (training) ---
    style_drop: float = 0.15  # P(style embedding -> learned null): classifier-free guidance
    audio_drop: float = 0.5  # P(audio features and has_audio -> 0) for a window that has audio: no-audio is every style's
    music_drop: float = 0.1  # P(the whole music input -> 0) for any window: no-music is every style's
    # --- sampling ---
    temperature: float = 1.0  # softmax temperature of the guided logits
    top_k: int = 0  # sample among the k most likely tokens (0 = all: on the held-out evaluation, k = 40 gave slower,
    # less diverse dances, FID_k 35.3 / Div_k 3.0 against 22.3 / 3.9 for all tokens)
    use_audio: bool = True  # feed the song's audio features at generation (False: rhythm channels only)

    @classmethod
    def tiny(cls) -> "TokensConfig":
        return cls(groups=2, tok_channels=16, code_dim=8, num_codes=32, d_model=32, layers=1, heads=2, ffn_mult=2, context=8, dropout=0.0)

    @classmethod
    def from_dict(cls, values: dict, source: str = "tokens config") -> "TokensConfig":
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ModelError(f"{source}: unknown tokens config field(s) {', '.join(unknown)}")
        return cls(**values)

    @property
    def factor(self) -> int:
        return 2**self.levels


def _round_fp16(module: torch.nn.Module) -> None:
    with torch.no_grad():
        for tensor in list(module.parameters()) + list(module.buffers()):
            if tensor.is_floating_point():
                tensor.copy_(tensor.half().float())


@register_family
class TokensGenerator(UsesStyleEncoder):
    family = "tokens"
    uses_harmony = True  # its music encoder reads all 36 channels

    def __init__(self, config: TokensConfig, style_encoder: StyleEncoder, extra: Optional[dict] = None):
        self.config = config
        self.style_encoder = style_encoder.eval()
        self.extra = dict(extra or {})
        self.tokenizer = MotionTokenizer(config.tok_channels, config.code_dim, config.num_codes, config.levels, config.ema_decay, config.dead_threshold, config.groups)
        self.prior = TokenPrior(
            config.num_codes, config.factor, style_encoder.embedding_dim, config.d_model, config.layers, config.heads,
            config.ffn_mult, config.context, config.dropout, config.music_lookahead, config.groups,
        )
        self.pose_bank = torch.zeros(1, POSE_DIM)  # (P, 42) real train-split poses to start from
        self.pose_style = torch.zeros(1, dtype=torch.long)  # (P,) style index of each bank pose
        self.style_centroids = torch.zeros(0, style_encoder.embedding_dim)  # (S, D) mean reference embedding per style
        self.round_weights()
        self.tokenizer.eval()
        self.prior.eval()

    def round_weights(self) -> None:
        """Round every weight to float16 precision: the in-memory model is then exactly the stored one."""
        _round_fp16(self.tokenizer)
        _round_fp16(self.prior)
        self.pose_bank = self.pose_bank.half().float()
        self.style_centroids = self.style_centroids.half().float()

    # ------------------------------------------------------------------------------------ generation
    def sample_init_pose(self, rng: np.random.Generator | int | None = None, style_embedding: Optional[np.ndarray] = None) -> np.ndarray:
        """A real train-split pose (21, 2) from the pose bank kept in the checkpoint; with ``style_embedding``,
        one of the training style whose mean reference embedding is nearest to it."""
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(0 if rng is None else int(rng))
        candidates = np.arange(len(self.pose_bank))
        if style_embedding is not None and len(self.style_centroids):
            embedding = checked_embedding(style_embedding, self.style_encoder.embedding_dim)
            nearest = int(((self.style_centroids.numpy() - embedding) ** 2).sum(-1).argmin())
            own = np.flatnonzero(self.pose_style.numpy() == nearest)
            candidates = own if len(own) else candidates
        return self.pose_bank[int(candidates[rng.integers(len(candidates))])].numpy().reshape(NUM_JOINTS, 2).astype(np.float32)

    def _first_token(self, init_pose: np.ndarray) -> torch.Tensor:
        """The token ids (G,) of a still init pose (held for 4 tokens' worth of frames; the middle step is taken)."""
        held = torch.from_numpy(np.repeat(init_pose.reshape(1, 1, POSE_DIM), 4 * self.config.factor, axis=1))
        return self.tokenizer.encode(held)[0, 2]

    def music_input(self, music, n_frames: int) -> torch.Tensor:
        """The music (features, beat times) -> normalised music input (1, T', 41), T' padded to the factor."""
        features = np.asarray(music.features, np.float32)
        if features.shape != (n_frames, NUM_AUDIO_FEATURES):
            raise ModelError(f"music features must have shape (T, {NUM_AUDIO_FEATURES}), got {features.shape}")
        beats = getattr(music, "beat_times", None)
        raw = raw_music_input(features if self.config.use_audio else None, beats, n_frames)
        extra = (-n_frames) % self.config.factor
        raw = np.concatenate([raw, np.repeat(raw[-1:], extra, 0)]) if extra else raw
        return self.prior.normalize_music(torch.from_numpy(raw))[None]

    @torch.inference_mode()
    def sample_tokens(self, music_steps: torch.Tensor, style: Optional[torch.Tensor], first: torch.Tensor, seed: int, strength: float, progress=None, total_frames: int = 0) -> torch.Tensor:
        """Roll the prior out over every token step: music_steps (1, N, d), style (D,), the ids (G,) before
        the first step -> ids (N, G)."""
        prior, config = self.prior, self.config
        n = music_steps.shape[1]
        # rows: cond (style), uncond (null): only what the strength needs
        use_cond, use_uncond = strength != 0.0, strength != 1.0
        rows = []
        if use_cond:
            rows.append(prior.style_vector(style[None], 1))
        if use_uncond:
            rows.append(prior.style_vector(None, 1))
        style_rows = torch.cat(rows)  # (R, d)
        r = len(rows)
        base = music_steps[0][:, None, :] + style_rows[None]  # (N, R, d)
        caches = prior.new_cache(r)
        rotations = rope_matrices(torch.arange(min(n, 4096)), prior.d // config.heads)
        rng = np.random.default_rng(int(seed))
        groups = config.groups
        out = torch.empty(n, groups, dtype=torch.long)
        prev = first.clone()
        k = config.top_k if 0 < config.top_k < prior.num_codes else 0
        offset = 0
        current = torch.zeros(r, groups, dtype=torch.long)

        inv_temperature = 1.0 / max(config.temperature, 1e-4)

        def pick(logits: torch.Tensor) -> int:  # (R, K) -> a sample of the guided logits (numpy: fewer overheads)
            both = logits.numpy()
            guided = both[1] + strength * (both[0] - both[1]) if r == 2 else both[0]
            index = np.argpartition(guided, -k)[-k:] if k else np.arange(len(guided))
            weights = np.exp((guided[index] - guided[index].max()) * inv_temperature)
            cumulative = np.cumsum(weights)
            j = min(int(np.searchsorted(cumulative, rng.random() * cumulative[-1], side="right")), len(index) - 1)
            return int(index[j])

        tensors = [block.tensors() for block in prior.blocks]
        embedding, offsets = prior.token_embedding.weight, prior.group_offset
        for t in range(n):
            x = (embedding[prev + offsets].sum(0) + base[t])[:, None]  # (R, 1, d)
            slot, filled = t % prior.context, min(t + 1, prior.context)
            if t >= len(rotations):  # long songs: the next tables (relative attention: only differences matter)
                rotations = rope_matrices(torch.arange(t, min(n, t + 4096)), prior.d // config.heads)
                offset = t
            rotation = rotations[t - offset]
            for block, cache, weights in zip(prior.blocks, caches, tensors):
                x = block.step(x, rotation, cache, slot, filled, weights)
            h = prior.ln_f(x[:, 0])  # (R, d)
            for g in range(groups):
                current[:, g] = pick(prior.group_logits(h, current, g))
            prev = current[0].clone()
            out[t] = prev
            if progress is not None and (t % 256 == 255 or t == n - 1):
                progress(min((t + 1) * config.factor, total_frames), total_frames)
        return out

    @torch.inference_mode()
    def generate(self, music, style_embedding: np.ndarray, *, seed: Optional[int] = None, init_pose: Optional[np.ndarray] = None, progress=None, style_strength: float = 1.0) -> np.ndarray:
        """A dance for the whole song: poses (T, 21, 2) float32 model space (see the module docstring)."""
        n_frames = check_length(music)
        if n_frames < 1:
            raise ModelError("music has no frames: nothing to dance to")
        strength = check_strength(style_strength)
        embedding = checked_embedding(style_embedding, self.style_encoder.embedding_dim)
        seed = 0 if seed is None else seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ModelError(f"seed must be a whole number, got {seed!r}")
        if init_pose is None:
            init_pose = self.sample_init_pose(np.random.default_rng(int(seed)), embedding)
        init = np.asarray(init_pose, np.float32)
        if init.shape != (NUM_JOINTS, 2) or not np.isfinite(init).all():
            raise ModelError(f"init pose must be a finite ({NUM_JOINTS}, 2) array, got shape {init.shape}")
        steps = self.prior.music_steps(self.music_input(music, n_frames))
        first = self._first_token(init)
        ids = self.sample_tokens(steps, torch.from_numpy(embedding), first, int(seed), strength, progress, n_frames)
        ids = torch.cat([first[None], ids])[None]
        poses = self.tokenizer.decode(ids)[0, self.config.factor : self.config.factor + n_frames]
        return poses.numpy().reshape(n_frames, NUM_JOINTS, 2).astype(np.float32)

    # ------------------------------------------------------------------------------------ files
    def payload(self, extra: Optional[dict] = None) -> dict:
        state = {f"tokenizer.{k}": v.detach().cpu().clone() for k, v in self.tokenizer.state_dict().items()}
        state.update({f"prior.{k}": v.detach().cpu().clone() for k, v in self.prior.state_dict().items()})
        state["pose_bank"] = self.pose_bank.clone()
        state["pose_style"] = self.pose_style.clone()
        state["style_centroids"] = self.style_centroids.clone()
        state = {k: (v.half() if v.is_floating_point() else v) for k, v in state.items()}
        return {
            "format_version": CHECKPOINT_FORMAT_VERSION,
            "family": self.family,
            "config": asdict(self.config),
            "state": state,
            "encoder": self.style_encoder.payload(),
            "extra": dict(self.extra if extra is None else extra),
        }

    @classmethod
    def from_payload(cls, payload: dict, source: str) -> "TokensGenerator":
        try:
            config = TokensConfig.from_dict(dict(payload["config"]), source)
            encoder = StyleEncoder.from_payload(payload["encoder"], source)
            state = {k: v.float() if v.is_floating_point() else v for k, v in payload["state"].items()}
            generator = cls(config, encoder, payload.get("extra"))
            generator.tokenizer.load_state_dict({k[10:]: v for k, v in state.items() if k.startswith("tokenizer.")})
            generator.prior.load_state_dict({k[6:]: v for k, v in state.items() if k.startswith("prior.")})
            generator.pose_bank = state["pose_bank"]
            generator.pose_style = state.get("pose_style", torch.zeros(len(generator.pose_bank), dtype=torch.long))
            generator.style_centroids = state.get("style_centroids", torch.zeros(0, encoder.embedding_dim))
        except (KeyError, TypeError, RuntimeError, AttributeError) as exc:
            raise ModelError(f"{source}: tokens checkpoint does not match its config ({str(exc).splitlines()[0]})") from None
        return generator
