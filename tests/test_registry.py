"""The model registry: names and paths resolve, a corrupted shipped file is refused."""

from __future__ import annotations

import json
import re

import pytest

from choreo.errors import ModelError
from choreo.registry import file_sha256, resolve_model


def _models_dir(tmp_path, payload: bytes, sha: str | None = None):
    (tmp_path / "tiny.pt").write_bytes(payload)
    registry = {
        "format_version": 1,
        "default": "tiny",
        "models": {"tiny": {"file": "tiny.pt", "sha256": sha or file_sha256(tmp_path / "tiny.pt")}},
    }
    (tmp_path / "registry.json").write_text(json.dumps(registry))
    return tmp_path


def test_name_and_default_resolve(tmp_path, monkeypatch):
    monkeypatch.setenv("CHOREO_MODELS_DIR", str(_models_dir(tmp_path, b"weights")))
    path, entry = resolve_model("default")
    assert path == tmp_path / "tiny.pt" and entry.name == "tiny"
    assert resolve_model("tiny")[0] == path


def test_corrupted_shipped_file_is_refused(tmp_path, monkeypatch):
    folder = _models_dir(tmp_path, b"weights")
    (folder / "tiny.pt").write_bytes(b"weightz")  # same size, one byte flipped
    monkeypatch.setenv("CHOREO_MODELS_DIR", str(folder))
    with pytest.raises(ModelError, match="sha256 does not match"):
        resolve_model("tiny")


def test_unknown_name_lists_available(tmp_path, monkeypatch):
    monkeypatch.setenv("CHOREO_MODELS_DIR", str(_models_dir(tmp_path, b"weights")))
    with pytest.raises(ModelError, match="available models: tiny"):
        resolve_model("nope")


def test_missing_path_and_run_folder(tmp_path, monkeypatch):
    monkeypatch.setenv("CHOREO_MODELS_DIR", str(_models_dir(tmp_path / "m" if (tmp_path / "m").mkdir() is None else tmp_path, b"w")))
    with pytest.raises(ModelError, match="no such model file"):
        resolve_model(tmp_path / "absent.pt")
    run = tmp_path / "run"
    run.mkdir()
    with pytest.raises(ModelError, match="is a directory"):
        resolve_model(run)
    (run / "model.pt").write_bytes(b"x")
    assert resolve_model(run)[0] == run / "model.pt"


def test_every_shipped_file_is_package_data():
    """A non-editable install copies only what pyproject's package-data globs match: every file of
    models/ (weights, registry, each model's style files) must match one of them."""
    import fnmatch
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    text = (root / "pyproject.toml").read_text()
    globs = re.findall(r'"([^"]+)"', re.search(r'"choreo\.models"\s*=\s*\[([^\]]*)\]', text.split("[tool.setuptools.package-data]")[1]).group(1))
    files = [p.relative_to(root / "models").as_posix() for p in (root / "models").rglob("*") if p.is_file() and "__pycache__" not in p.parts]
    missing = [f for f in files if f != "__init__.py" and not any(fnmatch.fnmatch(f, g) and f.count("/") == g.count("/") for g in globs)]
    assert files and not missing, f"not installed by `pip install .`: {missing} (globs {globs})"
    registry = json.loads((root / "models" / "registry.json").read_text())
    for entry in registry["models"].values():
        assert (root / "models" / entry["file"]).is_file() and any((root / "models" / entry["styles"]).glob("*.json"))


