"""Style knowledge and generation end to end, with a tiny model trained here on two real styles.

The model is trained for a few hundred steps on a plain-layout folder of real pack clips (popping:
Motorica mocap with beats only; waltz: Dance with Melody mocap with its song), so the tests exercise
what users run: fit-style -> sample-style -> generate -> render, and every bad input on the way.
(Whether generated dances follow their style and have no seams is tested on the shipped model, in
test_shipped_model.py: a few hundred tiny steps learn the style clusters but not yet to dance.)
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from choreo.cli import app

runner = CliRunner()
STEPS = 240


@pytest.fixture(scope="session")
def two_style_data(shared_data, tmp_path_factory) -> Path:
    pack = shared_data / "coach-v1"
    root = tmp_path_factory.mktemp("two-styles")
    links = {
        "popping": ["popping/motorica-popping-d01.npz", "popping/motorica-popping-d02.npz"],
        "waltz": ["waltz/dwm-waltz-01.npz", "waltz/dwm-waltz-01.mp3", "waltz/dwm-waltz-04.npz", "waltz/dwm-waltz-04.mp3"],
    }
    for style, files in links.items():
        (root / style).mkdir()
        for rel in files:  # symlinks: nothing of the pack is copied
            os.symlink(pack / rel, root / style / Path(rel).name)
    return root


@pytest.fixture(scope="session")
def tiny_model(two_style_data, tmp_path_factory, music_feature_cache) -> Path:
    from choreo.generators.gendance.config import ModelConfig, tiny_train_config
    from choreo.generators.gendance.train import train

    run = tmp_path_factory.mktemp("run")
    # the waltz songs' features from the session's cache: the same files conftest's two_style_data reads
    train(two_style_data, run, ModelConfig.tiny(), tiny_train_config(), seed=0, steps=STEPS, cache_dir=music_feature_cache)
    return run / "model.pt"


@pytest.fixture(scope="session")
def styles(tiny_model, two_style_data, tmp_path_factory):
    import choreo

    model = choreo.load_model(tiny_model)
    out = tmp_path_factory.mktemp("styles")
    fitted = {}
    for name in ("popping", "waltz"):
        style, failures = choreo.fit_style([two_style_data / name], name, model)
        assert not failures
        style.save(out / f"{name}.json")
        fitted[name] = style
    return model, fitted, out


@pytest.fixture(scope="session")
def song(tmp_path_factory) -> Path:
    from choreo.synth import example_song, write_wav

    path = tmp_path_factory.mktemp("song") / "song.wav"
    # 12 s: still over the 10 s from which `--render` makes the video in parts (as a real song does)
    write_wav(path, example_song(seconds=12, bpm=120, sr=22050, seed=1), 22050)
    return path


def _style_windows(model, folder: Path) -> np.ndarray:
    from choreo.api import motion_windows, read_clips
    from choreo.skeleton import normalize

    clips, _ = read_clips([folder])
    return np.concatenate([motion_windows(normalize(m.poses)[0], model.window_frames) for _, m in clips])


def test_fitted_styles_are_separate_gaussians(styles, two_style_data):
    model, fitted, _ = styles
    embeddings = {}
    for name, other in (("popping", "waltz"), ("waltz", "popping")):
        attention, embeddings[name] = model.style_attention(_style_windows(model, two_style_data / name))
        # most coach windows of a style are nearer (Mahalanobis) to their own style's Gaussian
        assert np.mean(fitted[name].distance(attention) < fitted[other].distance(attention)) > 0.7, name
    # in embedding space the two styles are clusters far apart compared with their spread (paper Fig. 3)
    gap = np.linalg.norm(fitted["popping"].mean_embedding - fitted["waltz"].mean_embedding)
    spread = max(np.linalg.norm(e - e.mean(0), axis=1).mean() for e in embeddings.values())
    assert gap > 1.5 * spread, (gap, spread)


def test_samples_on_simplex_and_seeded(styles):
    import choreo

    model, fitted, folder = styles
    a1, e1 = choreo.sample_style(folder / "popping.json", 50, model=model, seed=3)
    a2, e2 = choreo.sample_style(folder / "popping.json", 50, model=model, seed=3)
    a3, _ = choreo.sample_style(folder / "popping.json", 50, model=model, seed=4)
    assert np.allclose(a1.sum(-1), 1.0) and (a1 > 0).all()
    assert np.array_equal(a1, a2) and np.array_equal(e1, e2)
    assert not np.allclose(a1, a3)
    assert e1.shape == (50, model.config.style_gru_units) and np.isfinite(e1).all()


def test_mix_lies_between(styles, song):
    import choreo

    model, fitted, folder = styles
    spec = [(str(folder / "popping.json"), 0.5), (str(folder / "waltz.json"), 0.5)]
    style = choreo.load_style(spec, model)
    a, b = fitted["popping"].mean, fitted["waltz"].mean
    assert np.allclose(style.mean, (a + b) / 2, atol=1e-6)


# ----------------------------------------------------------------------------------------------- CLI


def test_cli_fit_sample_generate_render(tiny_model, two_style_data, song, tmp_path, monkeypatch):
    monkeypatch.setenv("CHOREO_STYLE_DIR", str(tmp_path / "my-styles"))
    monkeypatch.chdir(tmp_path)
    m = str(tiny_model)
    r = runner.invoke(app, ["fit-style", str(two_style_data / "popping"), "--name", "robot", "--model", m])
    assert r.exit_code == 0, r.output
    assert r.output.startswith("wrote "), r.output  # not a terminal: no empty line where a bar was
    fingerprint = __import__("choreo").load_model(m).fingerprint  # your styles: a folder per model
    assert (tmp_path / "my-styles" / fingerprint / "robot.json").exists()
    r = runner.invoke(app, ["styles", "--model", m])
    assert r.exit_code == 0 and "robot" in r.output
    r = runner.invoke(app, ["sample-style", "robot", "-n", "4", "--seed", "1", "--model", m, "-o", "s.json"])
    assert r.exit_code == 0, r.output
    samples = json.loads((tmp_path / "s.json").read_text())
    assert np.asarray(samples["attention"]).shape[0] == 4
    r = runner.invoke(app, ["generate", str(song), "--style", "robot", "--seed", "5", "--model", m, "--render", "-q"])
    assert r.exit_code == 0, r.output
    for name in ("song.robot.npy", "song.robot.json", "song.robot.mp4"):
        assert (tmp_path / name).stat().st_size > 0, name
    meta = json.loads((tmp_path / "song.robot.json").read_text())
    assert meta["seed"] == 5 and meta["style"] == "robot"
    # the same command again refuses to overwrite, and says how to
    r = runner.invoke(app, ["generate", str(song), "--style", "robot", "--seed", "5", "--model", m])
    assert r.exit_code == 1 and "--force" in r.output


def test_cli_bad_style_inputs(styles, song, tiny_model, tmp_path, monkeypatch):
    monkeypatch.setenv("CHOREO_STYLE_DIR", str(tmp_path / "none"))
    monkeypatch.chdir(tmp_path)
    _, _, folder = styles
    m = str(tiny_model)

    def run(*args):
        r = runner.invoke(app, ["generate", str(song), *args, "--model", m, "-o", str(tmp_path / "out")])
        assert r.exit_code == 1, r.output
        assert "Traceback" not in r.output
        return r.output

    assert "unknown style 'salsa'" in run("--style", "salsa")
    broken = tmp_path / "broken.json"
    broken.write_text((folder / "popping.json").read_text()[:200])
    assert "broken.json" in run("--style", str(broken))
    other = json.loads((folder / "popping.json").read_text())
    other["model_fingerprint"] = "0" * 16
    (tmp_path / "other.json").write_text(json.dumps(other))
    assert "another model" in run("--style", str(tmp_path / "other.json"))
    assert "mix" in run("--mix", "popping=abc").lower()
    assert "sum" in run("--mix", f"{folder / 'popping.json'}=0,{folder / 'waltz.json'}=0").lower()
    assert "give --style" in run()  # --style (repeatable) and --mix may now be combined


def test_cli_batch_goes_on_past_a_bad_song(styles, song, tiny_model, tmp_path):
    _, _, folder = styles
    bad = tmp_path / "bad.wav"
    bad.write_bytes(b"")
    out = tmp_path / "dances"
    r = runner.invoke(app, ["generate", str(bad), str(song), "--style", str(folder / "waltz.json"), "--seed", "1", "--model", str(tiny_model), "-o", str(out)])
    assert r.exit_code == 1
    assert (out / "song.waltz.npy").exists() and not (out / "bad.waltz.npy").exists()
    assert "1 of 2 song(s) failed" in r.output and "bad.wav" in r.output


def test_cli_unwritable_output(styles, song, tiny_model, tmp_path):
    _, _, folder = styles
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = runner.invoke(app, ["generate", str(song), "--style", str(folder / "waltz.json"), "--model", str(tiny_model), "-o", str(blocker / "sub")])
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert "sub" in r.output


# ----------------------------------------------------------------------------- bad input, on an untrained model
# Refusing bad input needs no trained model: a random-init tiny one and a style fitted with it on random
# windows take seconds, where the trained tiny_model above takes minutes.


@pytest.fixture(scope="module")
def untrained(tmp_path_factory):
    """(model.pt, style 'wave' .json, a 2 s song) of a random-init tiny model."""
    import torch

    import choreo
    from choreo.generators.gendance.config import ModelConfig
    from choreo.generators import save_generator as save_model
    from choreo.generators.gendance import GenDance
    from choreo.styles import fit_style
    from choreo.synth import example_song, write_wav

    folder = tmp_path_factory.mktemp("untrained")
    torch.manual_seed(0)
    save_model(GenDance(ModelConfig.tiny()), folder / "model.pt")
    model = choreo.load_model(folder / "model.pt")
    windows = np.random.default_rng(0).normal(size=(8, model.window_frames, 21, 2)).astype(np.float32)
    attention, embeddings = model.style_attention(windows)
    fit_style(attention, "wave", model.fingerprint, embeddings).save(folder / "wave.json")
    write_wav(folder / "song.wav", example_song(seconds=2, bpm=120, sr=22050, seed=1), 22050)
    return folder / "model.pt", folder / "wave.json", folder / "song.wav"


def _one_line_error(result) -> str:
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 1, result.output
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    return lines[0]


def test_cli_generate_refuses_bad_options_once_before_any_song(untrained, tmp_path):
    model, style, song = untrained
    (tmp_path / "text.npy").write_text("not numpy")
    np.save(tmp_path / "nan-pose.npy", np.full((21, 2), np.nan, np.float32))
    out = tmp_path / "out"
    for args, words in (
        (["--spread", "-1"], "--spread"),
        (["--spread", "nan"], "--spread"),
        (["--seed", "-1"], "--seed"),
        (["--init-pose", str(tmp_path / "text.npy")], "no NumPy header"),
        (["--init-pose", str(tmp_path / "nan-pose.npy")], "NaN"),
        (["--init-pose", str(tmp_path / "missing.npy")], "missing.npy"),
        (["-o", str(out / "x.mp4")], "give a folder"),
    ):
        r = runner.invoke(app, ["generate", str(song), str(song), "--style", str(style), "--model", str(model), "-q", "-o", str(out), *args])
        assert words in _one_line_error(r), (args, r.output)  # one line, not one per song
        assert not out.exists(), args


def test_cli_generate_refuses_two_songs_that_would_write_one_file(untrained, tmp_path):
    model, style, song = untrained
    (tmp_path / "other").mkdir()
    twin = tmp_path / "other" / song.name
    twin.write_bytes(song.read_bytes())
    for songs, words in (([song, song], "given twice"), ([song, twin], "both would write")):
        r = runner.invoke(app, ["generate", *map(str, songs), "--style", str(style), "--model", str(model), "-q", "-o", str(tmp_path / "out"), "--force"])
        assert words in _one_line_error(r)
        assert not (tmp_path / "out").exists()


def test_cli_generate_mix_of_style_files_names_the_output_by_their_stems(untrained, tmp_path):
    model, style, song = untrained
    other = tmp_path / "calm.json"
    other.write_text(style.read_text())
    mix = f"{style}=0.7,{other}=0.3"
    r = runner.invoke(app, ["generate", str(song), "--mix", mix, "--model", str(model), "--seed", "3", "-q", "-o", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["song.wave70-calm30.json", "song.wave70-calm30.npy"]


def test_generate_api_validates_its_arguments(untrained):
    import choreo
    from choreo.api import read_init_pose
    from choreo.errors import ChoreoError, MotionError

    model_path, style, song = untrained
    model = choreo.load_model(model_path)
    with pytest.raises(ChoreoError, match="--seed"):
        choreo.generate(song, style, model=model, seed=-1)
    with pytest.raises(MotionError, match="NaN"):
        read_init_pose(np.full((21, 2), np.nan))
    with pytest.raises(ChoreoError, match="number of samples"):
        choreo.sample_style(style, 10**8, model=model)  # refused, not tens of GB allocated
    pose = np.zeros((21, 2), np.float32)
    pose[:, 1] = np.linspace(-1, 1, 21)
    dance = choreo.generate(song, style, model=model, seed=1, init_pose=pose)
    assert dance.metadata["init_pose"] == "array"  # not the array's repr


def test_cli_fit_style_refuses_names_that_are_not_file_names(untrained, tmp_path, monkeypatch):
    model, _, _ = untrained
    monkeypatch.setenv("CHOREO_STYLE_DIR", str(tmp_path / "styles"))
    clip = tmp_path / "clip.npy"
    np.save(clip, np.random.default_rng(0).normal(size=(40, 21, 2)).astype(np.float32))
    for args, words in (
        (["--name", "../evil"], "style name"),
        (["--name", "a/b"], "style name"),
        (["--name", "a=b"], "style name"),
        (["--out", str(tmp_path / "s.txt")], ".json"),
    ):
        r = runner.invoke(app, ["fit-style", str(clip), "--model", str(model), "-q", *args])
        assert words in _one_line_error(r), (args, r.output)
    assert not (tmp_path / "evil.json").exists() and not (tmp_path / "styles").exists()


def test_cli_sample_style_records_the_seed_it_drew(untrained, tmp_path):
    model, style, _ = untrained
    r = runner.invoke(app, ["sample-style", str(style), "-n", "2", "--model", str(model), "-o", str(tmp_path / "s.json")])
    assert r.exit_code == 0, r.output
    saved = json.loads((tmp_path / "s.json").read_text())
    again = runner.invoke(app, ["sample-style", str(style), "-n", "2", "--seed", str(saved["seed"]), "--model", str(model), "-o", str(tmp_path / "t.json")])
    assert again.exit_code == 0 and isinstance(saved["seed"], int)
    assert json.loads((tmp_path / "t.json").read_text())["attention"] == saved["attention"]


def test_cli_fit_style_of_the_current_folder_is_named_after_it(untrained, tmp_path, monkeypatch):
    model, _, _ = untrained
    monkeypatch.setenv("CHOREO_STYLE_DIR", str(tmp_path / "styles"))
    (tmp_path / "robot").mkdir()
    np.save(tmp_path / "robot" / "clip.npy", np.random.default_rng(0).normal(size=(60, 21, 2)).astype(np.float32))
    monkeypatch.chdir(tmp_path / "robot")
    r = runner.invoke(app, ["fit-style", ".", "--model", str(model), "-q"])
    assert r.exit_code == 0, r.output
    assert [p.relative_to(tmp_path / "styles").parts[1:] for p in (tmp_path / "styles").rglob("*.json")] == [("robot.json",)]


def test_interrupted_dance_save_leaves_neither_file(tmp_path, monkeypatch):
    from choreo.api import Dance

    dance = Dance(np.zeros((5, 21, 2), np.float32), 30, {"style": "x"})
    real_save = np.save

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "save", interrupted)
    with pytest.raises(KeyboardInterrupt):
        dance.save(tmp_path / "d.npy")
    assert list(tmp_path.iterdir()) == []  # no dance, no metadata, no temp files
    monkeypatch.setattr(np, "save", real_save)
    dance.save(tmp_path / "d.npy")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.json", "d.npy"]
    assert json.loads((tmp_path / "d.json").read_text()) == {"style": "x"}


def test_dance_save_refuses_a_json_dance_path(tmp_path):
    from choreo.api import Dance
    from choreo.errors import OutputError

    with pytest.raises(OutputError, match="written as .npy"):
        Dance(np.zeros((5, 21, 2), np.float32), 30, {}).save(tmp_path / "d.json")
    assert list(tmp_path.iterdir()) == []
