"""Training: the tiny config learns real windows, checkpoints resume exactly, the CLI and torchrun work."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from choreo.cli import app
from choreo.generators.gendance.config import ModelConfig, tiny_train_config
from choreo.data import TrainingData
from choreo.errors import ModelError, OutputError
from choreo.generators import load_generator as load_model
from choreo.generators.gendance import GenDance
from choreo.generators.gendance.train import train

TINY = ModelConfig.tiny()
TRAIN = replace(tiny_train_config(), vae_steps=20, eval_every=0, log_every=5, yaw_degrees=(0.0,))


@pytest.fixture(scope="module")
def layout(shared_data, tmp_path_factory):
    """A hand-made layout linking two real styles of the pack (symlinks: nothing is copied)."""
    root = tmp_path_factory.mktemp("train-data")
    pack = shared_data / "coach-v1"
    for style, name in [("locking", "motorica-locking-d02"), ("idol", "video2bvh-idol-cxk"), ("house", "aist-house-d19-mho0")]:
        (root / style).mkdir()
        (root / style / f"{name}.npz").symlink_to(pack / style / f"{name}.npz")
    return root


def test_tiny_model_overfits_a_handful_of_real_windows(layout):
    torch.manual_seed(0)
    config = replace(TRAIN, window=24)
    data = TrainingData(layout, config)
    model = GenDance(replace(TINY, style_window=24))
    model.set_statistics(*data.statistics())
    batch = {k: torch.from_numpy(v) for k, v in data.sample_batch(np.random.default_rng(0), 4, 24, 24, augment=False).items()}
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-2)
    losses, poses = [], []
    for _ in range(250):
        out = model(batch, teacher_forcing=0.5)
        optimizer.zero_grad()
        out["loss"].backward()
        optimizer.step()
        losses.append(out["loss"].item())
        poses.append(out["pose"].item())
    assert np.mean(losses[-5:]) * 10 <= losses[0], (losses[0], losses[-5:])
    assert np.mean(poses[-5:]) * 1.5 <= poses[0], (poses[0], poses[-5:])  # the energy term competes with it


def test_resume_gives_the_same_losses_as_an_uninterrupted_run(layout, tmp_path):
    whole = train(layout, tmp_path / "whole", TINY, TRAIN, seed=3, steps=12)
    assert (tmp_path / "whole" / "model.pt").is_file()
    part = train(layout, tmp_path / "part", TINY, TRAIN, seed=3, steps=12, stop_at_step=5)
    assert part["model_path"] is None and part["steps"] == 5
    resumed = train(layout, tmp_path / "part", TINY, TRAIN, resume=True)
    assert [h["loss"] for h in resumed["history"]] == [h["loss"] for h in whole["history"]]
    a, b = load_model(tmp_path / "whole" / "model.pt"), load_model(tmp_path / "part" / "model.pt")
    assert a.fingerprint == b.fingerprint
    assert a.extra["styles"] == ["house", "idol", "locking"]
    log = (tmp_path / "part" / "train.log").read_text()
    assert "resumed from step 5" in log
    records = [json.loads(line) for line in (tmp_path / "whole" / "metrics.jsonl").read_text().splitlines()]
    assert records[-1]["step"] == 12 and "pose" in records[-1]
    # refusing to overwrite, and a resume with another config
    with pytest.raises(OutputError, match="--resume"):
        train(layout, tmp_path / "whole", TINY, TRAIN, seed=3, steps=12)
    with pytest.raises(ModelError, match="another model config"):
        train(layout, tmp_path / "part", replace(TINY, lstm_units=16), TRAIN, resume=True)
    with pytest.raises(ModelError, match="another train config"):
        train(layout, tmp_path / "part", TINY, replace(TRAIN, lr=0.5), resume=True)
    with pytest.raises(OutputError, match="no checkpoint"):
        train(layout, tmp_path / "fresh", TINY, TRAIN, resume=True)


def test_cli_train_and_errors(layout, tmp_path):
    runner = CliRunner()
    config = tmp_path / "c.json"
    config.write_text(json.dumps({"base": "tiny", "train": {"vae_steps": 10, "eval_every": 4, "eval_windows": 4, "yaw_degrees": [0.0]}}))
    result = runner.invoke(app, ["train", str(layout), "-o", str(tmp_path / "run"), "--config", str(config), "--steps", "4", "--quiet"])
    assert result.exit_code == 0, result.output
    model = load_model(tmp_path / "run" / "model.pt")
    assert model.config == TINY
    result = runner.invoke(app, ["train", str(layout), "-o", str(tmp_path / "run"), "--config", str(config), "--steps", "4"])
    assert result.exit_code == 1 and "--resume" in result.output
    result = runner.invoke(app, ["train", str(tmp_path / "nowhere"), "-o", str(tmp_path / "r2"), "--config", "tiny"])
    assert result.exit_code == 1 and "not found" in result.output
    result = runner.invoke(app, ["train", str(layout), "-o", str(tmp_path / "r3"), "--config", "huge"])
    assert result.exit_code == 1 and "unknown config" in result.output


def test_torchrun_two_processes_write_one_checkpoint(layout, tmp_path):
    config = tmp_path / "c.json"
    config.write_text(json.dumps({"base": "tiny", "train": {"vae_steps": 5, "eval_every": 0, "batch_size": 4, "yaw_degrees": [0.0]}}))
    (tmp_path / "tmp").mkdir()  # torchrun's log folder (torchelastic_*) goes to $TMPDIR: this test's own
    env = {**os.environ, "OMP_NUM_THREADS": "1", "TMPDIR": str(tmp_path / "tmp")}
    command = [
        sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "--master-port", "29517",
        "-m", "choreo.cli", "train", str(layout), "-o", str(tmp_path / "ddp"), "--config", str(config), "--steps", "3", "--quiet",
    ]
    result = subprocess.run(command, capture_output=True, text=True, env=env, timeout=240)
    assert result.returncode == 0, result.stderr[-3000:]
    files = sorted(p.name for p in (tmp_path / "ddp").iterdir() if p.suffix == ".pt")
    assert files == ["checkpoint.pt", "model.pt"]
    model = load_model(tmp_path / "ddp" / "model.pt")
    assert model.extra["world_size"] == 2 and model.extra["steps"] == 3
    log = (tmp_path / "ddp" / "train.log").read_text()
    assert log.count("checkpoint at step 3") == 1  # one writer


def test_bad_train_options_and_unusable_data_leave_no_run_folder(tmp_path):
    runner = CliRunner()
    (tmp_path / "data" / "popping").mkdir(parents=True)
    (tmp_path / "data" / "popping" / "clip.npz").write_text("not a clip")
    for args, words in (
        (["--steps", "0"], "--steps"),
        (["--epochs", "-1"], "--epochs"),
        (["--epochs", "nan"], "--epochs"),
        (["--threads", "-2"], "--threads"),
        ([], "no usable clip"),  # data that holds nothing usable: refused, and the run folder removed again
    ):
        result = runner.invoke(app, ["train", str(tmp_path / "data"), "-o", str(tmp_path / "new" / "run"), "--config", "tiny", *args])
        lines = [line for line in result.output.splitlines() if line.strip()]
        assert result.exit_code == 1 and len(lines) == 1 and words in lines[0], (args, result.output)
        assert not (tmp_path / "new").exists(), args


def test_named_configs_and_the_json_base_default(tmp_path):
    from choreo.generators.gendance.config import ModelConfig, from_file, named_config

    assert named_config("choreo").model == ModelConfig.choreo() and named_config("paper").model == ModelConfig()
    assert ModelConfig.choreo().style_film and not ModelConfig().style_film
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"train": {"steps": 7}}))
    run = from_file(path)
    assert run.model == ModelConfig.choreo() and run.train.steps == 7  # base defaults to the shipped recipe
    path.write_text(json.dumps({"base": "paper", "model": {"lambda_beat": 0.5}}))
    assert from_file(path).model.lambda_beat == 0.5 and not from_file(path).model.style_film