def test_every_python_package_is_installed():
    """pyproject lists its packages explicitly: a new subpackage (choreo/generators, choreo/metrics, ...)
    that is not listed would be missing from a non-editable install."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    listed = set(re.findall(r'"([^"]+)"', re.search(r"^packages = \[([^\]]*)\]", (root / "pyproject.toml").read_text(), re.M).group(1)))
    found = {".".join(p.parent.relative_to(root).parts) for p in (root / "choreo").rglob("__init__.py") if "__pycache__" not in p.parts}
    assert found <= listed, f"not in pyproject's packages: {sorted(found - listed)}"


# ------------------------------------------------------------------ a damaged checkpoint names its file (issue 21 item 10)


def _tiny_baseline_payload() -> dict:
    """A tiny untrained baseline (style encoder + motion bank of two random clips): written here, never committed."""
    import numpy as np

    from choreo.generators.bank import ClipBank
    from choreo.generators.baseline import BaselineConfig, BaselineGenerator
    from choreo.style_encoder import EncoderConfig, StyleEncoder

    encoder = StyleEncoder(EncoderConfig.tiny())
    rng = np.random.default_rng(0)
    window, hop = encoder.window_frames, 12
    clips = [rng.normal(0, 0.3, (window + 30, 21, 2)).astype(np.float16).astype(np.float32) for _ in range(2)]
    embeddings = [encoder.embed(np.stack([c[s : s + window] for s in range(0, len(c) - window + 1, hop)])) for c in clips]
    bank = ClipBank(np.concatenate(clips), np.array([0, len(clips[0]), 2 * len(clips[0])]), np.array([0, 1]), ["a", "b"],
                    ["a1", "b1"], [np.arange(0, 5, 0.5, dtype=np.float32)] * 2, embeddings, window, hop)
    return BaselineGenerator(BaselineConfig(bank_hop=hop), encoder, bank).payload()


def _poison(payload: dict, where: str) -> dict:
    if where == "encoder weight":
        name = next(k for k, v in payload["encoder"]["state"].items() if v.is_floating_point() and v.ndim == 2)
        payload["encoder"]["state"][name][0, 0] = float("nan")
        return payload
    if where == "bank poses":
        payload["state"]["poses"][5:9] = float("inf")
    elif where == "bank embeddings":
        payload["state"]["window_embeddings"][1][0, 0] = float("-inf")
    return payload


@pytest.mark.parametrize("where, names", [
    ("encoder weight", r"encoder\.state\.\S+ holds 1 NaN value"),
    ("bank poses", r"state\.poses holds 168 infinite value"),
    ("bank embeddings", r"state\.window_embeddings\[1\] holds 1 infinite value"),
])
def test_a_model_with_nan_or_infinite_values_is_refused_naming_its_file(tmp_path, where, names):
    import torch

    from choreo.generators import load_generator

    good = tmp_path / "good.pt"
    torch.save(_tiny_baseline_payload(), good)
    assert load_generator(good).bank.n_clips == 2  # the intact file loads
    bad = tmp_path / "tiny.pt"
    torch.save(_poison(torch.load(good, weights_only=True), where), bad)
    with pytest.raises(ModelError, match=rf"^{re.escape(str(bad))}: damaged model file: {names}"):
        load_generator(bad)


@pytest.mark.parametrize("change, said", [
    (lambda p: p["state"].update(hop=0), "hop 0 frames"),
    (lambda p: p["state"].update(window=0), "window 0"),
    (lambda p: p["state"]["starts"].__setitem__(-1, 5), "clip starts that do not cut"),
    (lambda p: p["state"]["style_of"].__setitem__(0, 7), "a style outside its 2 styles"),
    (lambda p: p["config"].update(bank_hop=0), "bank_hop is 0 .expected a whole number >= 1"),
    (lambda p: p["config"].update(bank_hop=float("nan")), "bank_hop is nan"),
])
def test_a_damaged_bank_layout_or_config_is_refused_naming_its_file(change, said):
    from choreo.generators import generator_from_payload

    payload = _tiny_baseline_payload()
    change(payload)
    with pytest.raises(ModelError, match=f"^tiny.pt: damaged model file: .*{said}"):
        generator_from_payload(payload, "tiny.pt")


def test_a_damaged_gendance_weight_is_refused_and_the_cli_says_it_in_one_line(tmp_path):
    import torch
    from typer.testing import CliRunner

    from choreo.cli import app
    from choreo.generators.gendance.config import ModelConfig
    from choreo.generators.gendance.model import GenDance

    payload = GenDance(ModelConfig.tiny()).payload()
    name = next(k for k, v in payload["state"].items() if v.is_floating_point())
    payload["state"][name].view(-1)[:3] = float("nan")
    path = tmp_path / "tiny.pt"
    torch.save(payload, path)
    (tmp_path / "clip.npy").write_bytes(b"")  # never read: the model is refused first
    result = CliRunner().invoke(app, ["fit-style", str(tmp_path / "clip.npy"), "--model", str(path), "-o", str(tmp_path / "s.json")])
    lines = result.output.strip().splitlines()
    assert result.exit_code == 1 and len(lines) == 1, result.output
    assert lines[0].startswith(f"error: {path}: damaged model file: state.{name} holds 3 NaN value"), result.output
    assert not (tmp_path / "s.json").exists()


def test_the_shipped_models_pass_the_check():
    """The motion graph's +inf transition costs ("no transition") are values, not damage."""
    import torch

    from choreo.generators.base import check_finite
    from choreo.registry import registry

    for entry in registry().values():
        check_finite(torch.load(entry.path, weights_only=True), str(entry.path))
