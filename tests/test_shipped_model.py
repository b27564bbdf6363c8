"""The shipped default model: it loads from the install, passes its sha256 check, and dances every
shipped style; dances follow their style, last the whole song and have no seams."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import choreo
from choreo.errors import ModelError
from choreo.registry import default_model_name, models_dir, registry


@pytest.fixture(scope="module")
def model():
    return choreo.load_model()


@pytest.fixture(scope="module")
def song(tmp_path_factory):
    from choreo.synth import example_song, write_wav

    path = tmp_path_factory.mktemp("song") / "song.wav"
    write_wav(path, example_song(seconds=24, bpm=112, sr=22050, seed=5), 22050)
    return path


@pytest.fixture(scope="module")
def music(song):
    return choreo.load_music(song)


def shipped_styles():
    entry = registry()[default_model_name()]
    return sorted(p.stem for p in entry.styles_dir.glob("*.json"))


def test_registry_lists_the_default_and_its_files_are_small():
    name = default_model_name()
    assert name in registry()
    total = sum(p.stat().st_size for p in models_dir().rglob("*") if p.is_file())
    assert total < 20 * 2**20, f"models/ is {total / 2**20:.1f} MB"
    assert {"popping", "locking", "anime"} <= set(shipped_styles())


def test_every_shipped_style_belongs_to_the_model_and_dances(model, song, music):
    speeds = {}
    for name in shipped_styles():
        dance = choreo.generate(song, name, model=model, seed=0, music=music)
        assert dance.poses.shape == (music.n_frames, 21, 2), name
        assert np.isfinite(dance.poses).all(), name
        speeds[name] = np.linalg.norm(np.diff(dance.poses, axis=0), axis=-1).mean()
        assert dance.metadata["frozen_share"] <= 0.02, (name, dance.metadata["frozen_share"])
    # every style dances (torso/frame; real dances: 0.02-0.07)
    assert min(speeds.values()) > 0.01, speeds


@pytest.mark.parametrize("name", sorted(registry()))
def test_every_shipped_model_loads_by_name_with_its_own_styles(name, song, music):
    entry = registry()[name]
    model = choreo.load_model(name)
    styles = sorted(p.stem for p in entry.styles_dir.glob("*.json"))
    assert {"popping", "locking", "anime"} <= set(styles)
    for style in styles:  # each style file belongs to this model (a file of another model is refused)
        assert choreo.load_style(style, model).model_fingerprint == model.fingerprint, (name, style)
    dance = choreo.generate(song, "popping", model=model, seed=0, music=music)
    assert dance.poses.shape == (music.n_frames, 21, 2) and dance.metadata["model"] == name


def test_dances_follow_their_style(model, song, music):
    """Generated dances embed nearer to their own style's mean than to another's (paper 5.4).
    (gendance-v1, the paper's recipe, failed this: 2 of 6; see the README.)"""
    from choreo.api import motion_windows

    styles = {name: choreo.load_style(name, model) for name in ("popping", "locking", "anime")}
    hits, total = 0, 0
    for name, style in styles.items():
        for seed in range(2):
            dance = choreo.generate(song, name, model=model, seed=seed, music=music)
            _, embedding = model.style_attention(motion_windows(dance.poses, model.window_frames))
            centre = embedding.mean(0)
            distances = {other: np.linalg.norm(centre - s.mean_embedding) for other, s in styles.items()}
            hits += min(distances, key=distances.get) == name
            total += 1
    assert hits >= total - 1, f"{hits}/{total} dances nearest to their own style"


def test_seamless_and_seeded(model, song, music):
    a = choreo.generate(song, "locking", model=model, seed=3, music=music)
    b = choreo.generate(song, "locking", model=model, seed=3, music=music)
    c = choreo.generate(song, "locking", model=model, seed=4, music=music)
    assert np.array_equal(a.poses, b.poses) and not np.allclose(a.poses, c.poses)
    assert len(a.poses) > 2 * model.window_frames
    step = np.linalg.norm(np.diff(a.poses, axis=0), axis=-1).mean(-1)
    # one continuous roll-out: no frame-to-frame jump stands out (e.g. at the generator's 300-frame chunks)
    assert step.max() < 4 * np.percentile(step, 95)


def test_corrupted_model_file_is_refused(tmp_path, monkeypatch):
    source = models_dir()
    for path in source.iterdir():
        if path.is_file():
            shutil.copy(path, tmp_path / path.name)
    entry = registry()[default_model_name()]
    corrupted = tmp_path / entry.path.name
    data = bytearray(corrupted.read_bytes())
    data[len(data) // 2] ^= 0xFF
    corrupted.write_bytes(bytes(data))
    monkeypatch.setenv("CHOREO_MODELS_DIR", str(tmp_path))
    with pytest.raises(ModelError, match="sha256"):
        choreo.load_model()
    json.loads((tmp_path / "registry.json").read_text())  # the registry itself is intact


def test_dances_are_recognised_by_the_independent_classifier(model, song, music, shared_data):
    """The default's popping, locking and anime dances, 8 seeds each, are classified as their style by
    choreo.metrics.StyleClassifier (hand-made features, trained here on the pack's real train-split
    windows only: not the model's own style learner), each dance in model space as those windows are:
    each style at least 2 of 8 (chance, 10 styles: 0.8), all together at least 16 of 24. (Not all: this
    classifier tells real held-out locking from hip-hop only half the time, and on this song it calls
    graph-v2's popping dances popping about half the time, krump most of the rest: 36 of 64 over four sets
    of 16 seeds, 5 to 13 of 16 a set; locking and anime 16 of 16. The 3 of 4 once asked of seeds 0-3 held
    for one lucky set of draws only: issue 22's one seed rule draws other ones.)"""
    from choreo import metrics as M
    from choreo.data import list_sources, split_point
    from choreo.motion_io import read_motion
    from choreo.skeleton import normalize

    windows, labels = [], []
    for source in list_sources(shared_data / "coach-v1"):  # motion only: no music is needed here
        poses = normalize(read_motion(source.motion_path).poses)[0]
        for window in M.split_windows(poses[: split_point(len(poses))], 4.0, 2.0, 30):
            windows.append(window)
            labels.append(source.style)
    classifier = M.StyleClassifier().fit(windows, labels, seed=0)
    recognised = {}
    for name in ("popping", "locking", "anime"):
        # in model space, as the classifier's real windows (the motion graph's dances travel; model space does not)
        dances = [normalize(choreo.generate(song, name, model=model, seed=seed, music=music).poses)[0] for seed in range(8)]
        predicted = classifier.predict(dances)
        recognised[name] = sum(p == name for p in predicted)
        assert recognised[name] >= 2, (name, predicted)
    assert sum(recognised.values()) >= 16, recognised


def test_generate_warns_about_a_still_dance_and_records_the_style_strength(song, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from choreo.cli import app
    from choreo.generators.graph import GraphGenerator

    runner = CliRunner()
    result = runner.invoke(app, ["generate", str(song), "--style", "popping", "--seed", "1", "--style-strength", "2", "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    meta = json.loads((tmp_path / "song.popping.json").read_text())
    assert meta["style_strength"] == 2.0 and meta["model_family"] == "graph" and meta["frozen_share"] <= 0.02
    assert "warning" not in result.output

    def still(self, music, style_embedding, **kwargs):  # a constructed dance that stands still
        return np.zeros((len(music.features), 21, 2), np.float32)

    monkeypatch.setattr(GraphGenerator, "generate", still)
    result = runner.invoke(app, ["generate", str(song), "--style", "popping", "-o", str(tmp_path / "still")])
    assert result.exit_code == 0 and "stands still for 100% of the song" in " ".join(result.output.split())
    result = runner.invoke(app, ["generate", str(song), "--style", "popping", "--style-strength", "-1", "-o", str(tmp_path / "bad")])
    assert result.exit_code == 1 and "--style-strength" in result.output
