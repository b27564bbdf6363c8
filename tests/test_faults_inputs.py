"""Fault injection (issue 21), the inputs: hostile, special, truncated, changing and huge files, and the
words said about them. Every hostile input is generated here (never committed); nothing here needs the
research data. The races, signals, kills and full disks are in tests/test_faults.py.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import fault_injection_module

from choreo.errors import ChoreoError, StyleError

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    return fault_injection_module()


# --------------------------------------------------------------------------- inputs and messages


def test_the_frame_cap_refuses_a_clip_that_would_expand():
    from choreo.skeleton import resample

    with pytest.raises(ChoreoError, match="frames at 30 fps"):
        resample(np.zeros((300, 21, 2), np.float32), 0.001, 30.0)


def test_special_files_are_refused_before_they_are_opened(tmp_path):
    from choreo.inputs import check_file

    os.mkfifo(tmp_path / "pipe.wav")
    with pytest.raises(ChoreoError, match="named pipe"):
        check_file(tmp_path / "pipe.wav")
    with pytest.raises(ChoreoError, match="a device"):
        check_file("/dev/zero")
    with pytest.raises(ChoreoError, match="a folder"):
        check_file(tmp_path)


def test_a_fifo_or_device_named_like_a_video_is_refused_not_opened(tmp_path):
    os.mkfifo(tmp_path / "pipe.mp4")
    (tmp_path / "zero.mp4").symlink_to("/dev/zero")
    code = ("import sys\nfrom choreo.motion_io import read_motion\nfor f in sys.argv[1:]:\n"
            "    try: read_motion(f)\n    except Exception as e: print(type(e).__name__, e)")
    result = subprocess.run([sys.executable, "-c", code, str(tmp_path / "pipe.mp4"), str(tmp_path / "zero.mp4")],
                            env={**os.environ, "PYTHONPATH": str(REPO)}, capture_output=True, text=True, timeout=60)
    assert result.stdout.splitlines() == [  # it waited on the FIFO forever (fit-style, extract through the API)
        f"MotionError {tmp_path / 'pipe.mp4'}: is a named pipe (FIFO), not a video; give a regular file",
        f"MotionError {tmp_path / 'zero.mp4'}: is a device, not a video; give a regular file"]


def test_a_fifo_song_is_refused_not_waited_for(tmp_path):
    from choreo.audio.decode import load_audio
    from choreo.errors import AudioError

    os.mkfifo(tmp_path / "song.wav")
    with pytest.raises(AudioError, match="named pipe"):
        load_audio(tmp_path / "song.wav")


def test_a_truncated_ogg_is_reported(tmp_path):
    import soundfile as sf

    from choreo.audio.decode import load_audio
    from choreo.errors import AudioError

    t = np.arange(22050 * 6) / 22050
    sf.write(tmp_path / "s.ogg", (0.3 * np.sin(2 * np.pi * 440 * t)).astype(np.float32), 22050, format="OGG", subtype="VORBIS")
    assert len(load_audio(tmp_path / "s.ogg")) > 0
    data = (tmp_path / "s.ogg").read_bytes()
    (tmp_path / "cut.ogg").write_bytes(data[: len(data) // 2])
    with pytest.raises(AudioError, match="truncated|no audio"):
        load_audio(tmp_path / "cut.ogg")


@pytest.mark.parametrize("value, message", [
    ("1e308", "coordinates up to 1e\\+306, out of range for a dancer"),  # was "no frame has both the neck and the hips"
    ("1e200", "out of range for a dancer"),
    ("inf", "line 105: not a finite number: 'inf'"),  # was "every coordinate is NaN or infinite"
    ("nan", "line 105: not a finite number: 'nan'"),
])
def test_a_bvh_of_huge_or_infinite_values_says_so(bench, tmp_path, value, message):
    from choreo.errors import MotionError
    from choreo.motion_io import read_motion

    _humanoid_bvh = bench.humanoid_bvh
    assert read_motion(_humanoid_bvh(tmp_path / "ok.bvh", "0")).poses.shape[1:] == (21, 2)
    with pytest.raises(MotionError, match=message):
        read_motion(_humanoid_bvh(tmp_path / "bad.bvh", value))


def test_infinite_coordinates_are_not_called_nan(tmp_path):
    from choreo.errors import MotionError
    from choreo.motion_io import read_motion

    poses = np.random.default_rng(0).random((60, 21, 2)).astype(np.float32)
    poses[3, 4, 0] = np.inf
    np.save(tmp_path / "inf.npy", poses)
    with pytest.raises(MotionError, match="1 coordinate is infinite"):
        read_motion(tmp_path / "inf.npy", layout="choreo21")
    poses[:] = np.nan
    np.save(tmp_path / "nan.npy", poses)
    with pytest.raises(MotionError, match="every coordinate is NaN \\(missing\\)"):
        read_motion(tmp_path / "nan.npy", layout="choreo21")


def _tone(path, seconds=4.0, sr=22050):
    import soundfile as sf

    t = np.arange(int(sr * seconds)) / sr
    sf.write(path, (0.3 * np.sin(2 * np.pi * 440 * t)).astype(np.float32), sr)
    return path


def test_a_small_song_that_would_expand_to_hours_is_refused_at_once(tmp_path, monkeypatch):
    import soundfile as sf

    from choreo.audio import decode
    from choreo.errors import AudioError

    with sf.SoundFile(tmp_path / "silence.flac", "w", 8000, 1, format="FLAC", subtype="PCM_16") as f:
        f.write(np.zeros(8000 * 60 * 11, np.int16))  # 11 minutes of digital silence in 15 KB
    began = time.perf_counter()
    with pytest.raises(AudioError, match=r"silence.flac: 15 KB for 11 minutes or more of sound \(23 bytes a second"):
        decode.load_audio(tmp_path / "silence.flac")  # a 1-MB one of 2 hours took 1 GB and 113 s
    assert time.perf_counter() - began < 10
    monkeypatch.setattr(decode, "MAX_SONG_SECONDS", 3.0)
    with pytest.raises(AudioError, match="longer than the 0 minutes a song may have"):
        decode.load_audio(_tone(tmp_path / "tone.wav", seconds=4.0))


def test_a_song_cut_while_it_is_decoded_is_refused(tmp_path, monkeypatch):
    from choreo.audio import decode
    from choreo.errors import AudioError

    song = _tone(tmp_path / "song.wav")
    real = decode._read_soundfile

    def read_then_cut(path, sr):
        result = real(path, sr)
        with open(path, "r+b") as f:  # another program cuts the file while choreo is still reading it
            f.truncate(path.stat().st_size // 3)
        return result

    monkeypatch.setattr(decode, "_read_soundfile", read_then_cut)
    with pytest.raises(AudioError, match="song.wav: changed while it was read .*run again once the file is complete"):
        decode.load_audio(song)


def test_a_soundtrack_of_another_version_of_the_song_is_refused(tmp_path):
    from choreo.errors import AudioError
    from choreo.inputs import file_version
    from choreo.video import Soundtrack

    song = _tone(tmp_path / "song.wav")
    with Soundtrack(song) as track:  # the song as generate's music read it: the same file, so it is used
        track.expect(file_version(song))
        assert track.wait().is_file()
    read_as = file_version(song)
    _tone(song, seconds=1.0)  # cut after its music was read, before its sound was encoded
    with Soundtrack(song) as track, pytest.raises(AudioError, match="changed while it was read"):
        track.expect(read_as)
        track.wait()
    with Soundtrack(song) as track, pytest.raises(AudioError, match="changed while it was read"):
        with open(song, "ab") as f:  # grows while ffmpeg encodes it
            f.write(b"\0" * 4096)
        track.wait()


def test_a_truncated_video_is_measured_against_what_it_states_not_one_part(tmp_path):
    import imageio_ffmpeg

    from choreo.errors import MotionError
    from choreo.pose.video import frames, probe

    whole = tmp_path / "whole.mp4"
    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-f", "lavfi", "-i", "testsrc=size=160x120:rate=30",
                    "-t", "8", "-c:v", "libx264", "-g", "15", "-pix_fmt", "yuv420p", "-movflags", "+faststart", str(whole)],
                   check=True)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size * 2 // 5])  # the header still says 8 s
    info = probe(cut)
    with pytest.raises(MotionError, match=r"cut.mp4: truncated or damaged video: it decodes to \d\.\d s of the 8.0 s it states"):
        for _ in frames(info, 0, 4 * 30 + 15):  # the first worker's part, to 4.5 s (it said "of the 4.5 s it states")
            pass


def test_every_oserror_is_a_plain_sentence_naming_the_file():
    import errno

    from choreo.messages import describe_failure

    assert describe_failure(OSError(errno.ENOSPC, "No space left on device"), "out/a.npy") == "out/a.npy: no space left on the disk"
    assert describe_failure(OSError(errno.ENAMETOOLONG, "x", "a" * 10), "in.npy") == "in.npy: " + "a" * 10 + ": file name too long"
    assert "no space left" in describe_failure(OSError("756000 requested and 524256 written"), "a.npy")
    assert describe_failure(RecursionError(), "deep.bvh").startswith("deep.bvh: nested too deeply")
    assert describe_failure(ValueError("slice step cannot be zero"), "m.pt").startswith("m.pt: unexpected ValueError")


def test_the_console_strips_control_characters():
    from choreo.cli._common import _SafeConsole, escape

    console = _SafeConsole(file=__import__("io").StringIO(), force_terminal=False, width=200)
    console.print(f"style {escape(chr(27) + ']0;pwned' + chr(7) + '[bold]x')}")
    from rich.table import Table

    table = Table()
    table.add_column("description")
    table.add_row("\x1b[2Jclear")
    console.print(table)
    text = console.file.getvalue()
    assert "\x1b" not in text and "\x07" not in text and "[bold]x" in text


def test_no_raw_warning_reaches_stderr_from_choreo_or_a_python_it_starts(monkeypatch, capfd):
    import warnings

    from choreo.cli._common import _no_raw_warnings

    monkeypatch.delenv("CHOREO_DEBUG", raising=False)
    monkeypatch.delenv("PYTHONWARNINGS", raising=False)
    with _no_raw_warnings():
        warnings.warn("overflow encountered in cast", RuntimeWarning)
        np.array([1e300]).astype(np.float32)  # numpy's own RuntimeWarning
        helper = subprocess.run([sys.executable, "-c", "import warnings; warnings.warn('from a helper')"],
                                capture_output=True, text=True)  # a spawned helper or multiprocessing's tracker
    assert helper.stderr == "" and "Warning" not in capfd.readouterr().err
    assert "PYTHONWARNINGS" not in os.environ


# ------------------------------------------------------------------------------------------ styles


def _shipped_style() -> dict:
    path = next((REPO / "models" / "styles").rglob("*.json"))
    return json.loads(path.read_text())


def test_a_style_file_names_no_path_and_a_path_in_it_is_never_read(tmp_path):
    from choreo.styles import Style

    data = _shipped_style()
    assert all(set(c) <= {"name", "sha256"} for c in data.get("clips", []))  # no local paths in a shared file
    data["clips"] = [{"name": "x", "sha256": "0" * 64, "path": "/dev/zero"}, {"name": "y", "sha256": "0" * 64, "path": "/usr"}]
    (tmp_path / "s.json").write_text(json.dumps(data))
    began = time.perf_counter()
    style = Style.load(tmp_path / "s.json")
    assert time.perf_counter() - began < 5
    style.save(tmp_path / "t.json")
    assert "/dev/zero" not in (tmp_path / "t.json").read_text()


def test_a_deeply_nested_style_file_is_one_line(tmp_path):
    from choreo.styles import Style

    (tmp_path / "deep.json").write_text("[" * 100000 + "]" * 100000)
    with pytest.raises(StyleError, match="deep.json: malformed style file"):
        Style.load(tmp_path / "deep.json")


def test_a_mean_embedding_of_the_wrong_size_is_refused_for_the_model(tmp_path):
    from choreo import api

    data = json.loads(next(api.model_styles_dir("default").glob("*.json")).read_text())
    data["mean_embedding"] = [1.0, 2.0, 3.0]
    (tmp_path / "three.json").write_text(json.dumps(data))
    with pytest.raises(StyleError, match="three.json: malformed style file: 'mean_embedding' has 3 values, this model's style embeddings have 128"):
        api.load_style(tmp_path / "three.json", api.load_model("default"))


def test_an_empty_style_name_is_refused():
    from typer.testing import CliRunner

    from choreo.cli import app

    result = CliRunner().invoke(app, ["fit-style", "nothing.npz", "--name", ""])
    assert result.exit_code == 1 and "--name is empty" in result.output
    result = CliRunner().invoke(app, ["fit-style", "nothing.npz", "--name", "  "])
    assert result.exit_code == 1 and "--name is empty" in result.output


@pytest.mark.parametrize("args, said", [
    (["extract", "", "-o", "x"], 'an argument is empty ("")'),  # it was the current folder: every clip under it
    (["generate", "--render", "", "--style", "locking"], 'an argument is empty ("")'),
    (["generate", "s.wav", "--style", "locking", "-o", ""], "-o is empty"),  # the current folder, silently
    (["render", "d.npy", "--output=", "--no-music"], "--output is empty"),
    (["generate", "s.wav", "--model", ""], "--model is empty"),
])
def test_an_empty_value_is_refused_not_replaced(tmp_path, monkeypatch, args, said):
    from typer.testing import CliRunner

    from choreo.cli import app

    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 1 and said in result.output and "Traceback" not in result.output
    assert list(tmp_path.iterdir()) == []
