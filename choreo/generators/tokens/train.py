"""Training of the tokens family: stage 1 the VQ-VAE tokenizer, stage 2 the token prior (tokenizer frozen).

    python -m choreo.generators.tokens.train DATA RUN_DIR --encoder ENC.pt [--tiny] [--minutes M] [--cache DIR]

Both stages train on style-balanced, augmented TRAIN-split windows of ``choreo.data.TrainingData`` (the
test split is only evaluated). Each stage stops at its step cap or its share of the wall-time budget,
whichever comes first (the learning rate follows a cosine over that progress), checkpoints itself to
``RUN_DIR/<stage>-stage.pt`` every few minutes and resumes from it when run again; the finished model
is ``RUN_DIR/model.pt`` (a checkpoint of format v2, family ``tokens``). The style encoder stays frozen:
the style embedding of a training window is the encoder's embedding of a reference window of its style
(a bank of augmented reference windows per style, embedded once), so at generation a style file's
sample (same encoder) means the same thing.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import torch
import torch.nn.functional as F

from ...data import DataConfig
from ...constants import HAS_AUDIO, NUM_AUDIO_FEATURES
from ...errors import ChoreoError
from ...style_encoder import StyleEncoder, load_encoder
from ..base import save_generator
from ..stages import LoopConfig, Stage, run_stage
from .family import POSE_BANK, TokensConfig, TokensGenerator


# augmentation of the shared sampler, without its x/y shift: a token should not spend its bits on where
# the (root-centred) figure stands; mirror, camera yaw and a little scale remain
DATA_CONFIG = DataConfig(shift_jitter=0.0, scale_jitter=0.03)


@dataclass(frozen=True)
class TokensTrainConfig:
    """How the two stages are trained."""

    minutes: float = 40.0  # wall-time budget of both stages together (None-like: <= 0 means no time limit)
    tokenizer_share: float = 0.33  # share of the budget for stage 1 (the rest: stage 2)
    tok_steps: int = 100_000  # step cap of stage 1
    tok_batch: int = 64  # windows per step
    tok_window: int = 64  # frames per window (a multiple of the downsampling factor)
    tok_lr: float = 1e-3  # AdamW peak learning rate of stage 1
    prior_steps: int = 100_000  # step cap of stage 2
    prior_batch: int = 32  # sequences per step
    prior_tokens: int = 64  # tokens per training sequence (> context: the sliding band is trained as generated)
    prior_lr: float = 5e-4  # AdamW peak learning rate of stage 2
    label_smoothing: float = 0.05  # of the token cross-entropy
    weight_decay: float = 0.01
    warmup_steps: int = 100
    embed_bank: int = 256  # augmented reference windows per style, embedded once by the frozen encoder
    checkpoint_minutes: float = 3.0  # write the stage checkpoint at least this often
    log_every: int = 50  # steps between log lines
    eval_every: int = 500  # steps between held-out (test-split) evaluations
    seed: int = 0

    @classmethod
    def tiny(cls) -> "TokensTrainConfig":
        return cls(minutes=0.0, tok_steps=40, tok_batch=16, tok_window=32, prior_steps=40, prior_batch=8, prior_tokens=12,
                   warmup_steps=5, embed_bank=8, log_every=10, eval_every=1000)  # fmt: skip


# ------------------------------------------------------------------------------------------ helpers
def style_bank(data, encoder: StyleEncoder, per_style: int, seed: int) -> list[torch.Tensor]:
    """Per style id, (per_style, D) embeddings of augmented train-split reference windows of that style."""
    rng = np.random.default_rng([seed, 7])
    found: dict[int, list[np.ndarray]] = {i: [] for i in range(len(data.styles))}
    window = encoder.window_frames
    while min(len(v) for v in found.values()) < per_style:
        batch = data.sample_batch(rng, 64, window=2, reference_window=window)
        emb = encoder.embed(batch["reference"].reshape(len(batch["reference"]), window, 21, 2))
        for s, e in zip(batch["style"], emb):
            if len(found[int(s)]) < per_style:
                found[int(s)].append(e)
        # styles with tiny sampling probability: draw them directly
        for i, v in found.items():
            if len(v) < per_style and data.style_probs[i] < 0.02:
                clips = data.by_style[data.styles[i]]
                refs = []
                for _ in range(16):
                    clip = clips[int(rng.integers(len(clips)))]
                    start = data._start(clip, window, "train", rng)
                    refs.append(data._cut(clip, start, window, rng, True))
                v.extend(encoder.embed(np.stack(refs).reshape(-1, window, 21, 2))[: per_style - len(v)])
    return [torch.from_numpy(np.stack(found[i])) for i in range(len(data.styles))]


def pose_bank(data, n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(n, 42) front-view train-split poses, style-balanced (style uniform, then clip by length, then frame),
    and the style index of each (n,)."""
    rng = np.random.default_rng([seed, 11])
    out, styles = [], []
    for _ in range(n):
        style = int(rng.integers(len(data.styles)))
        clips = data.by_style[data.styles[style]]
        lengths = np.array([c.train_end for c in clips], float)
        clip = clips[int(rng.choice(len(clips), p=lengths / lengths.sum()))]
        out.append(clip.poses[0.0][int(rng.integers(clip.train_end))])
        styles.append(style)
    return torch.from_numpy(np.stack(out).astype(np.float32)), torch.tensor(styles, dtype=torch.long)


