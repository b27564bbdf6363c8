"""Issue 22 item 5: your styles, a folder per model.

One style name can be fitted for two models without overwriting (``<style dir>/<fingerprint>/NAME.json``);
``choreo styles --model M`` lists only what M can dance; the files of the shared folder of before are still
read, and ``choreo styles --migrate`` moves each into its model's folder without losing one.
Two random-init tiny models (no training, no research data) stand for two models.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from choreo.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def two_models(tmp_path_factory):
    """Two tiny GenDance models with different weights (so different fingerprints), and a coach clip."""
    import torch

    from choreo.generators import save_generator
    from choreo.generators.gendance import GenDance
    from choreo.generators.gendance.config import ModelConfig

    folder = tmp_path_factory.mktemp("two-models")
    paths = []
    for k in range(2):
        torch.manual_seed(k)
        save_generator(GenDance(ModelConfig.tiny()), folder / f"m{k}" / "model.pt")
        paths.append(folder / f"m{k}" / "model.pt")
    clip = folder / "robot.npy"
    np.save(clip, np.random.default_rng(0).normal(size=(60, 21, 2)).astype(np.float32))
    return paths, clip


@pytest.fixture()
def root(tmp_path, monkeypatch):
    monkeypatch.setenv("CHOREO_STYLE_DIR", str(tmp_path / "styles"))
    return tmp_path / "styles"


def _listed(output: str) -> list[str]:
    return [line.split("│")[1].strip() for line in output.splitlines() if line.startswith("│ ") and line.split("│")[1].strip()]


def _fingerprint(path) -> str:
    import choreo

    return choreo.load_model(path).fingerprint


def test_one_name_fitted_for_two_models_keeps_both(two_models, root):
    import choreo

    (a, b), clip = two_models
    fa, fb = _fingerprint(a), _fingerprint(b)
    assert fa != fb
    for model in (a, b):
        r = runner.invoke(app, ["fit-style", str(clip), "--name", "robot", "--model", str(model), "-q"])
        assert r.exit_code == 0, r.output
    files = sorted(p.relative_to(root).as_posix() for p in root.rglob("*.json"))
    assert files == sorted([f"{fa}/robot.json", f"{fb}/robot.json"])
    for model, fingerprint in ((a, fa), (b, fb)):
        assert json.loads((root / fingerprint / "robot.json").read_text())["model_fingerprint"] == fingerprint
        assert choreo.api.load_style("robot", choreo.load_model(model)).model_fingerprint == fingerprint
        r = runner.invoke(app, ["styles", "--model", str(model)], env={"COLUMNS": "200"})
        assert r.exit_code == 0, r.output
        assert _listed(r.output).count("robot") == 1 and "another model" not in r.output, r.output
    r = runner.invoke(app, ["fit-style", str(clip), "--name", "robot", "--model", str(a)])  # the same model again
    assert r.exit_code == 1 and "already exists" in r.output, r.output


def test_styles_lists_only_what_the_model_can_dance(two_models, root):
    (a, b), clip = two_models
    r = runner.invoke(app, ["fit-style", str(clip), "--name", "only-b", "--model", str(b), "-q"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["styles", "--model", str(a)], env={"COLUMNS": "200"})
    assert r.exit_code == 0, r.output
    assert "only-b" not in _listed(r.output)
    assert "not listed, fitted for another model: only-b" in " ".join(r.output.split()), r.output
    song = clip.with_name("song.wav")
    from choreo.synth import example_song, write_wav

    write_wav(song, example_song(seconds=2, bpm=120, sr=22050, seed=1), 22050)
    r = runner.invoke(app, ["generate", str(song), "--style", "only-b", "--model", str(a), "-o", str(root.parent / "out")])
    assert r.exit_code == 1 and "style 'only-b' is fitted for another model" in " ".join(r.output.split()), r.output


def test_styles_of_the_shared_folder_are_read_and_migrated_without_loss(two_models, root):
    import choreo

    (a, b), clip = two_models
    fa, fb = _fingerprint(a), _fingerprint(b)
    for model, name in ((a, "old-a"), (b, "old-b"), (a, "clash")):  # the layout of before: all in one folder
        r = runner.invoke(app, ["fit-style", str(clip), "--name", name, "--model", str(model), "-o", str(root / f"{name}.json"), "-q"])
        assert r.exit_code == 0, r.output
    (root / fa).mkdir()
    (root / fa / "clash.json").write_text((root / "old-a.json").read_text())  # another file where clash.json would go
    (root / "broken.json").write_text("{not json")
    before = {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*.json")}
    assert choreo.api.load_style("old-a", choreo.load_model(a)).model_fingerprint == fa  # still read where it is
    r = runner.invoke(app, ["styles", "--model", str(a)], env={"COLUMNS": "200"})
    assert r.exit_code == 0 and "old-a" in _listed(r.output) and "choreo styles --migrate" in r.output, r.output
    r = runner.invoke(app, ["fit-style", str(clip), "--name", "old-a", "--model", str(a)])  # would shadow it: refused
    assert r.exit_code == 1 and "already exists" in r.output, r.output

    r = runner.invoke(app, ["styles", "--migrate"], env={"COLUMNS": "200"})
    assert r.exit_code == 1, r.output  # two files were left where they are, each with its reason
    said = " ".join(r.output.split())
    assert f"{fa}/old-a.json" in said and f"{fb}/old-b.json" in said, said
    assert "left" in said and "clash.json" in said and "another file of that name" in said and "broken.json" in said, said
    assert (root / fa / "old-a.json").read_bytes() == before["old-a.json"] and not (root / "old-a.json").exists()
    assert (root / fb / "old-b.json").read_bytes() == before["old-b.json"]
    assert (root / "clash.json").is_file() and (root / "broken.json").is_file()  # nothing lost, nothing overwritten
    assert sorted(p.read_bytes() for p in root.rglob("*.json")) == sorted(before.values())
    assert choreo.api.load_style("old-b", choreo.load_model(b)).model_fingerprint == fb
    r = runner.invoke(app, ["styles", "--migrate"])
    assert r.exit_code == 1 and "moved" not in r.output  # run again: only the two it cannot move


def test_a_style_of_another_model_does_not_hide_the_shipped_one_of_its_name(root):
    """A `locking.json` of another model in your shared folder of before is passed over: --style locking
    reads the shipped one, and `styles` shows that one, not shadowed."""
    import choreo

    model = choreo.load_model("default")
    shipped = Path(model.choreo_styles_dir) / "locking.json"
    data = json.loads(shipped.read_text())
    data["model_fingerprint"] = "0" * 16
    root.mkdir()
    (root / "locking.json").write_text(json.dumps(data))
    assert choreo.api.load_style("locking", model).model_fingerprint == model.fingerprint
    assert choreo.api.style_sources("locking", model)[0]["path"] == str(shipped.resolve())
    r = runner.invoke(app, ["styles"], env={"COLUMNS": "200"})
    assert r.exit_code == 0, r.output
    rows = [line for line in r.output.splitlines() if line.startswith("│ locking")]
    assert len(rows) == 1 and "model's" in rows[0] and "shadowed" not in rows[0], r.output
    assert "fitted for another model: locking" not in r.output  # a usable one of that name is listed
