"""The everyday workflow of issue 13, through the CLI where a user meets it, with the shipped model.

Each test names the friction item of issue 13 it shows fixed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from choreo.cli import app

runner = CliRunner()


@pytest.fixture(autouse=True)
def _own_style_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("CHOREO_STYLE_DIR", str(tmp_path / "my-styles"))


@pytest.fixture(autouse=True, scope="module")
def _model_file_read_once():
    """The shipped model's file is read once for the module, not once per command run here (0.5 s each, some
    thirty times): what every command does with the model is unchanged. The commands in a fresh process
    below read it as a user's do."""
    import choreo.generators as generators

    real, loaded = generators.load_generator, {}

    def once(path, *args, **kwargs):
        stat = Path(path).stat()
        key = (str(Path(path).resolve()), stat.st_mtime_ns, stat.st_size, args, tuple(sorted(kwargs.items())))
        if key not in loaded:
            loaded[key] = real(path, *args, **kwargs)
        return loaded[key]

    generators.load_generator = once
    yield
    generators.load_generator = real


@pytest.fixture(scope="module")
def song(tmp_path_factory) -> Path:
    from choreo.synth import example_song, write_wav

    path = tmp_path_factory.mktemp("song") / "song.wav"
    write_wav(path, example_song(seconds=4, bpm=120, sr=22050, seed=1), 22050)
    return path


def _meta(npy: Path) -> dict:
    return json.loads(npy.with_suffix(".json").read_text())


