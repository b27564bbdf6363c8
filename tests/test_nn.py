"""The four networks and the losses: the paper's shapes, Eq. 1-3 invariants, chunked music encoding,
save -> load and the numpy inference API."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
import torch

from choreo.generators.gendance.config import ModelConfig
from choreo.constants import MUSIC_INPUT_DIM
from choreo.errors import ModelError
from choreo.conditioning import MusicInput, raw_music_input, rhythm_channels
from choreo.generators import load_generator as load_model, save_generator as save_model
from choreo.generators.gendance import GenDance
from choreo.generators.gendance.nets.music import MusicEncoder
from choreo.generators.gendance.nets.pose_vae import PoseVAE, kl_to_standard_normal
from choreo.style_encoder.network import contrastive_loss


@pytest.fixture(scope="module")
def paper_model():
    torch.manual_seed(0)
    return GenDance(ModelConfig()).eval()


def test_paper_shapes(paper_model):
    model, config = paper_model, ModelConfig()
    batch, frames = 3, 120
    poses = torch.randn(batch, frames, 42)
    z = model.style_learner.encoder(poses)
    assert z.shape == (batch, 128)  # d_gru
    assert model.style_learner.codebook.prototypes.shape == (10, 128)  # W
    attention, embedding = model.style_learner(poses)
    assert attention.shape == (batch, 4, 10) and embedding.shape == (batch, 128)
    convs = [m for m in model.style_learner.encoder.convs if isinstance(m, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [16, 32, 64]
    assert all(c.kernel_size == (3, 3) and c.stride == (2, 2) for c in convs)
    assert model.style_learner.encoder.gru.num_layers == 1 and model.style_learner.encoder.gru.hidden_size == 128
    music = model.music_encoder(torch.randn(batch, frames, MUSIC_INPUT_DIM))
    assert music.shape == (batch, frames, 128) and len(model.music_encoder.layers) == 4
    lstm = model.generator.lstm
    assert lstm.num_layers == 3 and lstm.hidden_size == 128
    assert (model.generator.head.in_features, model.generator.head.out_features) == (128, 42)
    out, _ = model.generator(music, embedding, torch.randn(batch, 42))
    assert out.shape == (batch, frames, 42)
    vae = model.pose_vae
    assert [l.out_features for l in vae.encoder if isinstance(l, torch.nn.Linear)] == [128, 32]  # mu + logvar of 16
    assert [l.out_features for l in vae.decoder if isinstance(l, torch.nn.Linear)] == [128, 42]
    assert vae.sample(5).shape == (5, 42)
    assert config.lambda_style == 1.0 and config.contrastive_margin == 2.0


def test_attention_is_convex_combination_of_projected_prototypes(paper_model):
    model = paper_model
    attention, embedding = model.style_learner(torch.randn(6, 120, 42))
    assert torch.all(attention >= 0)
    torch.testing.assert_close(attention.sum(-1), torch.ones(6, 4))
    codebook = model.style_learner.codebook
    values = codebook.value(codebook.prototypes).view(10, 4, 128)  # V_h(W) computed by hand: (P, H, D)
    expected = sum(attention[:, h] @ values[:, h] for h in range(4)) / 4
    torch.testing.assert_close(embedding, expected)
    # The numpy API uses the very same map.
    np.testing.assert_allclose(model.embed_from_attention(attention.detach().numpy()), embedding.detach().numpy(), atol=1e-6)


def test_contrastive_loss_equals_eq2_by_hand():
    e = torch.tensor([[0.0, 0.0], [3.0, 4.0], [0.6, 0.8], [1.0, 0.0]])
    labels = torch.tensor([0, 0, 1, 1])
    m = 2.0
    expected = []
    for i, j in itertools.combinations(range(4), 2):
        dis = math.dist(e[i].tolist(), e[j].tolist())
        y = 0 if labels[i] == labels[j] else 1
        expected.append(0.5 * ((1 - y) * dis**2 + y * max(0.0, m - dis) ** 2))
    # By hand: pairs (0,1) same: 25/2; (0,2) diff dis 1: 0.5; (0,3) diff dis 1: 0.5; (1,2) diff dis 4: 0;
    # (1,3) diff dis sqrt(20): 0; (2,3) same dis^2 0.8: 0.4.
    assert np.allclose(expected, [12.5, 0.5, 0.5, 0.0, 0.0, 0.4])
    assert contrastive_loss(e, labels, m).item() == pytest.approx(np.mean(expected), rel=1e-5)


def test_vae_kl_matches_closed_form_and_monte_carlo():
    mu = torch.tensor([[0.5, -1.0, 0.0]])
    logvar = torch.tensor([[0.0, math.log(0.25), math.log(4.0)]])
    by_hand = 0.5 * sum(m**2 + v - 1 - math.log(v) for m, v in zip([0.5, -1.0, 0.0], [1.0, 0.25, 4.0]))
    assert kl_to_standard_normal(mu, logvar).item() == pytest.approx(by_hand, rel=1e-6)
    q = torch.distributions.Normal(mu, (0.5 * logvar).exp())
    p = torch.distributions.Normal(torch.zeros(3), torch.ones(3))
    assert torch.distributions.kl_divergence(q, p).sum().item() == pytest.approx(by_hand, rel=1e-5)
    vae = PoseVAE(42, 128, 16)
    losses = vae.loss(torch.randn(8, 42), kl_weight=0.5)
    assert torch.isclose(losses["vae"], losses["vae_l1"] + 0.5 * losses["vae_kl"])


def test_blockwise_music_encoding_equals_dense_banded_attention():
    torch.manual_seed(1)
    encoder = MusicEncoder(MUSIC_INPUT_DIM, 16, layers=2, heads=2, ffn=16, band=5, dropout=0.0).eval()
    with torch.no_grad():
        for p in encoder.parameters():
            p.add_(torch.randn_like(p) * 0.1)  # non-zero relative biases too
        assert encoder(torch.randn(2, 0, MUSIC_INPUT_DIM)).shape == (2, 0, 16)
        for frames in (1, 4, 5, 6, 203):  # shorter than a block, exactly a block, ragged last block
            music = torch.randn(2, frames, MUSIC_INPUT_DIM)
            torch.testing.assert_close(encoder(music), encoder(music, dense=True), atol=1e-5, rtol=1e-5)
        music = torch.randn(2, 203, MUSIC_INPUT_DIM)
        whole = encoder(music)
        # the output at a frame does not depend on frames further than the receptive field
        far = music.clone()
        far[:, 100:] += 5.0
        changed = encoder(far)
    edge = 100 - encoder.receptive_field
    torch.testing.assert_close(changed[:, :edge], whole[:, :edge])
    assert not torch.allclose(changed[:, edge + 1 : 100], whole[:, edge + 1 : 100])


def test_rhythm_channels():
    beats = np.array([1.0, 1.5, 2.0, 3.0, 3.5])  # a skipped beat at 2.5
    r = rhythm_channels(beats, 150)
    assert r[30, 0] == 1 and r[45, 0] == 1 and r[75, 0] == 1 and r[70, 0] == 0  # 2.5 s skipped, filled in
    phase = np.mod(np.arctan2(r[:, 1], r[:, 2]) / (2 * np.pi), 1)
    assert phase[30] == pytest.approx(0.0, abs=1e-6) and phase[37] == pytest.approx(7 / 15, abs=1e-5)
    assert phase[82] == pytest.approx((82 / 30 - 2.5) / 0.5, abs=1e-5)  # the filled-in beat at 2.5 s
    assert r[20, 3] == 1 and r[10, 3] == 0  # covered from one period before the first beat
    assert phase[20] == pytest.approx(np.mod((20 / 30 - 1.0) / 0.5, 1), abs=1e-5)
    assert np.all(rhythm_channels(None, 10) == 0) and np.all(rhythm_channels(np.array([1.0]), 10) == 0)
    raw = raw_music_input(None, beats, 150)
    assert raw.shape == (150, MUSIC_INPUT_DIM) and np.all(raw[:, :36] == 0) and np.all(raw[:, 39] == 0)


@pytest.mark.parametrize("film", [False, True], ids=["paper", "film"])
def test_save_load_identical_and_generate_any_length(tmp_path, film):
    torch.manual_seed(2)
    model = GenDance(dataclasses.replace(ModelConfig.tiny(), style_film=film))
    if film:
        with torch.no_grad():  # FiLM starts at zero; make it matter
            model.generator.film.weight.normal_(0, 0.3)
    model.set_statistics(np.full(36, 0.5), np.full(36, 2.0), np.full(42, 0.1), np.full(42, 0.7))
    path = save_model(model, tmp_path / "m.pt", extra={"styles": ["a"]})
    loaded = load_model(path)
    assert loaded.fingerprint == model.fingerprint and loaded.extra == {"styles": ["a"]}
    rng = np.random.default_rng(0)
    features = rng.normal(size=(400, 36)).astype(np.float32)  # longer than a window and than a chunk
    windows = rng.normal(size=(3, model.window_frames, 21, 2)).astype(np.float32)
    attention, embedding = model.style_attention(windows)
    attention2, embedding2 = loaded.style_attention(windows)
    np.testing.assert_array_equal(attention, attention2)
    np.testing.assert_array_equal(embedding, embedding2)
    dance = model.generate(MusicInput(features, np.arange(0, 13, 0.5)), embedding[0], seed=3)
    assert dance.shape == (400, 21, 2) and dance.dtype == np.float32 and np.isfinite(dance).all()
    np.testing.assert_array_equal(dance, loaded.generate(MusicInput(features, np.arange(0, 13, 0.5)), embedding[0], seed=3))
    np.testing.assert_array_equal(model.sample_init_pose(5), loaded.sample_init_pose(5))
    assert model.generate(MusicInput(features[:1]), embedding[0], seed=0).shape == (1, 21, 2)


def test_load_model_refuses_bad_files(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        load_model(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(ModelError, match="corrupt"):
        load_model(tmp_path / "junk.pt")
    model = GenDance(ModelConfig.tiny())
    payload = {"format_version": 99, "config": {}, "model_state_dict": {}}
    torch.save(payload, tmp_path / "v99.pt")
    with pytest.raises(ModelError, match="version 99"):
        load_model(tmp_path / "v99.pt")
    from dataclasses import asdict

    torch.save({"format_version": 1, "config": asdict(ModelConfig()), "model_state_dict": model.state_dict()}, tmp_path / "mismatch.pt")
    with pytest.raises(ModelError, match="do not match"):
        load_model(tmp_path / "mismatch.pt")


def test_motion_energy_loss_is_phase_free_and_punishes_freezing():
    from choreo.generators.gendance.losses import motion_energy_loss

    t = torch.arange(61, dtype=torch.float32)[None, :, None] / 30
    target = torch.sin(2 * np.pi * 2 * t).expand(2, 61, 42).contiguous()
    mask = torch.ones(2, 61, 42)
    shifted = torch.sin(2 * np.pi * 2 * (t + 0.125)).expand(2, 61, 42).contiguous()  # a quarter period later
    frozen = target[:, :1].expand(2, 61, 42)
    assert motion_energy_loss(target, target, mask).item() == pytest.approx(0.0, abs=1e-6)
    assert motion_energy_loss(shifted, target, mask).item() < 0.05
    assert motion_energy_loss(frozen, target, mask).item() == pytest.approx(2.0, abs=1e-5)


def test_beat_accent_loss_is_zero_for_stops_on_the_beat_and_one_for_steady_motion():
    from choreo.generators.gendance.losses import beat_accent_loss

    frames = 120
    beats = torch.zeros(3, frames)
    beats[:, 10::15] = 1  # a beat every half second from music frame 10
    beats[2] = 0  # a window without beats is left out
    t = torch.arange(frames + 1, dtype=torch.float32)
    phase = (t - 1 - 10) / 15  # pose frame t+1 is music frame t
    stop_on_beat = (phase - torch.sin(2 * np.pi * phase) / (2 * np.pi))[:, None].expand(frames + 1, 42)  # speed 0 at beats
    steady = (t / 15)[:, None].expand(frames + 1, 42)
    poses = torch.stack([stop_on_beat, steady, stop_on_beat])
    per_window = [beat_accent_loss(poses[i : i + 1], beats[i : i + 1]).item() for i in range(2)]
    assert per_window[0] < 0.05 and per_window[1] == pytest.approx(1.0, abs=1e-4)
    assert beat_accent_loss(poses, beats).item() == pytest.approx(np.mean(per_window), abs=1e-5)
    assert beat_accent_loss(poses[2:], beats[2:]).item() == 0.0
    # half a beat late: the stops fall between the beats
    late = torch.roll(beats[:1], 7, dims=1)
    assert beat_accent_loss(poses[:1], late).item() > 1.5


def test_contrastive_loss_between_two_sets_by_hand():
    from choreo.style_encoder.network import contrastive_loss_between

    a = torch.tensor([[0.0, 0.0], [3.0, 0.0]])
    b = torch.tensor([[0.0, 1.0], [1.0, 0.0], [10.0, 0.0]])
    la, lb = torch.tensor([0, 1]), torch.tensor([0, 1, 1])
    pairs = []
    for i in range(2):
        for j in range(3):
            d = float(torch.dist(a[i], b[j]))
            pairs.append(0.5 * d * d if la[i] == lb[j] else 0.5 * max(0.0, 2.0 - d) ** 2)
    assert contrastive_loss_between(a, b, la, lb, 2.0).item() == pytest.approx(np.mean(pairs), abs=1e-6)


@pytest.mark.parametrize("film", [False, True], ids=["paper", "film"])
def test_numpy_rollout_equals_the_torch_forward_pass(film):
    from choreo.generators.gendance.nets.generator import DanceGenerator, rollout_numpy

    torch.manual_seed(3)
    generator = DanceGenerator(16, 8, 42, 24, 2, film=film).eval()
    if film:
        torch.nn.init.normal_(generator.film.weight, std=0.3)
    music, style, init = torch.randn(1, 150, 16), torch.randn(1, 8), torch.randn(1, 42)
    with torch.no_grad():
        expected, (h, c) = generator(music, style, init)
        first, state = rollout_numpy(generator, music[0, :70], style[0], init[0])
        second, (h2, c2) = rollout_numpy(generator, music[0, 70:], style[0], torch.from_numpy(first[-1]), state)
    np.testing.assert_allclose(np.concatenate([first, second]), expected[0].numpy(), atol=2e-5)
    np.testing.assert_allclose(h2, h[:, 0].numpy(), atol=2e-5)
    np.testing.assert_allclose(c2, c[:, 0].numpy(), atol=2e-5)


def test_film_makes_the_generator_depend_on_style_and_starts_neutral():
    from choreo.generators.gendance.nets.generator import DanceGenerator

    torch.manual_seed(4)
    generator = DanceGenerator(16, 8, 42, 24, 2, film=True).eval()
    music, init = torch.randn(1, 20, 16), torch.randn(1, 42)
    scale, shift = generator.film_parameters(torch.randn(2, 8))
    assert torch.all(scale == 1) and torch.all(shift == 0)  # zero-initialised: training starts from plain cells
    torch.nn.init.normal_(generator.film.weight, std=0.3)
    with torch.no_grad():
        generator.cells[0].weight_ih[:, 16:24] = 0  # no style at the input: only FiLM carries it
        a, _ = generator(music, torch.randn(1, 8), init)
        b, _ = generator(music, torch.randn(1, 8), init)
    assert (a - b).abs().max() > 1e-3


def test_beat_accent_loss_target_counts_only_the_excess():
    from choreo.generators.gendance.losses import beat_accent_loss

    beats = torch.zeros(1, 60)
    beats[:, 5::15] = 1
    steady = (torch.arange(61, dtype=torch.float32) / 15)[None, :, None].expand(1, 61, 42)
    assert beat_accent_loss(steady, beats, target=0.5).item() == pytest.approx(0.5, abs=1e-4)
    assert beat_accent_loss(steady, beats, target=1.5).item() == 0.0


def test_pose_spread_loss_is_phase_free_and_punishes_small_movement():
    from choreo.generators.gendance.losses import pose_spread_loss

    t = torch.arange(61, dtype=torch.float32)[None, :, None] / 30
    target = torch.sin(2 * np.pi * t).expand(2, 61, 42).contiguous()
    mask = torch.ones(2, 61, 42)
    shifted = torch.sin(2 * np.pi * (t + 0.3)).expand(2, 61, 42).contiguous()
    assert pose_spread_loss(target, target, mask).item() == pytest.approx(0.0, abs=1e-6)
    assert pose_spread_loss(shifted, target, mask).item() < 0.05  # the same size of movement, out of phase
    assert pose_spread_loss(0.5 * target, target, mask).item() == pytest.approx(0.5, abs=1e-4)  # half as large
    frozen = target[:, :1].expand(2, 61, 42) + 3.0
    assert pose_spread_loss(frozen, target, mask).item() == pytest.approx(1.0, abs=1e-3)
