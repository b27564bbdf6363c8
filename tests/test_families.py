"""Generator families behind one interface: the style encoder artifact, the registry, the baseline and the
motion graph, on real pack clips (two styles) with a tiny encoder trained here."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from choreo.conditioning import MusicInput
from choreo.errors import ModelError

@pytest.fixture(scope="module")
def data(two_style_data):
    return two_style_data


@pytest.fixture(scope="module")
def encoder(tiny_encoder):
    return tiny_encoder


@pytest.fixture(scope="module")
def graph(tiny_graph):
    return tiny_graph


def _click_music(seconds: float, bpm: float) -> MusicInput:
    frames = int(seconds * 30)
    features = np.zeros((frames, 36), np.float32)
    beats = np.arange(0.25, seconds, 60.0 / bpm)
    features[np.round(beats * 30).astype(int).clip(0, frames - 1), 33] = 1.0  # rms pulses on the beats
    return MusicInput(features, beats)


def _style_mean(graph, style: str) -> np.ndarray:
    index = graph.bank.styles.index(style)
    return graph.move_embedding[graph.move_style == index].mean(0)


def test_encoder_is_an_artifact_of_its_own(encoder, data, tmp_path):
    from choreo.style_encoder import StyleEncoder

    clip = data.by_style["popping"][0]
    windows = clip.poses[0.0][: 3 * encoder.window_frames].reshape(3, encoder.window_frames, 21, 2)
    attention, embedding = encoder.style_attention(windows)
    assert attention.shape == (3, 4, 4) and np.allclose(attention.sum(-1), 1, atol=1e-5)
    np.testing.assert_allclose(encoder.embed_from_attention(attention), embedding, atol=1e-5)
    torch.save(encoder.payload(), tmp_path / "enc.pt")
    loaded = StyleEncoder.from_payload(torch.load(tmp_path / "enc.pt", weights_only=True), "enc.pt")
    assert loaded.fingerprint == encoder.fingerprint
    np.testing.assert_array_equal(loaded.embed(windows), embedding)


def test_contrastive_encoder_separates_the_two_styles(encoder, data):
    def embed(style):
        clip = data.by_style[style][0]
        poses = clip.poses[0.0][: clip.train_end].reshape(-1, 21, 2)
        w = encoder.window_frames
        return encoder.embed(np.stack([poses[s : s + w] for s in range(0, len(poses) - w, w)]))

    pop, wal = embed("popping"), embed("waltz")
    within = np.linalg.norm(pop - pop.mean(0), axis=1).mean() + np.linalg.norm(wal - wal.mean(0), axis=1).mean()
    assert np.linalg.norm(pop.mean(0) - wal.mean(0)) > within / 2


def test_every_family_is_registered_and_round_trips(graph, data, encoder, tmp_path):
    from choreo.generators import FAMILIES, load_generator, save_generator
    from choreo.generators.baseline import BaselineGenerator

    assert {"gendance", "baseline", "graph"} <= set(FAMILIES)
    music = _click_music(12, 120)
    style = _style_mean(graph, "popping")
    for model in (graph, BaselineGenerator.build(data, encoder)):
        path = save_generator(model, tmp_path / f"{model.family}.pt")
        loaded = load_generator(path)
        assert type(loaded) is type(model) and loaded.fingerprint == model.fingerprint
        a = model.generate(music, style, seed=4)
        assert a.shape == (len(music.features), 21, 2) and a.dtype == np.float32 and np.isfinite(a).all()
        np.testing.assert_array_equal(loaded.generate(music, style, seed=4), a)


def test_unknown_family_and_corrupt_file_are_one_line_errors(tmp_path):
    from choreo.generators import load_generator

    torch.save({"format_version": 2, "family": "nope", "config": {}, "state": {}}, tmp_path / "x.pt")
    with pytest.raises(ModelError, match="unknown generator family 'nope'"):
        load_generator(tmp_path / "x.pt")
    (tmp_path / "y.pt").write_bytes(b"not a model")
    with pytest.raises(ModelError, match="corrupt or not a choreo model"):
        load_generator(tmp_path / "y.pt")


def test_graph_same_seed_same_dance_new_seed_new_dance(graph):
    music = _click_music(20, 110)
    style = _style_mean(graph, "waltz")
    a, b = graph.generate(music, style, seed=1), graph.generate(music, style, seed=1)
    np.testing.assert_array_equal(a, b)
    assert np.abs(graph.generate(music, style, seed=2) - a).mean() > 0.05


def test_graph_style_chooses_the_moves_and_strength_zero_ignores_it(graph):
    music = _click_music(30, 120)
    pop, wal = _style_mean(graph, "popping"), _style_mean(graph, "waltz")
    # with the style: the moves come from the style's clips (waltz and popping moves differ in the bank)
    chosen = {}
    for name, emb in (("popping", pop), ("waltz", wal)):
        scores = graph.style_scores(emb, 1.0)
        top = np.argsort(scores)[-50:]
        chosen[name] = np.mean(graph.move_style[top] == graph.bank.styles.index(name))
    assert chosen["popping"] > 0.8 and chosen["waltz"] > 0.8
    np.testing.assert_array_equal(graph.generate(music, pop, seed=3, style_strength=0.0),
                                  graph.generate(music, wal, seed=3, style_strength=0.0))
    assert np.abs(graph.generate(music, pop, seed=3) - graph.generate(music, wal, seed=3)).mean() > 0.05
    with pytest.raises(ModelError, match="style-strength"):
        graph.generate(music, pop, seed=3, style_strength=-1)


def test_graph_whole_song_has_no_seams_and_never_stands_still(graph, data):
    from choreo.metrics import frozen_share

    music = _click_music(60, 128)
    dance = graph.generate(music, _style_mean(graph, "popping"), seed=0)
    step = np.linalg.norm(np.diff(dance, axis=0), axis=-1).max(-1)  # largest joint move per frame
    near_join = np.zeros(len(step), bool)
    for j in graph.last_plan["joins"]:
        near_join[max(0, j - 3) : j + 2] = True
    step = step[near_join]  # at the joins (inside a move, a double-time hit may be faster than any real frame)
    real = np.concatenate([c.poses[0.0][: c.train_end].reshape(-1, 21, 2) for c in data.by_style["popping"]])
    real_step = np.linalg.norm(np.diff(real, axis=0), axis=-1).max(-1)
    assert step.max() <= 1.5 * np.percentile(real_step, 99.9)  # joins are blended: no jump beyond the real moves'
    assert frozen_share(dance, 0.05) <= 0.02


def test_graph_puts_the_dance_on_the_song_beats(graph):
    from choreo.metrics import beat_alignment_report

    music = _click_music(40, 120)
    dance = graph.generate(music, _style_mean(graph, "popping"), seed=5)
    report = beat_alignment_report(dance, music.beat_times, 30, seed=0)
    assert report["own"] > report["shifted"]  # slow-downs land on the beats, not a quarter beat off


def test_graph_dances_a_users_own_style_from_its_clips(graph, data, tmp_path):
    """A style the bank has never seen, fitted from the user's clip: its moves join the graph and lead. The
    style file carries them: with the clip moved away, the same dance, bit for bit."""
    import choreo
    from choreo.styles import Style

    clip = data.by_style["waltz"][0]
    np.save(tmp_path / "mine.npy", clip.poses[0.0][: clip.train_end].reshape(-1, 21, 2))
    without_waltz = graph.__class__(graph.config, graph.style_encoder, _drop_style(graph.bank, "waltz"))
    style, failures = choreo.fit_style([tmp_path / "mine.npy"], "my-waltz", model=without_waltz)
    assert not failures and style.clips[0]["path"] == str((tmp_path / "mine.npy").resolve())
    assert 20 < style.fit_info["distinct_seconds"] <= clip.train_end / 30
    style.save(tmp_path / "my-waltz.json")
    assert str(tmp_path) not in (tmp_path / "my-waltz.json").read_text()  # no local paths in the shared file
    style = Style.load(tmp_path / "my-waltz.json")
    extended = without_waltz.with_style(style)
    assert extended is not without_waltz and "my-waltz" in extended.bank.styles
    assert without_waltz.with_style(style) is extended  # cached
    music = _click_music(30, 100)
    dance = choreo.generate("song", tmp_path / "my-waltz.json", model=without_waltz, seed=0, music=music)
    own = extended.bank.styles.index("my-waltz")
    assert {s["clip"] for s in dance.metadata["sources"]} <= set(extended.bank.names)
    used = {s["clip"]: s["seconds"] for s in dance.metadata["sources"]}
    assert used.get(style.moves[0]["name"], 0) > 0.7 * sum(used.values())  # the user's own moves lead
    (tmp_path / "mine.npy").unlink()  # the video moved away: nothing changes
    fresh = graph.__class__(graph.config, graph.style_encoder, without_waltz.bank)
    again = choreo.generate("song", tmp_path / "my-waltz.json", model=fresh, seed=0, music=music)
    np.testing.assert_array_equal(again.poses, dance.poses)
    assert own == fresh.with_style(Style.load(tmp_path / "my-waltz.json")).own_style


def _drop_style(bank, style: str):
    from choreo.generators.bank import ClipBank

    index = bank.styles.index(style)
    keep = [k for k in range(bank.n_clips) if bank.style_of[k] != index]
    poses = [bank.clip(k) for k in keep]
    starts = np.concatenate([[0], np.cumsum([len(p) for p in poses])])
    styles = [s for s in bank.styles if s != style]
    style_of = np.array([styles.index(bank.styles[bank.style_of[k]]) for k in keep])
    return ClipBank(np.concatenate(poses), starts, style_of, styles, [bank.names[k] for k in keep],
                    [bank.beats[k] for k in keep], [bank.window_embeddings[k] for k in keep], bank.window, bank.hop,
                    travel=[bank.travel[k] for k in keep], contacts=[bank.contacts[k] for k in keep],
                    sources=[bank.sources[k] for k in keep], skeleton=np.delete(bank.skeleton, index, axis=0))


def test_stage_loop_trains_checkpoints_resumes_and_skips(tmp_path):
    """choreo.generators.stages: a stage stops at its step cap, a finished stage is skipped (its result
    read back), an interrupted one resumes at its step with its optimiser state."""
    from choreo.generators.stages import LoopConfig, Stage, run_stage

    torch.manual_seed(0)
    x = torch.randn(64, 3)
    y = x @ torch.tensor([1.0, -2.0, 0.5])
    steps_seen = []

    def make(max_steps: int):
        model = torch.nn.Linear(3, 1)
        torch.nn.init.zeros_(model.weight)
        optimizer = torch.optim.SGD(model.parameters(), lr=0.1)

        def loss(step):
            steps_seen.append(step)
            value = ((model(x)[:, 0] - y) ** 2).mean()
            return value, f"mse {float(value.detach()):.4f}"

        return model, Stage("toy", model, optimizer, max_steps, 0.0, loss, lambda: {"mse": float(((model(x)[:, 0] - y) ** 2).mean().detach())})

    config = LoopConfig(warmup_steps=1, log_every=1000, eval_every=0, checkpoint_minutes=0.0)  # checkpoint every step
    model, stage = make(30)
    first = run_stage(stage, tmp_path, config, log=lambda m: None)
    assert first["steps"] == 30 and first["mse"] < 0.5 * float((y**2).mean())
    steps_seen.clear()
    again = run_stage(make(30)[1], tmp_path, config, log=lambda m: None)  # finished: skipped, same result
    assert again == first and steps_seen == []
    payload = torch.load(tmp_path / "toy-stage.pt", weights_only=True)
    payload.update(done=False, step=20)  # as if interrupted at step 20
    torch.save(payload, tmp_path / "toy-stage.pt")
    run_stage(make(30)[1], tmp_path, config, log=lambda m: None)
    assert steps_seen == list(range(20, 30))


def test_a_missing_or_corrupt_encoder_file_is_one_line(tmp_path):
    from choreo.style_encoder import load_encoder

    with pytest.raises(ModelError, match="style encoder file not found"):
        load_encoder(tmp_path / "nope.pt")
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(ModelError, match="corrupt or not a style encoder file"):
        load_encoder(tmp_path / "junk.pt")