# 1. style names: case and hyphen variants, and "did you mean"
def test_style_names_accept_case_and_hyphens_and_suggest(song, tmp_path):
    r = runner.invoke(app, ["generate", str(song), "--style", "Hip-Hop", "--seed", "1", "-q", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert _meta(tmp_path / "song.hiphop.npy")["style"] == "hiphop"  # the file says the style's own name
    r = runner.invoke(app, ["generate", str(song), "--style", "cha-cha", "--style", "POPPING", "-q", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "song.chacha.npy").is_file() and (tmp_path / "song.popping.npy").is_file()
    r = runner.invoke(app, ["generate", str(song), "--style", "hip-hap", "-o", str(tmp_path)])
    assert r.exit_code == 1 and "did you mean 'hiphop'?" in r.output


# 2. several styles in one call, the music read once per song
def test_several_styles_in_one_call_read_the_music_once(song, tmp_path, monkeypatch):
    import choreo.api as api

    calls = tmp_path / "calls.txt"  # a file: the music may be read in the helper process
    real = api.load_music

    def counted(s, **kw):
        with calls.open("a") as f:
            f.write(f"{s}\n")
        return real(s, **kw)

    monkeypatch.setattr(api, "load_music", counted)
    r = runner.invoke(app, ["generate", str(song), "--style", "popping,waltz", "--style", "locking", "--seed", "2", "-q", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    for name in ("popping", "waltz", "locking"):
        assert _meta(tmp_path / f"song.{name}.npy")["style"] == name
    assert calls.read_text().splitlines() == [str(song)]
    r = runner.invoke(app, ["generate", str(song), "--style", "popping", "--style", "popping", "-o", str(tmp_path)])
    assert r.exit_code == 1 and "twice" in r.output


# 3a. a --mix that does not sum to 1 is renormalised, and says so
def test_mix_renormalisation_is_said(song, tmp_path):
    r = runner.invoke(app, ["generate", str(song), "--mix", "popping=0.7,waltz=0.5", "--seed", "1", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert "renormalised to popping 58%, waltz 42%" in r.output
    r = runner.invoke(app, ["generate", str(song), "--mix", "popping=0.7,waltz=0.3", "--seed", "1", "-o", str(tmp_path / "b")])
    assert r.exit_code == 0 and "renormalised" not in r.output


# 3b. a user style that shadows a shipped one: warned, shown in `styles`, its file recorded in the dance
def test_a_shadowing_user_style_is_warned_shown_and_recorded(shared_data, song, tmp_path):
    import choreo
    from choreo.io_utils import sha256_file
    from choreo.styles import user_style_dir

    r = runner.invoke(app, ["fit-style", str(shared_data / "coach-v1" / "locking")])
    assert r.exit_code == 0, r.output
    assert "shadow the shipped style" in " ".join(r.output.split())
    mine = user_style_dir() / choreo.load_model().fingerprint / "locking.json"  # your folder for this model
    assert mine.is_file()
    r = runner.invoke(app, ["styles"], env={"COLUMNS": "200"})
    assert r.exit_code == 0, r.output
    rows = [line for line in r.output.splitlines() if line.startswith("│ locking")]
    assert len(rows) == 2 and "wins" in rows[0] and "shadowed" in rows[1], r.output
    r = runner.invoke(app, ["generate", str(song), "--style", "locking", "--seed", "1", "-q", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    files = _meta(tmp_path / "song.locking.npy")["style_files"]
    assert files == [{"name": "locking", "path": str(mine.resolve()), "sha256": sha256_file(mine)}]


# 4. one seed, many songs: a seed per song from --seed and the song's file name, recorded
def test_each_song_of_a_batch_gets_its_own_seed(song, tmp_path):
    copy = tmp_path / "copy.wav"
    copy.write_bytes(song.read_bytes())
    out = tmp_path / "out"
    r = runner.invoke(app, ["generate", str(song), str(copy), "--style", "popping", "--seed", "7", "-q", "-o", str(out)])
    assert r.exit_code == 0, r.output
    a, b = _meta(out / "song.popping.npy"), _meta(out / "copy.popping.npy")
    assert a["seed"] == b["seed"] == 7 and a["song_seed"] != b["song_seed"]
    assert a["attention"] != b["attention"]
    assert not np.array_equal(np.load(out / "song.popping.npy"), np.load(out / "copy.popping.npy"))
    again = tmp_path / "again"  # the same --seed and file name: the same dance
    r = runner.invoke(app, ["generate", str(song), "--style", "popping", "--seed", "7", "-q", "-o", str(again)])
    assert r.exit_code == 0 and np.array_equal(np.load(again / "song.popping.npy"), np.load(out / "song.popping.npy"))
    assert _meta(again / "song.popping.npy")["song_seed"] == a["song_seed"]


def _has_audio(mp4: Path) -> bool:
    from choreo.errors import AudioError
    from choreo.video import probe_audio

    try:
        probe_audio(mp4)
    except AudioError:
        return False
    return True


# 5. extract once, generate many: the .music.npz knows its song, and the video has its sound
def test_features_remember_their_song_and_the_video_has_its_sound(song, tmp_path):
    from choreo.audio import MusicFeatures
    from choreo.io_utils import sha256_file

    wav = tmp_path / "tune.wav"
    wav.write_bytes(song.read_bytes())
    r = runner.invoke(app, ["extract", str(wav), "-o", str(tmp_path / "feats"), "-q"])
    assert r.exit_code == 0, r.output
    npz = tmp_path / "feats" / "tune.music.npz"
    music = MusicFeatures.load(npz)
    assert music.source == str(wav.resolve()) and music.source_sha256 == sha256_file(wav)
    r = runner.invoke(app, ["generate", str(npz), "--style", "popping", "--render", "--seed", "1", "-o", str(tmp_path / "a")])
    assert r.exit_code == 0, r.output
    assert "no sound" not in r.output
    meta = _meta(tmp_path / "a" / "tune.popping.npy")
    assert meta["song"] == str(wav.resolve()) and meta["music_features"] == str(npz.resolve())
    assert _has_audio(tmp_path / "a" / "tune.popping.mp4")
    wav.unlink()  # the song is gone: a silent video, and it says why
    r = runner.invoke(app, ["generate", str(npz), "--style", "popping", "--render", "--seed", "1", "-o", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    said = " ".join(r.output.split())
    assert "has no sound" in said and "not there any more" in said
    assert not _has_audio(tmp_path / "b" / "tune.popping.mp4")
    assert "no audio" in _meta(tmp_path / "b" / "tune.popping.npy")["song_note"]


# 6. a preview without a second command, and the .json in the "wrote" line
def test_generate_sheet_and_the_wrote_line_names_the_json(song, tmp_path):
    r = runner.invoke(app, ["generate", str(song), "--style", "popping", "--sheet", "--seed", "1", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    png = tmp_path / "song.popping.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    said = " ".join(r.output.split())
    assert "song.popping.json" in said and "song.popping.png" in said


# 9. a batch resumes with --skip-existing; 12. progress names the song and stage
def test_skip_existing_resumes_a_batch(song, tmp_path):
    other = tmp_path / "other.wav"
    other.write_bytes(song.read_bytes())
    out = tmp_path / "out"
    r = runner.invoke(app, ["generate", str(song), "--style", "popping", "--seed", "1", "-q", "-o", str(out)])
    assert r.exit_code == 0, r.output
    before = (out / "song.popping.npy").stat().st_mtime_ns
    r = runner.invoke(app, ["generate", str(song), str(other), "--style", "popping", "--seed", "1", "-o", str(out)])
    assert r.exit_code == 1 and "exists" in r.output  # without it, a rerun refuses
    r = runner.invoke(app, ["generate", str(song), str(other), "--style", "popping", "--seed", "1", "--skip-existing", "-o", str(out)])
    assert r.exit_code == 0, r.output
    said = " ".join(r.output.split())
    assert "skipped" in said and "wrote" in said and (out / "other.popping.npy").is_file()
    assert (out / "song.popping.npy").stat().st_mtime_ns == before


REPO = Path(__file__).resolve().parents[1]


def _readme_api_lines() -> list[str]:
    text = (REPO / "README.md").read_text()
    block = text.split("## Python API", 1)[1].split("\n\n", 2)[1]
    return [line[4:] for line in block.splitlines()]


# 10. the README's Python API snippet can be run twice; dir(choreo) lists the API; a short repr(Dance)
def test_the_readme_snippet_runs_twice(song, tmp_path, monkeypatch):
    import shutil

    monkeypatch.chdir(tmp_path)
    shutil.copy(song, tmp_path / "song.mp3")  # libsndfile reads the wav inside whatever the name
    code = "\n".join(_readme_api_lines())
    assert "choreo.generate(" in code and "force=True" in code
    for _ in range(2):
        scope: dict = {}
        exec(compile(code, "README.md", "exec"), scope)  # noqa: S102 - the README's own lines
    assert (tmp_path / "song.locking.mp4").is_file()
    text = repr(scope["dance"])
    assert text.startswith("Dance(") and "frames" in text and "seed=7" in text and len(text) < 200


def test_dir_choreo_lists_the_api():
    import choreo

    names = dir(choreo)
    for name in ("generate", "load_model", "load_style", "fit_style", "render", "Dance"):
        assert name in names


# 15. the skip message says where the data is looked for and how to point elsewhere
def test_the_skip_message_names_choreo_shared():
    from tests.conftest import SKIP_REASON  # noqa: I001

    assert "CHOREO_SHARED" in SKIP_REASON
    assert "CHOREO_SHARED" in (REPO / "README.md").read_text()


# 9. examples/batch.sh finds the project's venv, shows per-song progress and resumes
def test_batch_script_finds_the_venv_shows_progress_and_resumes(song, tmp_path):
    import os
    import shutil
    import subprocess
    import sys

    project = tmp_path / "project"
    (project / "examples").mkdir(parents=True)
    shutil.copy(REPO / "examples" / "batch.sh", project / "examples" / "batch.sh")
    venv_bin = project / ".venv" / "bin"
    venv_bin.mkdir(parents=True)
    shim = venv_bin / "choreo"  # the README's install puts choreo here; this one runs the choreo under test
    shim.write_text(f"#!/bin/sh\nexec {sys.executable} -m choreo.cli \"$@\"\n")
    shim.chmod(0o755)
    songs = tmp_path / "songs"
    songs.mkdir()
    shutil.copy(song, songs / "a.wav")
    env = {k: v for k, v in os.environ.items() if k != "CHOREO"}
    env["PATH"] = "/usr/bin:/bin"  # no choreo on PATH, no activated venv
    env["PYTHONPATH"] = str(REPO)
    run = lambda *args: subprocess.run(["bash", str(project / "examples" / "batch.sh"), *args], env=env, capture_output=True, text=True, timeout=300)  # noqa: E731
    first = run(str(songs), str(tmp_path / "out"), "popping")
    assert first.returncode == 0, first.stderr
    assert "1 song(s) x 1 style(s)" in first.stderr and "wrote" in first.stderr and "a.popping.mp4" in first.stderr
    shutil.copy(song, songs / "b.wav")
    again = run("--skip-existing", str(songs), str(tmp_path / "out"), "popping")
    assert again.returncode == 0, again.stderr
    assert "skipped" in again.stderr and "b.popping" in again.stderr
    assert (tmp_path / "out" / "b.popping.mp4").is_file()  # one folder for the batch: the names say the style


# 16. a fake .mp3 is "not an audio file", in plain words (no libsndfile "possibly a pipe?")
def test_a_fake_mp3_is_not_an_audio_file(tmp_path):
    fake = tmp_path / "fake.mp3"  # binary, not text (a text file is refused before the decoders: test_first_hour)
    fake.write_bytes(bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8)))
    r = runner.invoke(app, ["generate", str(fake), "--style", "popping", "-o", str(tmp_path)])
    assert r.exit_code == 1
    said = " ".join(r.output.split())
    assert "fake.mp3: not an audio file" in said and "pipe" not in said
    fake.write_text("this is not music\n" * 50)
    r = runner.invoke(app, ["generate", str(fake), "--style", "popping", "-o", str(tmp_path)])
    assert r.exit_code == 1 and "fake.mp3: a text file, not audio" in " ".join(r.output.split())


# 11. tables: `evaluate` prints whole dance names (two mixes stay apart); `styles` keeps its whole "where"
def test_tables_keep_whole_names(song, tmp_path):
    for mix in ("popping=0.7,waltz=0.3", "popping=0.7,waltz=0.2"):
        r = runner.invoke(app, ["generate", str(song), "--mix", mix, "--seed", "1", "-q", "-o", str(tmp_path)])
        assert r.exit_code == 0, r.output
    dances = sorted(tmp_path.glob("*.npy"))
    r = runner.invoke(app, ["evaluate", *map(str, dances)], env={"COLUMNS": "150"})
    assert r.exit_code == 0, r.output
    for dance in dances:
        assert dance.stem in r.output or dance.name in r.output, r.output
    r = runner.invoke(app, ["styles"], env={"COLUMNS": "100"})
    assert r.exit_code == 0
    import choreo

    shipped = str(choreo.load_model().choreo_styles_dir)
    from choreo.cli._common import short_path

    assert f"model's: {short_path(shipped)}" in r.output.splitlines(), r.output  # whole, below the table (issue 22)
    assert "…" not in r.output


# 12. progress of one song: its stages (music, dance, video) and the video in frames, not a bare 0/1 bar
def test_progress_names_the_stages(song, tmp_path, monkeypatch):
    import choreo.cli._common as common

    seen = []
    real = common.progress

    def spy(quiet=False, transient=False):
        bar = real(quiet, transient)
        add, update = bar.add_task, bar.update
        bar.add_task = lambda description, **kw: seen.append(description) or add(description, **kw)
        bar.update = lambda task, **kw: (seen.append(kw["description"]) if "description" in kw else None) or update(task, **kw)
        return bar

    import choreo.cli.generate as gen

    monkeypatch.setattr(gen, "progress", spy)
    r = runner.invoke(app, ["generate", str(song), "--style", "popping", "--render", "--seed", "1", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    text = " | ".join(seen)
    for stage in ("song.wav: music", "song.wav: popping: dance", "song.wav: popping: video", "frames"):
        assert stage in text, text


# 7. one name for one thing: --source-fps and --layout in extract, render and fit-style alike
def test_source_fps_and_layout_are_the_same_options_everywhere(song, tmp_path):
    r = runner.invoke(app, ["generate", str(song), "--style", "popping", "--seed", "1", "-q", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    clip = tmp_path / "clip.npy"
    np.save(clip, np.load(tmp_path / "song.popping.npy"))  # a plain .npy clip, no frame rate inside
    windows = {}
    for fps in ("30", "15"):  # read at 15 fps, the clip lasts twice as long: more style windows
        out = tmp_path / f"s{fps}.json"
        r = runner.invoke(app, ["fit-style", str(clip), "--layout", "choreo21", "--source-fps", fps, "-o", str(out), "-q"])
        assert r.exit_code == 0, r.output
        windows[fps] = json.loads(out.read_text())["n_windows"]
    assert windows["15"] > windows["30"]
    for command in (["fit-style", str(clip), "-o", str(tmp_path / "x.json")], ["render", str(clip), "-o", str(tmp_path / "x.mp4")],
                    ["extract", str(clip), "-o", str(tmp_path / "x")]):
        r = runner.invoke(app, [*command, "--source-fps", "0"])
        assert r.exit_code == 1 and "--source-fps" in r.output, (command, r.output)
        r = runner.invoke(app, [*command, "--layout", "bogus"])
        assert r.exit_code == 1 and "bogus" in r.output, (command, r.output)


# 8. a BVH's calibration T-pose is found and trimmed; --trim-start/--trim-end override it
def test_bvh_calibration_pose_is_trimmed(shared_data, tmp_path):
    from choreo.motion_io import read_motion
    from choreo.motion_io.calibration import t_pose_frames

    bvh = shared_data / "coach-v1" / "extra" / "bvh" / "motorica-popping-d01.bvh"  # opens in a T-pose
    whole = read_motion(bvh, trim_start=0, trim_end=0)
    assert t_pose_frames(whole.poses)[:30].all()
    trimmed = read_motion(bvh)
    start, end = trimmed.trimmed
    assert start >= 30 and len(trimmed.poses) == len(whole.poses) - start - end
    assert not t_pose_frames(trimmed.poses)[0]
    np.testing.assert_array_equal(trimmed.poses, whole.poses[start : len(whole.poses) - end])
    assert read_motion(bvh, trim_start=1.0, trim_end=0).trimmed == (30, 0)
    plain = shared_data / "coach-v1" / "popping" / "motorica-popping-d02.bvh"
    assert not plain.exists() or read_motion(plain).trimmed == (0, 0)
    windows = {}
    for name, extra in (("auto", []), ("kept", ["--trim-start", "0", "--trim-end", "0"])):
        out = tmp_path / f"{name}.json"
        r = runner.invoke(app, ["fit-style", str(bvh), "-o", str(out), "-q", *extra])
        assert r.exit_code == 0, r.output
        windows[name] = json.loads(out.read_text())["n_windows"]
    assert windows["auto"] < windows["kept"]
    r = runner.invoke(app, ["fit-style", str(bvh), "-o", str(tmp_path / "x.json"), "--trim-start", "1000"])
    assert r.exit_code == 1 and "leaves nothing" in r.output


def test_extract_trims_a_bvh_calibration_pose_unless_told(shared_data, tmp_path):
    from choreo.motion_io import read_motion

    bvh = shared_data / "coach-v1" / "extra" / "bvh" / "motorica-popping-d01.bvh"
    frames = {}
    for name, extra in (("auto", []), ("kept", ["--trim-start", "0"])):
        r = runner.invoke(app, ["extract", str(bvh), "-o", str(tmp_path / name), "-q", *extra])
        assert r.exit_code == 0, r.output
        frames[name] = len(read_motion(tmp_path / name / "motorica-popping-d01.motion.npz").poses)
    assert frames["auto"] < frames["kept"]


def test_generate_fast_renders_a_preview_and_needs_render(song, tmp_path):
    import cv2

    r = runner.invoke(app, ["generate", str(song), "--style", "popping", "--seed", "0", "--render", "--fast", "-o", str(tmp_path), "-q"])
    assert r.exit_code == 0, r.output
    cap = cv2.VideoCapture(str(tmp_path / "song.popping.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == len(np.load(tmp_path / "song.popping.npy"))
    cap.release()
    r = runner.invoke(app, ["generate", str(song), "--style", "popping", "--fast", "-o", str(tmp_path / "b")])
    assert r.exit_code == 1 and "--fast is for the video" in r.output


# ------------------------------------------------------------------ the fast path of `generate --render`


def _choreo(*args, **kw):
    """The real command in a fresh process (one thread at the start, so the music helper process runs)."""
    import os
    import subprocess
    import sys

    import signal

    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]), **kw.pop("env", {}))
    # as a user's terminal starts it: SIGHUP not ignored, even when this test run was started under nohup
    # (choreo keeps an ignored SIGHUP ignored, on purpose)
    reset = kw.pop("preexec_fn", None) or (lambda: signal.signal(signal.SIGHUP, signal.SIG_DFL))
    return subprocess.Popen([sys.executable, "-m", "choreo.cli", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=reset, **kw)  # fmt: skip


def _processes_mentioning(text: str) -> list[int]:
    found = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and text in (proc / "cmdline").read_bytes().decode(errors="replace"):
                found.append(int(proc.name))
        except OSError:
            continue
    return found


def test_generate_render_of_two_songs_in_a_fresh_process_is_the_api_dance_with_its_song(tmp_path):
    """Issue 13 speed: the music read in a second process, the song's AAC encoded beforehand and copied in,
    the video in two parts: the same dances as the Python API makes in one process, bit for bit, and
    videos of the dance's length with the song in them."""
    import choreo
    from choreo.synth import example_song, write_wav

    songs = [write_wav(tmp_path / f"{name}.wav", example_song(seconds=12, bpm=bpm, sr=22050, seed=k), 22050)
             for k, (name, bpm) in enumerate((("one", 118), ("two", 96)))]  # fmt: skip
    proc = _choreo("generate", *map(str, songs), "--style", "locking", "--seed", "5", "--render", "-o", str(tmp_path / "out"), "-q")
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert err == ""
    model = choreo.load_model("default")
    for song in songs:
        npy = tmp_path / "out" / f"{song.stem}.locking.npy"
        expected = choreo.generate(song, "locking", model=model, seed=5)  # the one seed rule
        assert np.array_equal(np.load(npy), expected.poses), song.name
        import imageio_ffmpeg

        frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(npy.with_suffix(".mp4")))
        assert frames == len(expected.poses) == 360
        from test_render import _audio_seconds

        assert _audio_seconds(npy.with_suffix(".mp4")) == pytest.approx(12.0, abs=0.06)
    assert not _processes_mentioning(str(tmp_path))  # the music helper ended with the command


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGHUP"])
def test_sigterm_during_generate_render_ends_the_helpers_and_leaves_nothing(tmp_path, signame):
    """Stopped while the video is being made: ended by the signal; the dance's outputs are one set, so none of
    them is left (no .npy, .json or video, no temp file), no helper process (the music reader) and no
    soundtrack or parts folder left in the temp dir."""
    import time

    from test_render import terminate_while_rendering

    from choreo.synth import example_song, write_wav

    # 60 s: the video (1800 frames, in parts, beside the song's soundtrack) takes seconds to make, so the
    # signal comes while all of it is under way; a longer song only makes the music and the dance take longer
    song = write_wav(tmp_path / "long.wav", example_song(seconds=60, bpm=120, sr=22050, seed=3), 22050)
    out = tmp_path / "out"
    # a temp dir of this run's own: any other choreo on the machine keeps its private folder in /tmp
    temp = tmp_path / "tmp"
    temp.mkdir()
    import signal

    proc = _choreo("generate", str(song), "--style", "locking", "--render", "-o", str(out), "-q", env={"TMPDIR": str(temp)})
    terminate_while_rendering(proc, out, getattr(signal, signame))  # SIGHUP: the terminal was closed
    assert sorted(p.name for p in out.iterdir()) == []
    time.sleep(0.2)
    assert not _processes_mentioning(str(tmp_path))
    assert sorted(p.name for p in temp.iterdir()) == []


def test_skip_existing_reads_nothing_ahead_for_a_song_that_is_done(tmp_path, monkeypatch):
    """--skip-existing: a song whose outputs are there is never read (not even ahead, in the helper)."""
    from choreo.audio.reader import MusicReader
    from choreo.synth import example_song, write_wav

    songs = [write_wav(tmp_path / f"s{k}.wav", example_song(seconds=4, bpm=100 + 10 * k, sr=22050, seed=k), 22050) for k in range(3)]
    r = runner.invoke(app, ["generate", str(songs[0]), "--style", "locking", "--seed", "1", "-q", "-o", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    queued, real = [], MusicReader.ahead
    monkeypatch.setattr(MusicReader, "ahead", lambda self, song, harmony=True: queued.append(Path(song).name) or real(self, song, harmony))
    r = runner.invoke(app, ["generate", *map(str, songs), "--style", "locking", "--seed", "1", "--skip-existing", "-o", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    # What is done is known before the model loads (issue 22): s1, the first song left, is read ahead
    # while the model loads, s2 while s1 is danced.
    assert "s0.wav" not in queued and queued == ["s1.wav", "s2.wav"]
    assert all((tmp_path / "out" / f"s{k}.locking.npy").exists() for k in range(3))
