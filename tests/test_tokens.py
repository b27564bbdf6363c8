"""The tokens family (VQ-VAE motion tokens + token prior): shapes, the KV-cache roll-out against the
training forward pass, classifier-free guidance, determinism, checkpoints, and real-data learning."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from choreo.audio import MusicFeatures
from choreo.errors import ModelError
from choreo.generators.base import FAMILIES, load_generator, save_generator
from choreo.generators.tokens import TokensConfig, TokensGenerator
from choreo.generators.tokens.prior import apply_rope, rope_matrices, rope_tables
from choreo.generators.tokens.train import DATA_CONFIG, TokensTrainConfig, tokenizer_eval, train_tokens
from choreo.style_encoder import EncoderConfig, StyleEncoder


def _music(frames: int, seed: int = 0) -> MusicFeatures:
    rng = np.random.default_rng(seed)
    return MusicFeatures(features=rng.standard_normal((frames, 36)).astype(np.float32), beat_times=np.arange(0.0, frames / 30 + 1, 0.5),
                         tempo=120.0, duration=frames / 30)  # fmt: skip


@pytest.fixture(scope="module")
def untrained() -> TokensGenerator:
    torch.manual_seed(0)
    return TokensGenerator(TokensConfig.tiny(), StyleEncoder(EncoderConfig.tiny()).eval())


@pytest.fixture(scope="module")
def pack_dir(shared_data, tmp_path_factory):
    """The real pack's clips that have no audio (AIST++, Motorica, the idol video: 6 styles): no music
    extraction, so it loads in seconds. A manifest of those clips beside links to the style folders."""
    import json

    source = shared_data / "coach-v1"
    manifest = json.loads((source / "manifest.json").read_text())
    manifest["clips"] = [c for c in manifest["clips"] if not c.get("audio")]
    root = tmp_path_factory.mktemp("pack")
    for style in {c["style"] for c in manifest["clips"]}:
        (root / style).symlink_to(source / style, target_is_directory=True)
    (root / "manifest.json").write_text(json.dumps(manifest))
    return root


@pytest.fixture(scope="module")
def pack(pack_dir):
    from choreo.data import TrainingData

    return TrainingData(pack_dir, DATA_CONFIG)


@pytest.fixture(scope="module")
def trained(pack, pack_dir, tmp_path_factory):
    """A tiny model trained for a few seconds on the real pack (both stages), with a tiny encoder."""
    run = tmp_path_factory.mktemp("tokens-run")
    torch.manual_seed(0)
    encoder = StyleEncoder(EncoderConfig.tiny())
    torch.save(encoder.payload(), run / "encoder.pt")
    cfg = dataclasses.replace(TokensTrainConfig.tiny(), tok_steps=60, prior_steps=60)
    generator = train_tokens(pack_dir, run, run / "encoder.pt", TokensConfig.tiny(), cfg, data=pack, log=lambda m: None)
    return generator, run, cfg


def test_registered():
    import choreo.generators

    assert choreo.generators.FAMILIES["tokens"] is FAMILIES["tokens"] is TokensGenerator


def test_rope_matrices_are_apply_rope():
    x = torch.randn(2, 3, 7, 16)
    cos, sin = rope_tables(torch.arange(7), 16)
    rot = rope_matrices(torch.arange(7), 16)
    per_position = (x[..., None, :] @ rot[:, 0]).squeeze(-2)  # each position by its own matrix
    assert torch.allclose(per_position, apply_rope(x, cos, sin), atol=1e-6)
    assert torch.allclose((x[..., None, :] @ rot[:, 2]).squeeze(-2), x)  # v is not rotated


def test_tokenizer_shapes(untrained):
    tok = untrained.tokenizer
    poses = torch.randn(3, 37, 42)
    ids = tok.encode(poses)
    assert ids.shape == (3, 10, untrained.config.groups) and ids.dtype == torch.int64
    assert int(ids.min()) >= 0 and int(ids.max()) < untrained.config.num_codes
    assert tok.decode(ids).shape == (3, 40, 42)


def test_cached_rollout_equals_the_training_forward_pass(untrained):
    """The generation path (one token at a time, a rolling KV cache of `context` entries, RoPE by matrix)
    computes exactly what training computes (band-masked causal attention) on a sequence 3x the context:
    the sliding window is not an approximation, so a long roll-out has no seam where the window moves."""
    prior, config = untrained.prior, untrained.config
    n, g, k = 3 * config.context, config.groups, config.num_codes
    torch.manual_seed(1)
    tokens = torch.randint(k, (1, n + 1, g))
    music = prior.music_steps(torch.randn(1, n * config.factor, 41))
    style = prior.style_vector(torch.randn(1, 32), 1)
    with torch.no_grad():
        full = prior(tokens[:, :-1], music, style, tokens[:, 1:])  # (1, n, G, K)
        caches, rot = prior.new_cache(1), rope_matrices(torch.arange(n), prior.d // config.heads)
        for t in range(n):
            x = (prior.embed_tokens(tokens[0, t]) + music[0, t] + style[0])[None, None]
            for block, cache in zip(prior.blocks, caches):
                x = block.step(x, rot[t], cache, t % config.context, min(t + 1, config.context))
            h = prior.ln_f(x[:, 0])
            step = torch.stack([prior.group_logits(h, tokens[:, t + 1], j) for j in range(g)], -2)
            assert torch.allclose(step[0], full[0, t], atol=1e-4), t


def test_same_seed_same_dance_other_seed_other_dance(untrained):
    music, emb = _music(90), np.random.default_rng(0).standard_normal(32).astype(np.float32)
    a = untrained.generate(music, emb, seed=3)
    assert a.shape == (90, 21, 2) and a.dtype == np.float32 and np.isfinite(a).all()
    assert np.array_equal(a, untrained.generate(music, emb, seed=3))
    assert not np.array_equal(a, untrained.generate(music, emb, seed=4))


def test_strength_zero_ignores_the_style(untrained):
    music, rng = _music(80), np.random.default_rng(1)
    e1, e2 = rng.standard_normal(32).astype(np.float32), 5 * rng.standard_normal(32).astype(np.float32)
    pose0 = untrained.sample_init_pose(0)
    a = untrained.generate(music, e1, seed=5, init_pose=pose0, style_strength=0.0)
    assert np.array_equal(a, untrained.generate(music, e2, seed=5, init_pose=pose0, style_strength=0.0))
    assert not np.array_equal(untrained.generate(music, e1, seed=5, init_pose=pose0), untrained.generate(music, e2, seed=5, init_pose=pose0))


def test_bad_inputs_are_model_errors(untrained):
    emb = np.zeros(32, np.float32)
    with pytest.raises(ModelError):
        untrained.generate(MusicFeatures(np.zeros((10, 5), np.float32), np.zeros(0), 0.0, 0.3), emb, seed=0)
    with pytest.raises(ModelError):
        untrained.generate(_music(20), np.zeros(7, np.float32), seed=0)
    with pytest.raises(ModelError):
        untrained.generate(_music(20), emb, seed=0, style_strength=-1.0)
    with pytest.raises(ModelError):
        untrained.generate(_music(20), emb, seed=0, init_pose=np.zeros((3, 2)))


def test_checkpoint_round_trip_same_dance(untrained, tmp_path):
    path = save_generator(untrained, tmp_path / "tokens.pt", extra={"note": "x"})
    payload = torch.load(path, weights_only=True)
    assert payload["format_version"] == 2 and payload["family"] == "tokens"
    assert all(v.dtype != torch.float32 for k, v in payload["state"].items())  # fp16 storage
    loaded = load_generator(path)
    assert isinstance(loaded, TokensGenerator) and loaded.extra == {"note": "x"}
    assert loaded.fingerprint == untrained.fingerprint
    music, emb = _music(70), np.random.default_rng(2).standard_normal(32).astype(np.float32)
    assert np.array_equal(loaded.generate(music, emb, seed=9, style_strength=2.0), untrained.generate(music, emb, seed=9, style_strength=2.0))


def test_tokenizer_learns_real_clips(pack):
    """A few steps on real train-split windows: the held-out (test-split) reconstruction improves and beats
    the constant train-mean pose (the tiny model does not yet beat each window's own mean pose; the real
    model does: see the report in extra["tokenizer_eval"])."""
    from choreo.generators.tokens.train import train_tokenizer

    config = dataclasses.replace(TokensConfig.tiny(), tok_channels=32, code_dim=16, num_codes=64)
    torch.manual_seed(0)
    generator = TokensGenerator(config, StyleEncoder(EncoderConfig.tiny()))
    _, _, pose_mean, pose_std = pack.statistics()
    generator.tokenizer.pose_mean.copy_(torch.from_numpy(pose_mean))
    generator.tokenizer.pose_std.copy_(torch.from_numpy(pose_std))
    before = tokenizer_eval(generator.tokenizer, pack, window=32, max_windows=150)
    cfg = dataclasses.replace(TokensTrainConfig.tiny(), tok_steps=250, tok_batch=16, tok_window=32, tok_lr=3e-3, warmup_steps=20, log_every=10**6)
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        train_tokenizer(generator, pack, cfg, Path(tmp), 0.0, lambda m: None)
    after = tokenizer_eval(generator.tokenizer, pack, window=32, max_windows=150)
    assert after["recon_error"] < 0.8 * before["recon_error"]
    assert after["recon_error"] < 0.8 * after["train_mean_pose_error"]


def test_trained_model_dances_a_long_song_without_seams(trained):
    generator, _, _ = trained
    config = generator.config
    window = config.context * config.factor  # frames the prior sees at once
    music = _music(8 * window, seed=3)
    emb = generator.style_encoder.embed(np.zeros((1, generator.window_frames, 21, 2), np.float32))[0]
    poses = generator.generate(music, emb, seed=1)
    assert poses.shape == (8 * window, 21, 2) and np.isfinite(poses).all()
    steps = np.linalg.norm(np.diff(poses, axis=0), axis=-1).mean(-1)  # mean joint step per frame
    inside_first = steps[: window - 1].max()
    assert steps[window:].max() <= 2.0 * inside_first  # nothing happens when the window starts to slide
    assert steps.mean() > 0  # it moves


def test_training_resumes_finished_stages(trained, pack, pack_dir):
    generator, run, cfg = trained
    again = train_tokens(pack_dir, run, run / "encoder.pt", TokensConfig.tiny(), cfg, data=pack, log=lambda m: None)
    music, emb = _music(60), np.zeros(32, np.float32)
    assert np.array_equal(again.generate(music, emb, seed=2), generator.generate(music, emb, seed=2))
    assert load_generator(run / "model.pt").extra["styles"] == list(pack.styles)


def test_start_pose_of_the_nearest_style(trained, pack):
    generator, _, _ = trained
    assert len(generator.style_centroids) == len(pack.styles) and len(generator.pose_style) == len(generator.pose_bank)
    for style in (0, len(pack.styles) - 1):
        pose = generator.sample_init_pose(np.random.default_rng(0), generator.style_centroids[style].numpy())
        rows = np.flatnonzero((generator.pose_bank.numpy() == pose.reshape(1, -1)).all(1))
        assert len(rows) and (generator.pose_style.numpy()[rows] == style).all()


def test_extra_records_the_shared_train_config(trained):
    """extra["train_config"] is the shared DataConfig (what benchmarks/evaluate_model.py rebuilds its data with)."""
    from choreo.data import DataConfig

    generator, _, cfg = trained
    assert DataConfig.from_dict(dict(generator.extra["train_config"])) == DATA_CONFIG
    assert generator.extra["tokens_train_config"]["prior_steps"] == cfg.prior_steps
