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
def tiny_model(two_style_data, tmp_path_factory) -> Path:
    from choreo.config import ModelConfig, tiny_train_config
    from choreo.train import train

    run = tmp_path_factory.mktemp("run")
    train(two_style_data, run, ModelConfig.tiny(), tiny_train_config(), seed=0, steps=STEPS)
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
    write_wav(path, example_song(seconds=25, bpm=120, sr=22050, seed=1), 22050)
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
    assert (tmp_path / "my-styles" / "robot.json").exists()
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
    assert "exactly one" in run()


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
