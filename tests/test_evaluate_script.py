"""benchmarks/evaluate_model.py end to end in --quick mode, on a tiny model trained here on four real clips.

The data folder is a hand-made layout in tmp_path: symlinks to four pack clips (popping, locking, anime,
waltz) and, beside the waltz clip, a synthesised drum loop as its music (nothing from the pack is copied,
and no real song has to be decoded).
"""

from __future__ import annotations

import importlib.util
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from choreo.config import ModelConfig, tiny_train_config
from choreo.synth import drum_loop, write_wav

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "evaluate_model.py"
CLIPS = {"popping": "motorica-popping-d01", "locking": "motorica-locking-d02", "anime": "mmd-anime-wavefile", "waltz": "dwm-waltz-24"}


def load_script():
    spec = importlib.util.spec_from_file_location("evaluate_model", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def tiny_setup(tmp_path_factory, shared_data):
    from choreo.train import train

    root = tmp_path_factory.mktemp("evaluate")
    data = root / "data"
    for style, clip in CLIPS.items():
        (data / style).mkdir(parents=True)
        (data / style / f"{clip}.npz").symlink_to(shared_data / "coach-v1" / style / f"{clip}.npz")
    with np.load(shared_data / "coach-v1" / "waltz" / f"{CLIPS['waltz']}.npz") as z:
        seconds = len(z["keypoints"]) / 30 + 1.0
    write_wav(data / "waltz" / f"{CLIPS['waltz']}.wav", drum_loop(110, seconds, sr=22050), 22050)
    config = replace(tiny_train_config(), steps=8, vae_steps=10, yaw_degrees=(0.0,), num_threads=1, eval_every=1000)
    train(data, root / "run", ModelConfig.tiny(), config, cache_dir=root / "cache")
    return root, data


def test_quick_run_writes_tables_json_and_pictures(tiny_setup, capsys):
    root, data = tiny_setup
    script = load_script()
    out = root / "out"
    argv = ["--model", str(root / "run" / "model.pt"), "--data", str(data), "--cache", str(root / "cache"),
            "--out-dir", str(out), "--quick", "--tempi", "120", "--tempo-seconds", "8"]  # fmt: skip
    results = script.main(argv)
    printed = capsys.readouterr().out

    for heading in ("### Held-out music", "### Style recognisability", "### Tempo following", "### Targets of issue 6", "### Runtime"):
        assert heading in printed
    held = results["held_out"]
    assert set(held) == {"real", "choreo", "no style embedding", "baseline"}  # no ablation model given
    assert [s["style"] for s in results["held_out_songs"]] == ["waltz"]  # the only clip with music
    n_real = held["real"]["summary"]["n_dances"]
    for name, row in held.items():
        assert row["summary"]["n_dances"] == n_real  # same songs, one seed in --quick
        bas = row["summary"]["bas"]
        assert 0.0 <= bas["own"] <= 1.0 and 0.0 <= bas["shifted"] <= 1.0
        assert all(np.isfinite(d["jitter"]) and 0.0 <= d["frozen_share"] <= 1.0 for d in row["dances"])
    # generated dances are as long as the held-out music they were made for
    assert [d["frames"] for d in held["choreo"]["dances"]] == [d["frames"] for d in held["real"]["dances"]]
    rec = results["recognition"]
    assert set(rec["held_out_real"]) >= set(CLIPS)
    assert all(0.0 <= v <= 1.0 for v in rec["choreo"]["dances"].values())
    assert [r["bpm"] for r in results["tempo"]] == [120, 120]  # click and drums

    saved = json.loads((out / "results.json").read_text())
    assert saved["settings"]["quick"] is True and saved["targets"]
    for name in ("style-pca.png", "style-attention.png", "sheet-popping.png", "sheet-locking.png", "sheet-anime.png"):
        assert (out / name).stat().st_size > 1000

    # an existing output is refused (before any work) unless --force
    with pytest.raises(SystemExit) as exc:
        script.main(argv)
    assert exc.value.code == 1
    assert "already exists" in capsys.readouterr().err


def test_compare_models_tables_from_results_files(tiny_setup, tmp_path, capsys):
    """benchmarks/compare_models.py: the README's comparison table from two results.json files."""
    root, _ = tiny_setup
    results = json.loads((root / "out" / "results.json").read_text()) if (root / "out" / "results.json").exists() else None
    if results is None:
        pytest.skip("needs the quick run of the test above")
    spec = importlib.util.spec_from_file_location("compare_models", SCRIPT.parent / "compare_models.py")
    compare = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compare)
    other = json.loads(json.dumps(results))
    other["held_out"]["choreo"]["summary"]["fid_k"] = 123.25
    (tmp_path / "a.json").write_text(json.dumps(results))
    (tmp_path / "b.json").write_text(json.dumps(other))
    compare.main([f"one={tmp_path / 'a.json'}", f"two={tmp_path / 'b.json'}"])
    printed = capsys.readouterr().out
    rows = [line for line in printed.splitlines() if line.startswith("| **")]
    assert [r.split(" | ")[0] for r in rows] == ["| **one**", "| **two**"]
    assert "123.2" in rows[1] and "123.2" not in rows[0]
    assert printed.count("(met)") + printed.count("(missed)") == 2 * len(results["targets"])
    other["held_out_songs"] = []
    (tmp_path / "b.json").write_text(json.dumps(other))
    with pytest.raises(SystemExit, match="other held-out songs"):
        compare.main([f"one={tmp_path / 'a.json'}", f"two={tmp_path / 'b.json'}"])


def test_compare_models_refuses_a_file_that_is_not_results_json(tmp_path):
    spec = importlib.util.spec_from_file_location("compare_models", SCRIPT.parent / "compare_models.py")
    compare = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compare)
    (tmp_path / "other.json").write_text("{}")
    with pytest.raises(SystemExit, match="not the results.json"):
        compare.main([f"x={tmp_path / 'other.json'}"])
    with pytest.raises(SystemExit, match="not a readable results.json"):
        compare.main([f"x={tmp_path / 'missing.json'}"])