def attach_start_poses(generator: TokensGenerator, data, bank: list[torch.Tensor], seed: int) -> None:
    """The pose bank (with its styles) and each style's mean reference embedding, for sample_init_pose."""
    generator.pose_bank, generator.pose_style = pose_bank(data, POSE_BANK, seed)
    generator.style_centroids = torch.stack([b.mean(0) for b in bank])


def prepare_music(raw: np.ndarray, rng: np.random.Generator, config: TokensConfig, augment: bool) -> torch.Tensor:
    """Raw music windows (B, T, 41) -> the same with conditioning dropout applied (see TokensConfig)."""
    raw = raw.copy()
    if augment:
        for b in range(len(raw)):
            if raw[b, :, HAS_AUDIO].any() and rng.random() < config.audio_drop:
                raw[b, :, :NUM_AUDIO_FEATURES] = 0.0
                raw[b, :, HAS_AUDIO] = 0.0
            if rng.random() < config.music_drop:
                raw[b] = 0.0
    return torch.from_numpy(raw)


# ------------------------------------------------------------------------------------------ stage 1
@torch.no_grad()
def tokenizer_eval(tokenizer, data, window: int = 64, max_windows: int = 400) -> dict:
    """Mean per-joint position error (model units, torso ~ 1) of decode(encode(x)) on test-split windows
    (front view, no augmentation), beside two constant-pose baselines: the window's own mean pose and the
    train-split mean pose."""
    items = data.windows("test", window, window)[:max_windows]
    if not items:
        return {}
    x = torch.from_numpy(np.stack([c.poses[0.0][s : s + window] for c, s in items]))
    was = tokenizer.training
    tokenizer.eval()
    ids = tokenizer.encode(x)
    y = tokenizer.decode(ids)[:, :window]
    tokenizer.train(was)

    def err(pred: torch.Tensor) -> float:
        return float((pred - x).view(len(x), window, 21, 2).norm(dim=-1).mean())

    used = int(torch.unique(ids).numel())
    return {
        "recon_error": err(y),
        "window_mean_pose_error": err(x.mean(1, keepdim=True).expand_as(x)),
        "train_mean_pose_error": err(tokenizer.pose_mean.expand_as(x)),
        "codes_used": used,
        "windows": len(items),
    }


def _loop(cfg: TokensTrainConfig) -> LoopConfig:
    return LoopConfig(warmup_steps=cfg.warmup_steps, log_every=cfg.log_every, eval_every=cfg.eval_every, checkpoint_minutes=cfg.checkpoint_minutes)


def train_tokenizer(generator: TokensGenerator, data, cfg: TokensTrainConfig, run_dir: Path, budget_s: float, log: Callable[[str], None]) -> dict:
    """Stage 1 (``choreo.generators.stages``): the VQ-VAE on windows of ``cfg.tok_window`` frames."""
    tok, config = generator.tokenizer, generator.config
    generator_t = torch.Generator().manual_seed(cfg.seed)

    def loss(step: int):
        rng = np.random.default_rng([cfg.seed, 1, step])
        batch = data.sample_batch(rng, cfg.tok_batch, window=cfg.tok_window - 1, reference_window=2)
        poses = torch.from_numpy(batch["poses"])
        recon, target, commit, info = tok(poses, generator_t)
        l_pose = (recon - target).abs().mean()
        l_vel = (recon.diff(dim=1) - target.diff(dim=1)).abs().mean()
        text = (f"pose {float(l_pose.detach()):.4f}  vel {float(l_vel.detach()):.4f}  commit {float(commit.detach()):.4f}  "
                f"perplexity {info['perplexity']:.0f}  restarted {info['restarted']}")  # fmt: skip
        return l_pose + config.velocity_weight * l_vel + config.commitment * commit, text

    optimizer = torch.optim.AdamW([p for p in tok.parameters()], lr=cfg.tok_lr, weight_decay=0.0)
    stage = Stage("tokenizer", tok, optimizer, cfg.tok_steps, budget_s, loss, lambda: tokenizer_eval(tok, data))
    return run_stage(stage, run_dir, _loop(cfg), log)


