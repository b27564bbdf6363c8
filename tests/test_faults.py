"""Fault injection (issue 21): races, signals, kills, full disks, hostile files and corrupt files.

Every hostile input is generated here (never committed). The command-line trials are those of
``benchmarks/fault_injection.py``, one trial per class; the rest test the machinery directly
(choreo/outputs.py, choreo/inputs.py, choreo/messages.py). Nothing here needs the research data.
"""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from choreo.errors import ChoreoError, OutputError, StyleError
from choreo.outputs import OutputSet, atomic_file, private_tempdir, sweep_stale, temp_name

REPO = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location("fault_injection", REPO / "benchmarks" / "fault_injection.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["fault_injection"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def bench():
    return _bench()


def _clean(outcome):
    assert outcome.failures == [] and outcome.tracebacks == 0 and outcome.strays == [] and outcome.lost == [], outcome


# ------------------------------------------------------------------ the command line, one trial per class


@pytest.mark.parametrize("kind", ["render", "export"])
def test_two_processes_racing_on_one_output_one_wins(bench, kind):
    _clean(bench.trial_race(kind))


def test_two_batches_racing_lose_no_output(bench):
    _clean(bench.trial_skip_existing_race())


@pytest.mark.parametrize("sig, delay", [(signal.SIGINT, 0.8), (signal.SIGTERM, 1.5), (signal.SIGHUP, 2.2)])
def test_a_signal_mid_render_leaves_the_whole_set_or_nothing(bench, sig, delay):
    _clean(bench.trial_signal(sig, delay))


@pytest.mark.parametrize("sig, delay", [(signal.SIGINT, 0.25), (signal.SIGTERM, 0.4), (signal.SIGHUP, 0.6)])
def test_a_signal_while_starting_is_one_line_not_a_traceback(bench, sig, delay):
    _clean(bench.trial_signal_while_starting(sig, delay))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_exiting_after_wrote_is_one_line_not_a_traceback(bench, sig):
    _clean(bench.trial_signal_while_exiting(sig))


def test_sigkill_leftovers_are_swept_by_the_next_run(bench):
    _clean(bench.trial_sigkill(1.0))


def test_hostile_inputs_are_one_line_each_and_the_batch_goes_on(bench):
    _clean(bench.trial_hostile())


def test_escape_sequences_in_a_file_name_never_reach_the_terminal(bench):
    _clean(bench.trial_escape())


def test_a_full_disk_fails_in_one_line_and_keeps_the_old_output(bench):
    if os.geteuid() != 0:
        pytest.skip("a full disk is a 1-MB tmpfs, which only root can mount")
    outcome = bench.trial_full_disk()
    if outcome is None:
        pytest.skip("tmpfs cannot be mounted here")
    _clean(outcome)


def test_a_full_tmpdir_says_which_folder_is_full(bench):
    if os.geteuid() != 0:
        pytest.skip("a full TMPDIR is a 300-KB tmpfs, which only root can mount")
    outcome = bench.trial_full_tmpdir()
    if outcome is None:
        pytest.skip("tmpfs cannot be mounted here")
    _clean(outcome)


def test_ffmpeg_exit_codes_are_said_in_words(tmp_path, monkeypatch):
    import tempfile

    from choreo.video.ffmpeg import last_error

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with tempfile.TemporaryFile() as errors:  # a full TMPDIR swallowed ffmpeg's message: nothing in it
        assert last_error(errors, 228, [tmp_path]).startswith(f"exit code 228: no space left on the disk of the temporary folder {tmp_path}")
        assert last_error(errors, 1) == "exit code 1"
        errors.write(b"[out#0/mp4 @ 0x55ec35fac5c0] Error closing file: No space left on device\n")
        assert last_error(errors, 228, [tmp_path]).startswith(f"Error closing file: no space left on the disk of the temporary folder {tmp_path}")


def test_corrupt_cache_entries_are_removed_and_made_again(bench):
    _clean(bench.trial_corrupt_cache())


def test_a_corrupt_numba_cache_is_cleared_and_compiled_again(monkeypatch):
    import pickle

    from choreo import cache_entry
    from choreo.audio import numba_cache

    calls, notes = [], []

    def kernel():
        calls.append(1)
        if len(calls) == 1:
            raise pickle.UnpicklingError("pickle data was truncated")
        return "compiled"

    monkeypatch.setattr(numba_cache, "_from_numba_cache", lambda exc: isinstance(exc, pickle.UnpicklingError))
    monkeypatch.setattr(numba_cache, "clear", lambda: True)
    monkeypatch.setattr(cache_entry, "note_sink", notes.append)
    assert numba_cache.healing(kernel) == "compiled" and len(calls) == 2
    assert len(notes) == 1 and "numba's cache" in notes[0]


# -------------------------------------------------------------------------------- the output set


def test_exclusive_create_refuses_a_file_made_meanwhile(tmp_path):
    target = tmp_path / "x.json"
    with pytest.raises(OutputError, match="already exists"):
        with atomic_file(target) as tmp:
            tmp.write_text("mine")
            target.write_text("another run's")  # made between the check and the rename
    assert target.read_text() == "another run's"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.json"]


def test_a_failed_forced_set_puts_the_old_set_back(tmp_path):
    for name, text in (("d.npy", "old npy"), ("d.json", "old json")):
        (tmp_path / name).write_text(text)
    (tmp_path / "d-csv").mkdir()
    (tmp_path / "d-csv" / "NOTES.txt").write_text("the user's")
    with pytest.raises(OutputError, match="NOTES.txt, which choreo did not write"):
        with OutputSet(force=True) as out:
            out.file(tmp_path / "d.npy").write_text("new npy")
            out.file(tmp_path / "d.json").write_text("new json")
            staged = out.folder(tmp_path / "d-csv", owned=lambda n: n.startswith("d"))
            staged.mkdir()
            (staged / "d.csv").write_text("new")
            out.commit()
    assert (tmp_path / "d.npy").read_text() == "old npy" and (tmp_path / "d.json").read_text() == "old json"
    assert sorted(p.name for p in (tmp_path / "d-csv").iterdir()) == ["NOTES.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d-csv", "d.json", "d.npy"]


def test_a_set_interrupted_before_its_commit_leaves_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with OutputSet() as out:
            out.file(tmp_path / "d.npy").write_text("x")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_force_replaces_a_whole_set_and_a_linked_folder_keeps_its_link(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (real / "d.csv").write_text("old")
    (tmp_path / "d-csv").symlink_to(real)
    with OutputSet(force=True) as out:
        staged = out.folder(tmp_path / "d-csv", owned=lambda n: n.startswith("d"))
        staged.mkdir()
        (staged / "d.csv").write_text("new")
        out.commit()
    assert (tmp_path / "d-csv").is_symlink() and (tmp_path / "d-csv" / "d.csv").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d-csv", "real"]


def test_resume_keeps_a_set_another_run_completed(tmp_path):
    with OutputSet(resume=True) as out:
        out.file(tmp_path / "d.npy").write_text("mine")
        (tmp_path / "d.npy").write_text("theirs")  # the other run finished first
        assert out.commit() is None
    assert (tmp_path / "d.npy").read_text() == "theirs"


_RACE_HELPER = textwrap.dedent("""
    import os, sys, time
    from pathlib import Path
    from choreo import outputs
    folder, who = Path(sys.argv[1]), sys.argv[2]
    if sys.argv[3] == "unlocked":
        import contextlib
        outputs._folders_locked = lambda finals: contextlib.nullcontext()
    def slow(call):
        def slowly(*args, **kwargs):
            result = call(*args, **kwargs)
            time.sleep(0.15)  # A places each file slowly: B's whole commit comes in between
            return result
        return slowly
    if who == "A":
        os.link, os.replace = slow(os.link), slow(os.replace)
    with outputs.OutputSet(resume=True) as out:  # generate --skip-existing
        for name in ("d.npy", "d.json", "d.mp4"):
            out.file(folder / name).write_text(who)
        while not (folder.parent / "go").exists():
            time.sleep(0.005)
        time.sleep(0.1 if who == "B" else 0)
        out.commit()
""")


def _race_two_resumed_sets(folder, mode):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    procs = [subprocess.Popen([sys.executable, "-c", _RACE_HELPER, str(folder), who, mode], env=env) for who in "AB"]
    time.sleep(1.5)  # both staged and waiting
    (folder.parent / "go").write_text("")
    assert [p.wait(30) for p in procs] == [0, 0]
    return {(folder / n).read_text() for n in ("d.npy", "d.json", "d.mp4")}


def test_two_skip_existing_runs_committing_at_once_never_mix_their_sets(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    written = _race_two_resumed_sets(folder, "locked")
    assert len(written) == 1, f"one set made of both runs' files: {written}"  # one run's whole set, the other's kept out
    assert sorted(p.name for p in folder.iterdir()) == ["d.json", "d.mp4", "d.npy"]


def test_the_sweep_removes_only_dead_processes_temporaries(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    live = os.getpid()
    names = [f".d.choreo-{dead.pid}-0a1b2c3d.part.mp4", f".choreo-{dead.pid}-0a1b2c3d.stage",
             f".d.choreo-{live}-0a1b2c3d.part.mp4", ".d.abc.part.mp4", "choreo-notes.txt"]
    for name in names:
        (tmp_path / name).mkdir() if name.endswith(".stage") else (tmp_path / name).write_text("")
    removed = sweep_stale(tmp_path, again=True)
    assert sorted(p.name for p in removed) == sorted(names[:2])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names[2:])


def test_the_sweep_removes_older_versions_pidless_temporaries_once_untouched(tmp_path):
    from choreo.temporaries import LEGACY_QUIET_SECONDS

    legacy_files = [".song.locking.k3x_9q2a.part.mp4", ".song.locking.a1b2c3d4.part.npy"]
    legacy_folders = [".song.locking-csv.zz81ab_c.part", ".song.locking-csv.q1w2e3r4.old", "choreo-parts-ab12cd_e",
                      "choreo-soundtrack-x9y8z7w6", "choreo-pose-abcdefgh"]
    users = [".notes.20241201.old", "notes.abcdefgh.part", ".song.abcdefgh.old"]  # a date; not hidden; a file
    for name in legacy_files + users:
        (tmp_path / name).write_text("x")
    for name in legacy_folders:
        (tmp_path / name).mkdir()
        (tmp_path / name / "part0.mp4").write_text("x")
    fresh = tmp_path / ".song.waltz.m4n5b6v7.part.mp4"  # as old a naming, but written to a moment ago
    fresh.write_text("x")
    old = time.time() - LEGACY_QUIET_SECONDS - 60
    for path in tmp_path.rglob("*"):
        if path != fresh:
            os.utime(path, (old, old))
    removed = sweep_stale(tmp_path, again=True)
    assert sorted(p.name for p in removed) == sorted(legacy_files + legacy_folders)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(users + [fresh.name])


def test_temp_names_fit_a_file_name_and_keep_the_suffix():
    name = temp_name("x" * 250 + ".mp4")
    assert len(name.encode()) <= 255 and name.endswith(".part.mp4") and f"choreo-{os.getpid()}-" in name


def test_the_private_tmpdir_is_removed_and_restored(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with private_tempdir() as folder:
        assert folder.parent == tmp_path and tempfile.gettempdir() == str(folder)
        (folder / "part0.mp4").write_text("")
    assert not folder.exists() and tempfile.gettempdir() == str(tmp_path)


_SIGNAL_HELPER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from choreo.cli._common import _signals_as_interrupt, Terminated
    from choreo.outputs import OutputSet
    folder, point = Path(sys.argv[1]), int(sys.argv[2])
    def at(k):
        if k == point:
            (folder.parent / "ready").write_text("")
            time.sleep(30)
    try:
        with _signals_as_interrupt(), OutputSet() as out:
            at(0)
            out.file(folder / "d.npy").write_bytes(b"x" * 1000)
            at(1)
            out.file(folder / "d.mp4").write_bytes(b"y" * 1000)
            at(2)
            out.commit()
            at(3)
    except Terminated:
        sys.exit(3)
""")


@pytest.mark.parametrize("point", [0, 1, 2])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_at_each_point_of_a_set_leaves_nothing(tmp_path, point, sig):
    folder = tmp_path / "out"
    folder.mkdir()
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-c", _SIGNAL_HELPER, str(folder), str(point)], env=env)
    deadline = time.time() + 20
    while not (tmp_path / "ready").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(sig)
    assert proc.wait(20) == 3
    assert list(folder.iterdir()) == []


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


def _humanoid_bvh(path, value="0", frames=40):
    """A small humanoid BVH (the joint names choreo maps), every motion value ``value``."""
    def chain(names, offsets):
        head, tail = [], []
        for name, off in zip(names, offsets):
            head += [f"JOINT {name}", "{", f"OFFSET {off}", "CHANNELS 3 Zrotation Xrotation Yrotation"]
            tail.append("}")
        return head + ["End Site", "{", "OFFSET 0 -5 0", "}"] + tail
    lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 0 0 0", "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    for side, x in (("Left", 10), ("Right", -10)):
        lines += chain([f"{side}UpLeg", f"{side}Leg", f"{side}Foot"], [f"{x} 0 0", "0 -40 0", "0 -40 0"])
    lines += ["JOINT Spine", "{", "OFFSET 0 20 0", "CHANNELS 3 Zrotation Xrotation Yrotation",
              "JOINT Neck", "{", "OFFSET 0 30 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += chain(["Head"], ["0 10 0"])
    for side, x in (("Left", 15), ("Right", -15)):
        lines += chain([f"{side}Arm", f"{side}ForeArm", f"{side}Hand"], [f"{x} 0 0", f"{x * 2} 0 0", f"{x * 2} 0 0"])
    lines += ["}", "}", "}", "MOTION", f"Frames: {frames}", "Frame Time: 0.033333"]
    channels = 6 + 3 * (3 + 3 + 1 + 1 + 1 + 3 + 3)
    lines += [" ".join([str(value)] * channels)] * frames
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("value, message", [
    ("1e308", "coordinates up to 1e\\+306, out of range for a dancer"),  # was "no frame has both the neck and the hips"
    ("1e200", "out of range for a dancer"),
    ("inf", "line 105: not a finite number: 'inf'"),  # was "every coordinate is NaN or infinite"
    ("nan", "line 105: not a finite number: 'nan'"),
])
def test_a_bvh_of_huge_or_infinite_values_says_so(tmp_path, value, message):
    from choreo.errors import MotionError
    from choreo.motion_io import read_motion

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
