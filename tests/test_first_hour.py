"""Issue 22: the first hour of a new user, without a stumble.

Cheap mistakes are reported before the model loads (item 3): these run the real command in a fresh
process where importing torch ends it with exit code 99, so "checked before the model" is tested, not
timed. Then the help text (item 4) and the small oddities (item 7).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from choreo.cli import app

REPO = Path(__file__).resolve().parents[1]
runner = CliRunner()


@pytest.fixture()
def no_torch(tmp_path):
    """Run ``choreo ARGS...`` in a fresh process in ``tmp_path`` in which ``import torch`` exits 99."""
    fake = tmp_path / "fake-torch"
    fake.mkdir()
    (fake / "torch.py").write_text("import os\nos._exit(99)\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(fake), str(REPO)]), CHOREO_STYLE_DIR=str(tmp_path / "styles"))

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "choreo.cli", *args], cwd=tmp_path, env=env, capture_output=True,
                              text=True, timeout=60)

    return run


@pytest.fixture()
def song(tmp_path) -> Path:
    from choreo.synth import example_song, write_wav

    return write_wav(tmp_path / "song.wav", example_song(seconds=2, bpm=120, sr=22050, seed=1), 22050)


def test_a_style_typo_is_reported_before_the_model_loads(no_torch, song):
    r = no_torch("generate", str(song), "--style", "lockng")
    assert r.returncode == 1, r
    assert "unknown style 'lockng' (did you mean 'locking'?" in r.stderr and r.stderr.count("\n") == 1
    r = no_torch("generate", str(song), "--mix", "popping=0.5,lockng=0.5")
    assert r.returncode == 1 and "did you mean 'locking'?" in r.stderr, r


def test_one_npy_name_for_two_songs_is_reported_before_the_model_loads(no_torch, song, tmp_path):
    other = song.with_name("other.wav")
    other.write_bytes(song.read_bytes())
    r = no_torch("generate", str(song), str(other), "--style", "locking", "-o", "two.npy")
    assert r.returncode == 1 and "-o two.npy: one file name for 2 songs" in r.stderr, r
    r = no_torch("generate", str(song), "--style", "locking,popping", "-o", "two.npy")
    assert r.returncode == 1 and "one file name for 2 styles" in r.stderr, r


def test_a_missing_song_is_reported_before_the_model_loads(no_torch, tmp_path):
    r = no_torch("generate", "nosuch.wav", "--style", "locking")
    assert r.returncode == 1, r
    assert r.stderr == "error: nosuch.wav: no such file\n"  # one line, no progress bar before it
    r = no_torch("generate", "a.wav", "b.wav", "--style", "locking")
    assert r.returncode == 1 and "2 of 2 song(s) failed" in r.stderr and "b.wav: no such file" in r.stderr, r
    (tmp_path / "empty.wav").write_bytes(b"")
    r = no_torch("generate", "empty.wav", "--style", "locking")
    assert r.returncode == 1 and r.stderr == "error: empty.wav: empty file (0 bytes)\n", r
    (tmp_path / "notes.mp3").write_text("bring the speakers\nrehearsal at 7\n")  # a text file renamed .mp3
    r = no_torch("generate", "notes.mp3", "--style", "locking")
    assert r.returncode == 1 and r.stderr == "error: notes.mp3: a text file, not audio\n", r


def test_an_unknown_model_is_reported_before_anything_loads(no_torch, song):
    r = no_torch("generate", str(song), "--style", "locking", "--model", "graph-v9")
    assert r.returncode == 1 and "unknown model 'graph-v9'" in r.stderr, r


def test_a_resume_with_nothing_left_to_do_loads_nothing(no_torch, song, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    for style in ("locking", "hiphop"):
        for suffix in (".npy", ".json", ".mp4"):
            (out / f"song.{style}{suffix}").write_bytes(b"x")
    r = no_torch("generate", str(song), "--style", "locking,Hip-Hop", "--render", "-o", str(out), "--skip-existing")
    assert r.returncode == 0, r
    assert r.stderr.count("skipped") == 2 and "song.hiphop.npy (already there)" in r.stderr
    r = no_torch("generate", str(song), "--style", "locking", "--render", "--sheet", "-o", str(out), "--skip-existing")
    assert r.returncode == 99, r  # the .png is not there: that dance is made, so the model loads


def test_a_flag_given_a_value_says_so(tmp_path, song, monkeypatch):
    """`--render true`: "true" is taken as a song, and its error line says that --render takes no value."""
    monkeypatch.setenv("CHOREO_STYLE_DIR", str(tmp_path / "styles"))
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["generate", "true", "--style", "locking", "--render"])
    assert r.exit_code == 1 and "write --render, not --render true" in r.output, r.output


# Item 4: help text.
def test_flags_show_no_type_and_arguments_use_the_usual_notation():
    for command in ("generate", "render", "styles", "extract", "export", "fit-style", "evaluate", "train", "models"):
        r = runner.invoke(app, [command, "--help"], terminal_width=120)
        assert r.exit_code == 0, (command, r.output)
        assert "<bool>" not in r.output and "{" not in r.output.split("Usage:")[1].splitlines()[0], (command, r.output)
    usage = runner.invoke(app, ["generate", "--help"], terminal_width=120).output.split("Usage:")[1].splitlines()[0]
    assert usage.split() == ["choreo", "generate", "[OPTIONS]", "SONGS..."]
    usage = runner.invoke(app, ["inspect-styles", "--help"], terminal_width=120).output.split("Usage:")[1].splitlines()[0]
    assert usage.split()[-1] == "[STYLES]..."
    assert "<bool>" not in runner.invoke(app, ["--help"], terminal_width=120).output


def test_models_lists_the_registry_and_marks_the_default():
    from choreo.registry import default_model_name, registry

    r = runner.invoke(app, ["models"], terminal_width=200)
    assert r.exit_code == 0, r.output
    assert f"{default_model_name()} (default)" in r.output
    for name, entry in registry().items():
        assert name in r.output and entry.description[:30] in r.output
    import typer

    helps = {p.name: p.help for p in typer.main.get_command(app).commands["generate"].params}
    assert "`choreo models`" in helps["model"]
    assert helps["init_pose"].startswith("How the dance starts: 'random' (the default)") and "motion graph" in helps["init_pose"]


def test_quiet_prints_the_paths_written_one_a_line(tmp_path, song, monkeypatch):
    monkeypatch.setenv("CHOREO_STYLE_DIR", str(tmp_path / "styles"))
    out = tmp_path / "out dir"  # a space: the line is the path as it is
    r = runner.invoke(app, ["generate", str(song), "--style", "locking,popping", "--sheet", "--seed", "1", "-q", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert r.output.splitlines() == [str(out / f"song.{style}{ext}") for style in ("locking", "popping")
                                     for ext in (".npy", ".json", ".png")]


# Item 5: one seed rule for the CLI and the Python API.
def test_the_cli_and_the_api_make_the_same_dance_of_a_song_and_seed(tmp_path, song, monkeypatch):
    """`choreo generate song.wav --seed 7` and `choreo.generate("song.wav", ..., seed=7)` give the same poses
    (both derive the song's seed from the seed and the song's file name); another song name, another dance."""
    import json

    import choreo

    monkeypatch.setenv("CHOREO_STYLE_DIR", str(tmp_path / "styles"))
    r = runner.invoke(app, ["generate", str(song), "--style", "popping", "--seed", "7", "-q", "-o", str(tmp_path / "cli")])
    assert r.exit_code == 0, r.output
    cli = np.load(tmp_path / "cli" / "song.popping.npy")
    meta = json.loads((tmp_path / "cli" / "song.popping.json").read_text())
    dance = choreo.generate(song, "popping", seed=7)
    assert np.array_equal(dance.poses, cli)
    assert dance.metadata["seed"] == meta["seed"] == 7 and dance.metadata["song_seed"] == meta["song_seed"]
    assert dance.metadata["song_seed"] == choreo.api.song_seed(7, song)
    other = song.with_name("other.wav")
    other.write_bytes(song.read_bytes())
    assert not np.array_equal(choreo.generate(other, "popping", seed=7).poses, cli)  # one seed, a batch: a dance each


# Item 7: silent oddities.
def test_a_beatless_song_says_which_tempo_the_dance_keeps(tmp_path, monkeypatch):
    import numpy as np

    from choreo.synth import write_wav

    monkeypatch.setenv("CHOREO_STYLE_DIR", str(tmp_path / "styles"))
    silent = write_wav(tmp_path / "silent.wav", np.zeros(3 * 22050, np.float32), 22050)
    r = runner.invoke(app, ["generate", str(silent), "--style", "locking", "--seed", "1", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    said = " ".join(r.output.split())
    assert "silent.wav: no beats found" in said and "BPM grid" in said, said


def test_rendering_a_dances_json_points_to_its_npy(tmp_path):
    import json

    (tmp_path / "song.locking.npy").write_bytes(b"")
    (tmp_path / "song.locking.json").write_text(json.dumps({"choreo_version": "0.1.0", "model": "graph-v1", "style": "locking"}))
    r = runner.invoke(app, ["render", str(tmp_path / "song.locking.json")])
    assert r.exit_code == 1 and f"choreo render {tmp_path / 'song.locking.npy'}" in " ".join(r.output.split()), r.output


def test_styles_prints_short_whole_folders_below_the_table(tmp_path, monkeypatch):
    monkeypatch.setenv("CHOREO_STYLE_DIR", str(Path.home() / ".no-such-choreo-styles"))
    r = runner.invoke(app, ["styles"])
    assert r.exit_code == 0, r.output
    assert "yours:   ~/.no-such-choreo-styles/" in r.output and "  (none yet" in r.output  # its folder for this model
    rows = [line for line in r.output.splitlines() if line.startswith("│ locking")]
    assert len(rows) == 1 and "model's" in rows[0] and str(Path.home()) not in r.output


def test_an_overlay_shorter_than_its_video_says_what_it_leaves_out(tmp_path):
    """`render CLIP --over VIDEO` runs from the clip's first frame to its last: a video's fade-out with nobody
    in it (or a clip cut with --start/--end) is left out, and a note says so."""
    from types import SimpleNamespace

    import imageio_ffmpeg
    import numpy as np

    from choreo.cli.render import _overlay_span_note

    video = tmp_path / "class.mp4"
    writer = imageio_ffmpeg.write_frames(str(video), (64, 48), fps=30, quality=5, macro_block_size=16)
    writer.send(None)
    for _ in range(240):  # 8 s
        writer.send(np.zeros((48, 64, 3), np.uint8).tobytes())
    writer.close()
    clip = SimpleNamespace(poses=np.zeros((90, 21, 2), np.float32), music_offset_s=2.0)  # 2-5 s
    note = _overlay_span_note(video, clip)
    assert note is not None and "covers 2.0-5.0 s of class.mp4" in note, note
    assert "its first 2.0 s and its last 3.0 s are left out" in note, note
    whole = SimpleNamespace(poses=np.zeros((240, 21, 2), np.float32), music_offset_s=0.0)
    assert _overlay_span_note(video, whole) is None


def test_styles_does_not_offer_a_style_of_another_model(tmp_path, monkeypatch):
    """Issue 22 item 5: `choreo styles --model M` listed styles that M cannot dance; they are named in a note."""
    import json

    import choreo

    mine = tmp_path / "styles"
    mine.mkdir()
    shipped = Path(choreo.api.model_styles_dir("default")) / "popping.json"
    data = json.loads(shipped.read_text())
    data.update(name="robot", model_fingerprint="0" * 64)
    (mine / "robot.json").write_text(json.dumps(data))
    (mine / "waltz2.json").write_text(shipped.read_text())  # this model's: listed
    monkeypatch.setenv("CHOREO_STYLE_DIR", str(mine))
    r = runner.invoke(app, ["styles"])
    assert r.exit_code == 0, r.output
    names = [line.split("│")[1].strip() for line in r.output.splitlines() if line.startswith("│ ") and line.split("│")[1].strip()]
    assert "waltz2" in names and "robot" not in names, r.output
    assert "not listed, fitted for another model: robot" in " ".join(r.output.split())


def test_a_bad_choice_is_said_plainly(no_torch):
    r = no_torch("render", "dance.npy", "--camera", "bogus")
    assert r.returncode == 1 and len(r.stderr.splitlines()) == 1, r
    assert "'bogus' is not one of 'auto', 'follow', 'fixed'" in r.stderr and "Value error" not in r.stderr, r


def test_a_dance_of_infinities_is_not_called_nan(no_torch, tmp_path):
    np.save(tmp_path / "inf.npy", np.full((30, 21, 2), np.inf, np.float32))
    for command in (["render", "inf.npy"], ["export", "inf.npy", "--format", "csv"]):
        r = no_torch(*command)
        assert r.returncode == 1 and len(r.stderr.splitlines()) == 1 and "infinite" in r.stderr, r  # render: "are infinite"
