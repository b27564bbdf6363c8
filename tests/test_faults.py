"""Fault injection (issue 21): races, signals, kills, full disks, hostile files and corrupt caches (the
inputs one by one: tests/test_faults_inputs.py).

Every hostile input is generated here (never committed). The command-line trials are those of
``benchmarks/fault_injection.py``, one trial per class; the rest test the machinery directly
(choreo/outputs.py, choreo/inputs.py, choreo/messages.py). Nothing here needs the research data.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from conftest import fault_injection_module

from choreo.errors import OutputError
from choreo.outputs import OutputSet, atomic_file, private_tempdir, sweep_stale, temp_name

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    return fault_injection_module()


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


@pytest.mark.alone  # its delays count from the start of a process: on a busier machine they fall into the interpreter's own start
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


def _on_a_tmpfs(trial, what: str) -> None:
    """A trial that mounts a small tmpfs (root only; skipped where it cannot be mounted)."""
    if os.geteuid() != 0:
        pytest.skip(f"{what} is a small tmpfs, which only root can mount")
    outcome = trial()
    if outcome is None:
        pytest.skip("tmpfs cannot be mounted here")
    _clean(outcome)


def test_a_full_disk_fails_in_one_line_and_keeps_the_old_output(bench):
    _on_a_tmpfs(bench.trial_full_disk, "a full disk")


def test_a_full_tmpdir_says_which_folder_is_full(bench):
    _on_a_tmpfs(bench.trial_full_tmpdir, "a full TMPDIR")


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


def test_one_set_in_a_new_folder_named_through_dotdot(tmp_path, monkeypatch):
    """`generate -o ../out` with ../out not there yet: the dance's files are staged and placed together
    (the first file's folder was keyed before it existed, the second's after: one dance in two stages)."""
    from choreo.outputs import OutputSet

    (tmp_path / "here").mkdir()
    monkeypatch.chdir(tmp_path / "here")
    outputs = OutputSet()
    npy, meta = outputs.file("../out/a.npy"), outputs.file("../out/a.json")
    assert npy.parent == meta.parent
    npy.write_bytes(b"poses")
    meta.write_text("{}")
    outputs.commit()
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["a.json", "a.npy"]


# ------------------------------------------------------------------ two resuming runs share the work (issue 21)

_COUNTING_CHOREO = """
import os, sys
from choreo import api
made = api.generate
def counted(song, *args, **kwargs):  # one line per dance this process makes
    fd = os.open(sys.argv[1], os.O_WRONLY | os.O_APPEND | os.O_CREAT)
    os.write(fd, f"{os.getpid()} {os.path.basename(str(song))}\\n".encode())
    os.close(fd)
    return made(song, *args, **kwargs)
api.generate = counted
from choreo.cli import app
app(prog_name="choreo", args=sys.argv[2:])
"""


def test_two_skip_existing_runs_at_once_make_each_dance_once(tmp_path):
    """Two real ``generate --skip-existing`` processes over one batch: each dance is claimed before its song
    is read, so together they make every dance exactly once (before, both made all of them), and every set
    is whole; no claim file is left."""
    import numpy as np
    import soundfile as sf

    sr, songs = 22050, []
    for k in range(4):
        t = np.arange(int(sr * 6.0)) / sr
        clicks = (np.sin(2 * np.pi * (330 + 60 * k) * t) * (np.mod(t, 0.5) < 0.05)).astype(np.float32) * 0.5
        sf.write(tmp_path / f"s{k}.wav", clicks, sr)
        songs.append(f"s{k}.wav")
    log = tmp_path / "made.log"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "COLUMNS": "200", "PYTHONPATH": str(REPO)}
    args = [sys.executable, "-c", _COUNTING_CHOREO, str(log), "generate", *songs, "--style", "waltz", "--seed", "1",
            "-o", "out", "--skip-existing"]
    procs = [subprocess.Popen(args, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [(p.communicate(timeout=300), p.returncode) for p in procs]
    assert [code for _, code in results] == [0, 0], results
    made = log.read_text().split()[1::2]
    assert sorted(made) == sorted(songs), (made, results)  # each dance made once, by one run or the other
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == sorted(f"s{k}.waltz.{x}" for k in range(4) for x in ("json", "npy"))


def test_a_claim_is_exclusive_released_and_a_dead_runs_claim_is_taken_over(tmp_path):
    from choreo.outputs import claim

    final = tmp_path / "out" / "s.waltz.npy"
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import sys, time
        from choreo.outputs import claim
        with claim({str(final)!r}) as mine:
            print(mine, flush=True)
            time.sleep(60)
        """)], env={**os.environ, "PYTHONPATH": str(REPO)}, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "True"
        with claim(final) as mine:
            assert mine is False  # a live run holds it
        assert [p.name for p in final.parent.iterdir()] == [".s.waltz.npy.choreo-claim"]
    finally:
        holder.kill()  # SIGKILL: its claim file stays, but nobody holds it now
        holder.wait()
    with claim(final) as mine:
        assert mine is True
    assert list(final.parent.iterdir()) == []  # released: removed
    (final.parent / ".s.waltz.npy.choreo-claim").write_text("")  # a killed run's leftover, held by nobody
    assert sweep_stale(final.parent, again=True) == [final.parent / ".s.waltz.npy.choreo-claim"]
