"""``choreo extract`` end to end: outputs, --force, every bad input, batches, m4a, motion clips."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import soundfile as sf
from typer.testing import CliRunner

from choreo import synth
from choreo.audio import FEATURE_NAMES, MusicFeatures
from choreo.cli import app

runner = CliRunner()


def ffmpeg(*args) -> None:
    import imageio_ffmpeg

    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-nostdin", "-v", "error", "-y", *map(str, args)], check=True)


def extract(*args):
    return runner.invoke(app, ["extract", *map(str, args)])


@pytest.fixture(scope="module")
def clip():
    """2 s of the example song at 22050 Hz."""
    return synth.example_song(seconds=2.0, sr=22050)


def make_bad_inputs(folder, clip):
    """Every bad input of the issue, as ``{file name: words the error must contain}``."""
    synth.write_wav(folder / "good.wav", clip, 22050)
    wav = (folder / "good.wav").read_bytes()
    (folder / "a-folder").mkdir()
    (folder / "text.wav").write_text("this is not audio\n" * 20)
    (folder / "zero.mp3").write_bytes(b"")
    (folder / "truncated.wav").write_bytes(wav[: len(wav) // 2])
    sf.write(folder / "good.flac", clip, 22050)
    flac = (folder / "good.flac").read_bytes()
    (folder / "corrupt.flac").write_bytes(flac[: len(flac) // 2])
    (folder / "noise.ogg").write_bytes(np.random.default_rng(0).bytes(5000))
    ffmpeg("-i", folder / "good.wav", "-c:a", "aac", folder / "good.m4a")
    (folder / "truncated.m4a").write_bytes((folder / "good.m4a").read_bytes()[:4000])
    synth.write_wav(folder / "short.wav", clip[:500], 22050)  # 22.7 ms: less than one 33.3 ms frame
    return {
        "missing.wav": "no such file",
        "a-folder": "a-folder",
        "text.wav": "not a readable audio file",
        "zero.mp3": "empty file",
        "truncated.wav": "truncated",
        "corrupt.flac": "corrupt or truncated",
        "noise.ogg": "not a readable audio file",
        "truncated.m4a": "not a readable audio file",
        "short.wav": "too short",
    }


def test_help_teaches():
    result = runner.invoke(app, ["extract", "--help"])
    assert result.exit_code == 0
    assert "Examples" in result.output and "choreo extract song.mp3" in result.output
    assert "--force" in result.output and "--out-dir" in result.output


def test_extracts_songs_of_any_rate_channels_and_container(tmp_path, clip):
    stereo = np.stack([clip, -clip], axis=1)
    sf.write(tmp_path / "stereo44.wav", synth.example_song(seconds=2.0, sr=44100).repeat(3).reshape(-1, 3), 44100)
    sf.write(tmp_path / "stereo.flac", stereo, 22050)
    synth.write_wav(tmp_path / "mono.wav", clip, 22050)
    ffmpeg("-i", tmp_path / "mono.wav", "-c:a", "aac", tmp_path / "song.m4a")
    out = tmp_path / "out"
    result = extract(tmp_path / "stereo44.wav", tmp_path / "stereo.flac", tmp_path / "song.m4a", "-o", out)
    assert result.exit_code == 0, result.output
    for stem in ("stereo44", "stereo", "song"):
        music = MusicFeatures.load(out / f"{stem}.music.npz")
        assert music.features.shape[1] == 36 and tuple(music.names) == FEATURE_NAMES
        assert abs(music.n_frames - 60) <= 2  # the m4a encoder pads a little
        assert np.isfinite(music.features).all()
    assert "wrote" in result.output


def test_existing_output_is_refused_unless_force(tmp_path, clip):
    song = synth.write_wav(tmp_path / "song.wav", clip, 22050)
    assert extract(song, "-o", tmp_path, "-q").exit_code == 0
    before = (tmp_path / "song.music.npz").stat().st_mtime_ns
    result = extract(song, "-o", tmp_path)
    assert result.exit_code == 1
    assert "already exists" in result.output and "--force" in result.output
    assert (tmp_path / "song.music.npz").stat().st_mtime_ns == before
    assert extract(song, "-o", tmp_path, "--force", "-q").exit_code == 0


def test_default_output_folder_is_the_current_one(tmp_path, clip, monkeypatch):
    song = synth.write_wav(tmp_path / "in" / "tune.wav", clip, 22050)
    monkeypatch.chdir(tmp_path)
    assert extract(song, "-q").exit_code == 0
    assert (tmp_path / "tune.music.npz").is_file()


def test_every_bad_input_one_line_error_exit_1(tmp_path, clip):
    for name, words in make_bad_inputs(tmp_path, clip).items():
        out = tmp_path / f"out-{name}"
        result = extract(tmp_path / name, "-o", out, "-q")
        assert result.exit_code == 1, (name, result.output)
        lines = [line for line in result.output.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("error:"), (name, result.output)
        assert name in lines[0] and words in lines[0], (name, result.output)
        assert "Traceback" not in result.output
        assert not out.exists(), name  # not even an empty output folder


def test_batch_keeps_the_good_files_and_lists_the_bad(tmp_path, clip):
    synth.write_wav(tmp_path / "one.wav", clip, 22050)
    sf.write(tmp_path / "two.flac", clip, 22050)
    (tmp_path / "bad.wav").write_text("not audio")
    out = tmp_path / "out"
    result = extract(tmp_path / "one.wav", tmp_path / "bad.wav", tmp_path / "two.flac", "-o", out)
    assert result.exit_code == 1
    assert sorted(p.name for p in out.iterdir()) == ["one.music.npz", "two.music.npz"]
    assert "1 of 3 file(s) failed" in result.output
    assert "bad.wav: not a readable audio file" in result.output
    assert "Traceback" not in result.output
    assert not list(out.glob(".*"))  # no temp files left behind


def test_two_songs_with_one_name_do_not_overwrite_each_other(tmp_path, clip):
    synth.write_wav(tmp_path / "a" / "song.wav", clip, 22050)
    (tmp_path / "b").mkdir()
    sf.write(tmp_path / "b" / "song.flac", clip, 22050)
    result = extract(tmp_path / "a" / "song.wav", tmp_path / "b" / "song.flac", "-o", tmp_path / "out", "--force")
    assert result.exit_code == 1
    assert "same name as" in result.output
    assert MusicFeatures.load(tmp_path / "out" / "song.music.npz").n_frames == 60


def test_motion_inputs_go_to_motion_io(tmp_path, monkeypatch):
    np.savez(tmp_path / "notaclip.npz", x=np.zeros(3))
    result = extract(tmp_path / "notaclip.npz", "-o", tmp_path / "out")
    assert result.exit_code == 1 and "notaclip.npz" in result.output and "Traceback" not in result.output
    # without choreo.motion_io (another engineer's module), such inputs are simply "not an audio file"
    monkeypatch.setitem(sys.modules, "choreo.motion_io", None)
    result = extract(tmp_path / "notaclip.npz", "-o", tmp_path / "out")
    assert result.exit_code == 1 and "notaclip.npz: not an audio file" in result.output


@pytest.mark.shared
def test_a_real_coach_clip_and_a_song_in_one_call(shared_data, tmp_path, clip):
    pytest.importorskip("choreo.motion_io")
    clips = sorted((shared_data / "coach-v1" / "house").glob("*.npz"))
    if not clips:
        pytest.skip("no house clips in the data pack")
    song = synth.write_wav(tmp_path / "song.wav", clip, 22050)
    result = extract(clips[0], song, "-o", tmp_path / "out", "-q")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "out" / "song.music.npz").is_file()
    assert len(list((tmp_path / "out").glob("*.motion.npz"))) == 1


def test_mp3_decoder_noise_never_reaches_the_terminal(tmp_path, clip):
    """libmpg123 prints to the C-level stderr; a real process shows that CliRunner cannot."""
    sf.write(tmp_path / "good.mp3", clip, 22050)
    data = bytearray((tmp_path / "good.mp3").read_bytes())
    (tmp_path / "truncated.mp3").write_bytes(bytes(data[: len(data) // 2]))
    for i in range(len(data) // 3, len(data) // 3 + 2000):
        data[i] = (data[i] * 7 + 13) % 256
    (tmp_path / "corrupt.mp3").write_bytes(bytes(data))
    proc = subprocess.run(
        [sys.executable, "-c", "from choreo.cli import app; app()", "extract", "-q", "-o", str(tmp_path / "out"),
         str(tmp_path / "good.mp3"), str(tmp_path / "truncated.mp3"), str(tmp_path / "corrupt.mp3")],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 1
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert lines[0] == "2 of 3 file(s) failed:", proc.stderr
    assert len(lines) == 3, proc.stderr  # no decoder chatter
    assert "truncated.mp3: truncated mp3" in lines[1] and "corrupt.mp3: corrupt" in lines[2], proc.stderr
    assert (tmp_path / "out" / "good.music.npz").is_file()


def test_bad_option_values_are_refused_before_any_file(tmp_path, clip):
    song = synth.write_wav(tmp_path / "tune.wav", clip, 22050)
    for args, words in ((["--fps", "0"], "--source-fps"), (["--source-fps", "nan"], "--source-fps"), (["--layout", "bogus"], "bogus")):  # --fps: the old name
        result = extract(song, "-o", tmp_path / "out", "-q", *args)
        lines = [line for line in result.output.splitlines() if line.strip()]
        assert result.exit_code == 1 and len(lines) == 1 and words in lines[0], (args, result.output)
        assert not (tmp_path / "out").exists()


def test_an_output_folder_that_is_a_file_is_one_line(tmp_path, clip):
    song = synth.write_wav(tmp_path / "tune.wav", clip, 22050)
    (tmp_path / "blocker").write_text("a file")
    result = extract(song, "-o", tmp_path / "blocker" / "sub", "-q")
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 1 and len(lines) == 1 and "blocker: is not a folder" in lines[0], result.output


def test_several_songs_are_read_two_at_a_time_and_come_out_the_same(tmp_path, monkeypatch):
    """With two songs or more, every other song is read in a second process: the .music.npz files are
    the ones a one-song call writes, in input order, and a bad song between them is reported."""
    from choreo.audio.reader import MusicReader

    helpers, real_init = [], MusicReader.__init__

    def spy(self, *a, **kw):
        real_init(self, *a, **kw)
        helpers.append(self.running)

    monkeypatch.setattr(MusicReader, "__init__", spy)
    songs = []
    for k, bpm in enumerate((96, 124, 140)):
        songs.append(synth.write_wav(tmp_path / f"s{k}.wav", synth.example_song(seconds=4.0, bpm=bpm, sr=22050, seed=k), 22050))
    (tmp_path / "bad.mp3").write_text("not a song")
    r = extract(songs[0], tmp_path / "bad.mp3", songs[1], songs[2], "-o", tmp_path / "together")
    assert r.exit_code == 1 and "bad.mp3" in r.output
    assert helpers == [True]  # the helper ran (it forks before the progress bar starts its thread)
    lines = [line for line in r.output.splitlines() if line.startswith("wrote")]
    assert [line.split()[1].rsplit("/", 1)[-1] for line in lines] == ["s0.music.npz", "s1.music.npz", "s2.music.npz"]
    for song in songs:
        alone = extract(song, "-o", tmp_path / "alone", "-q")
        assert alone.exit_code == 0, alone.output
        a = MusicFeatures.load(tmp_path / "together" / f"{song.stem}.music.npz")
        b = MusicFeatures.load(tmp_path / "alone" / f"{song.stem}.music.npz")
        assert np.array_equal(a.features, b.features) and np.array_equal(a.beat_times, b.beat_times) and a.harmony
