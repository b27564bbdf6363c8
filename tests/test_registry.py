"""The model registry: names and paths resolve, a corrupted shipped file is refused."""

from __future__ import annotations

import json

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
