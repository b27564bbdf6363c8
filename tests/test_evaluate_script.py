"""benchmarks/evaluate_model.py end to end in --quick mode, on tiny models trained here on real clips.

The data folder is a hand-made layout in tmp_path: symlinks to four pack clips (popping, locking, anime,
waltz) and, beside the waltz clip, a synthesised drum loop as its music (nothing from the pack is copied,
and no real song has to be decoded). A second tiny model is trained on the same folder without the
locking clip: the leave-one-style-out row fits locking from its clips.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from choreo.generators.gendance.config import ModelConfig, tiny_train_config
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
    from choreo.generators.gendance.train import train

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
    no_locking = root / "data-no-locking"
    for style, clip in CLIPS.items():
        if style != "locking":
            (no_locking / style).mkdir(parents=True)
            for file in (data / style).iterdir():
                (no_locking / style / file.name).symlink_to(file.resolve())
    train(no_locking, root / "run-no-locking", ModelConfig.tiny(), config, cache_dir=root / "cache")
    return root, data


def test_quick_run_writes_tables_json_and_pictures(tiny_setup, capsys):
    root, data = tiny_setup
    script = load_script()
    out = root / "out"
    argv = ["--model", str(root / "run" / "model.pt"), "--label", "full", "--model", str(root / "run-no-locking" / "model.pt"),
            "--fit-styles-from-clips", "locking", "--data", str(data), "--cache", str(root / "cache"),
            "--out-dir", str(out), "--quick", "--tempi", "120", "--tempo-seconds", "8"]  # fmt: skip
    results = script.main(argv)
    printed = capsys.readouterr().out

    for heading in ("### Held-out music", "### Every style", "### Styles fitted from clips", "### Tempo following",
                    "### Targets of issue 10", "### Runtime"):  # fmt: skip
        assert heading in printed
    assert [m["label"] for m in results["models"]] == ["full", "run-no-locking"]  # --label, else the run folder
    held = results["held_out"]
    assert list(held) == ["real", "full", "full, no style embedding", "run-no-locking", "run-no-locking, no style embedding", "baseline"]
    assert [s["style"] for s in results["held_out_songs"]] == ["waltz"]  # the only clip with music
    n_real = held["real"]["summary"]["n_dances"]
    for name, row in held.items():
        assert row["summary"]["n_dances"] == n_real  # same songs, one seed in --quick
        bas = row["summary"]["bas"]
        assert 0.0 <= bas["own"] <= 1.0 and 0.0 <= bas["shifted"] <= 1.0
        assert all(np.isfinite(d["jitter"]) and 0.0 <= d["frozen_share"] <= 1.0 for d in row["dances"])
        assert np.isfinite(row["summary"]["swing_median"]) and row["summary"]["novelty"]["ratio"] > 0
    # generated dances are as long as the held-out music they were made for
    assert [d["frames"] for d in held["full"]["dances"]] == [d["frames"] for d in held["real"]["dances"]]
    # the same seeds for both models: the same baseline and real rows serve both
    assert [d["song"] for d in held["full"]["dances"]] == [d["song"] for d in held["run-no-locking"]["dances"]]
    rec, every = results["recognition"], results["every_style"]
    assert set(rec["held_out_real"]) >= set(CLIPS)
    for label in ("full", "run-no-locking"):
        model = every["models"][label]
        assert set(model["per_style"]) == set(CLIPS)  # every style fitted, locking too for the second
        assert all(0.0 <= v <= 1.0 for v in model["windows"].values())
        for style, row in model["per_style"].items():
            assert set(row["frozen_max_by_seed"]) == {"0"} and row["novelty"]["windows"] > 0
    assert every["models"]["full"]["per_style"]["locking"]["unseen"] is False
    assert every["models"]["run-no-locking"]["per_style"]["locking"]["unseen"] is True
    loso = results["loso"]["rows"]["run-no-locking"]["locking"]
    assert loso["unseen"] is True and loso["reference"] == "full"
    assert loso["reference_recognition"] == every["models"]["full"]["windows"]["locking"]
    assert [r["bpm"] for r in results["tempo"]["full"]] == [120, 120]  # click and drums
    names = [t["target"] for t in results["targets"]["run-no-locking"]]
    assert any(n.startswith("locking fitted from clips") for n in names)
    assert not any(n.startswith("locking fitted from clips") for n in (t["target"] for t in results["targets"]["full"]))
    assert all(t["met"] in (True, False) for ts in results["targets"].values() for t in ts)
    assert "yes" in printed or "**no**" in printed

    saved = json.loads((out / "results.json").read_text())
    assert saved["settings"]["quick"] is True and saved["targets"]["full"]
    for name in ("style-pca.png", "style-attention.png", "sheet-popping.png", "sheet-locking.png", "sheet-anime.png",
                 "run-no-locking-sheet-locking.png"):  # fmt: skip
        assert (out / name).stat().st_size > 1000

    # a model's numbers do not depend on the other models of the run
    alone = script.main(["--model", str(root / "run" / "model.pt"), "--label", "full", "--data", str(data), "--cache", str(root / "cache"),
                         "--out-dir", str(root / "alone"), "--quick", "--tempi", "120", "--tempo-seconds", "8"])  # fmt: skip
    capsys.readouterr()
    from choreo_eval.common import clean  # NaN -> None, so that equal results compare equal

    alone, both = clean(alone), clean(results)
    for row in ("full", "full, no style embedding", "baseline", "real"):
        assert alone["held_out"][row]["summary"] == both["held_out"][row]["summary"], row
    assert alone["every_style"]["models"]["full"] == both["every_style"]["models"]["full"]
    assert alone["every_style"]["baseline"] == both["every_style"]["baseline"]

    # an existing output is refused (before any work) unless --force
    with pytest.raises(SystemExit) as exc:
        script.main(argv)
    assert exc.value.code == 1
    assert "already exists" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        script.main(argv[:2] + ["--fit-styles-from-clips", "tango", "--data", str(data), "--out-dir", str(root / "other"), "--quick"])
    assert exc.value.code == 1 and "tango" in capsys.readouterr().err


def test_unstyled_row_calls_the_generator_with_a_zero_embedding():
    """Both generator signatures are served: the families' generate(music, embedding, *, seed) and the old one."""
    script = load_script()
    from choreo_eval.common import generate_unstyled

    class Music:
        features, beat_times = np.zeros((5, 36), np.float32), np.array([0.1])

    calls = []

    class New:
        style_encoder = type("E", (), {"embedding_dim": 3})()

        def generate(self, music, style_embedding, *, seed, init_pose=None, progress=None, style_strength=1.0):
            calls.append(("new", music, np.asarray(style_embedding).tolist(), seed))
            return np.zeros((5, 21, 2))

    class Old:
        config = type("C", (), {"style_gru_units": 2})()

        def generate(self, features, beat_times, style_embedding, init_pose=None, seed=None):
            calls.append(("old", features.shape, np.asarray(style_embedding).tolist(), seed))
            return np.zeros((5, 21, 2))

    music = Music()
    assert generate_unstyled(New(), music, 7).shape == (5, 21, 2)
    assert generate_unstyled(Old(), music, 8).shape == (5, 21, 2)
    assert calls == [("new", music, [0.0, 0.0, 0.0], 7), ("old", (5, 36), [0.0, 0.0], 8)]
    assert script is not None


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
    other["held_out"]["full"]["summary"]["fid_k"] = 123.25
    (tmp_path / "a.json").write_text(json.dumps(results))
    (tmp_path / "b.json").write_text(json.dumps(other))
    compare.main([f"one={tmp_path / 'a.json'}", f"two={tmp_path / 'b.json'}"])
    printed = capsys.readouterr().out
    rows = [line for line in printed.splitlines() if line.startswith("| **")]
    assert [r.split(" | ")[0] for r in rows] == ["| **one/full**", "| **one/run-no-locking**", "| **two/full**", "| **two/run-no-locking**"]
    assert "123.2" in rows[2] and "123.2" not in rows[0]
    n_targets = sum(len(ts) for ts in results["targets"].values())
    assert printed.count("(met)") + printed.count("(missed)") == 2 * n_targets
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