# ------------------------------------------------------------------------------------------ stage 2
def _prior_batch(generator: TokensGenerator, data, cfg: TokensTrainConfig, bank, rng, augment: bool, batch=None):
    """(prev tokens (B, S), targets (B, S), music steps (B, S, d), style vectors (B, d))."""
    config, prior = generator.config, generator.prior
    f, s = config.factor, cfg.prior_tokens
    frames = f * (s + 1)
    if batch is None:
        batch = data.sample_batch(rng, cfg.prior_batch, window=frames, reference_window=2)
    poses = torch.from_numpy(batch["poses"][:, 1:])  # (B, frames, 42), aligned with music
    tokens = generator.tokenizer.encode(poses)  # (B, S + 1, G)
    music = prior.normalize_music(prepare_music(batch["music"][:, f:], rng, config, augment))
    steps = prior.music_steps(music)
    style = torch.stack([bank[int(k)][int(rng.integers(len(bank[int(k)])))] for k in batch["style"]])
    drop = torch.from_numpy(rng.random(len(style)) < config.style_drop) if augment else None
    return tokens[:, :-1], tokens[:, 1:], steps, prior.style_vector(style, len(style), drop)


def _eval_batch(data, cfg: TokensTrainConfig, factor: int, max_windows: int = 64) -> Optional[dict]:
    frames = factor * (cfg.prior_tokens + 1)
    items = data.windows("test", frames + 1, frames + 1)
    if not items:
        return None
    rng = np.random.default_rng(123)
    items = [items[i] for i in sorted(rng.choice(len(items), min(max_windows, len(items)), replace=False))]
    return {
        "poses": np.stack([c.poses[0.0][s : s + frames + 1] for c, s in items]),
        "music": np.stack([c.music[s + 1 : s + frames + 1] for c, s in items]),
        "style": np.array([c.style_id for c, _ in items]),
    }


@torch.no_grad()
def prior_eval(generator: TokensGenerator, data, cfg: TokensTrainConfig, bank, eval_batch) -> dict:
    """Token cross-entropy and accuracy on fixed test-split sequences, with the style and with the null style."""
    if eval_batch is None:
        return {}
    prior = generator.prior
    was = prior.training
    prior.eval()
    rng = np.random.default_rng(5)
    prev, target, steps, style = _prior_batch(generator, data, cfg, bank, rng, False, eval_batch)
    out = {}
    for name, vec in (("styled", style), ("null", prior.style_vector(None, len(style)))):
        logits = prior(prev, steps, vec, target)
        out[f"ce_{name}"] = float(F.cross_entropy(logits.reshape(-1, prior.num_codes), target.reshape(-1)))
        out[f"acc_{name}"] = float((logits.argmax(-1) == target).float().mean())
    prior.train(was)
    return out


def train_prior(generator: TokensGenerator, data, cfg: TokensTrainConfig, run_dir: Path, budget_s: float, bank, log: Callable[[str], None]) -> dict:
    """Stage 2 (``choreo.generators.stages``): the token prior on the frozen tokenizer's tokens."""
    prior = generator.prior
    generator.tokenizer.eval()
    eval_batch = _eval_batch(data, cfg, generator.config.factor)

    def loss(step: int):
        rng = np.random.default_rng([cfg.seed, 2, step])
        prev, target, steps, style = _prior_batch(generator, data, cfg, bank, rng, True)
        logits = prior(prev, steps, style, target)
        value = F.cross_entropy(logits.reshape(-1, prior.num_codes), target.reshape(-1), label_smoothing=cfg.label_smoothing)
        accuracy = float((logits.argmax(-1) == target).float().mean())
        return value, f"ce {float(value.detach()):.4f}  acc {accuracy:.3f}"

    decay = [p for n, p in prior.named_parameters() if p.dim() >= 2 and "embedding" not in n]
    rest = [p for n, p in prior.named_parameters() if not (p.dim() >= 2 and "embedding" not in n)]
    optimizer = torch.optim.AdamW([{"params": decay, "weight_decay": cfg.weight_decay}, {"params": rest, "weight_decay": 0.0}], lr=cfg.prior_lr, betas=(0.9, 0.95))
    stage = Stage("prior", prior, optimizer, cfg.prior_steps, budget_s, loss, lambda: prior_eval(generator, data, cfg, bank, eval_batch))
    return run_stage(stage, run_dir, _loop(cfg), log)


# ------------------------------------------------------------------------------------------ both
def train_tokens(
    data_dir,
    run_dir,
    encoder_path,
    config: TokensConfig | None = None,
    train_config: TokensTrainConfig | None = None,
    cache_dir=None,
    data=None,
    log: Callable[[str], None] = print,
) -> TokensGenerator:
    """Both stages (resuming finished or interrupted ones from ``run_dir``) -> the generator, also saved
    as ``run_dir/model.pt``. ``data`` may pass an already loaded ``TrainingData`` of ``data_dir``."""
    from ...data import TrainingData

    config = config or TokensConfig()
    cfg = train_config or TokensTrainConfig()
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    encoder_path = Path(encoder_path)
    encoder = load_encoder(encoder_path)
    for p in encoder.parameters():
        p.requires_grad_(False)
    started = time.time()
    if data is None:
        data = TrainingData(data_dir, DATA_CONFIG, cache_dir=cache_dir)
    log(f"data: {data.summary()} ({time.time() - started:.0f} s)")
    generator = TokensGenerator(config, encoder)
    music_mean, music_std, pose_mean, pose_std = data.statistics()
    with torch.no_grad():
        generator.tokenizer.pose_mean.copy_(torch.from_numpy(pose_mean))
        generator.tokenizer.pose_std.copy_(torch.from_numpy(pose_std))
        generator.prior.music_mean.copy_(torch.from_numpy(music_mean))
        generator.prior.music_std.copy_(torch.from_numpy(music_std))
    # the checkpoint stores float16: train from float32 weights, round once at the end
    budget = cfg.minutes * 60.0
    tok_eval = train_tokenizer(generator, data, cfg, run_dir, budget * cfg.tokenizer_share, log)
    bank = style_bank(data, encoder, cfg.embed_bank, cfg.seed)
    log(f"style bank: {cfg.embed_bank} embeddings per style ({time.time() - started:.0f} s)")
    prior_budget = max(0.0, budget - (time.time() - started)) if budget > 0 else 0.0
    if budget > 0 and prior_budget < 60:
        prior_budget = 60.0
    prior_eval_result = train_prior(generator, data, cfg, run_dir, prior_budget, bank, log)
    attach_start_poses(generator, data, bank, cfg.seed)
    generator.round_weights()
    generator.extra = {
        "styles": list(data.styles),
        "encoder": str(encoder_path),
        "encoder_fingerprint": encoder.fingerprint,
        "tokenizer_eval": tok_eval,
        "prior_eval": prior_eval_result,
        "train_config": asdict(data.config),  # the shared data config (split, alignment, augmentation), as every family records it
        "tokens_train_config": asdict(cfg),
        "train_minutes": round((float(tok_eval.get("seconds", 0)) + float(prior_eval_result.get("seconds", 0))) / 60, 1),  # both stages
        "data": str(data_dir),
    }
    save_generator(generator, run_dir / "model.pt", force=True)
    log(f"wrote {run_dir / 'model.pt'} ({(run_dir / 'model.pt').stat().st_size / 1e6:.2f} MB, {time.time() - started:.0f} s in all)")
    return generator


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    parser.add_argument("run_dir")
    parser.add_argument("--encoder", required=True, help="style encoder file (scripts/train_encoder.py)")
    parser.add_argument("--tiny", action="store_true", help="tiny sizes and a few steps (smoke test)")
    parser.add_argument("--minutes", type=float, default=None, help="wall-time budget of both stages")
    parser.add_argument("--cache", default=None, help="music feature cache folder")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    config = TokensConfig.tiny() if args.tiny else TokensConfig()
    cfg = TokensTrainConfig.tiny() if args.tiny else TokensTrainConfig()
    cfg = replace(cfg, seed=args.seed)
    if args.minutes is not None:
        cfg = replace(cfg, minutes=args.minutes)
    try:
        train_tokens(args.data, args.run_dir, args.encoder, config, cfg, cache_dir=args.cache, log=lambda m: print(m, flush=True))
    except ChoreoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


if __name__ == "__main__":
    main()
