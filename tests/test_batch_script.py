"""examples/batch.sh and signals (issue 22 item 1): a batch stops as a whole.

Ctrl-C in a terminal sends SIGINT to the whole foreground process group (the script, choreo and its
helpers); `kill PID` sends SIGTERM to the script alone. Either way the batch must stop, choreo must
clean up, and no process of the batch may be left running. The script runs in its own session here
(``start_new_session``), so "every process of the batch" is "every process of that session".
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BATCH = REPO / "examples" / "batch.sh"

pytestmark = pytest.mark.skipif(shutil.which("bash") is None or not Path("/proc/self/stat").exists(),
                                reason="needs bash and Linux's /proc")


def _session(sid: int) -> list[str]:
    """The processes of session ``sid`` that are still alive: "pid command" each."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            stat = (proc / "stat").read_text()
            fields = stat[stat.rindex(")") + 2:].split()  # state ppid pgrp session ...
            if int(fields[3]) == sid and fields[0] != "Z":
                command = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                found.append(f"{proc.name} {command}")
        except (OSError, ValueError, IndexError):
            continue
    return found


@pytest.fixture()
def batch(tmp_path):
    """Start ``batch.sh SONGS OUT locking popping`` on a 60-s synthetic song in a new session, with choreo
    run from this checkout; returns (process, out folder) once the first dance is being rendered."""
    from choreo.synth import example_song, write_wav

    songs = tmp_path / "songs"
    songs.mkdir()
    write_wav(songs / "long.wav", example_song(seconds=60, bpm=120, sr=22050, seed=2), 22050)
    wrapper = tmp_path / "choreo"  # $CHOREO is one command: this one runs the checkout's choreo in its place
    wrapper.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m choreo.cli "$@"\n')
    wrapper.chmod(0o755)
    out = tmp_path / "out"
    env = dict(os.environ, CHOREO=str(wrapper), PYTHONPATH=str(REPO), CHOREO_STYLE_DIR=str(tmp_path / "styles"))
    proc = subprocess.Popen(["bash", str(BATCH), str(songs), str(out), "locking", "popping"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 180
    # A dance's outputs appear together: while its video is made, its .npy waits in a staging folder.
    while not list(out.glob(".choreo-*.stage/*.npy")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)  # the first dance is made; its video is being made now
    assert proc.poll() is None, proc.communicate()
    assert list(out.glob(".choreo-*.stage/*.npy")), "no dance was made in 180 s"
    time.sleep(0.5)
    yield proc, out
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def _stopped(proc, sid: int, signum: int) -> tuple[float, list[str]]:
    """Seconds until the script ended (it must end by ``signum``), and what is left of its session 5 s later."""
    start = time.monotonic()
    _, err = proc.communicate(timeout=30)
    took = time.monotonic() - start
    assert proc.returncode == -signum, err
    assert "Traceback" not in err, err
    deadline = time.monotonic() + 5
    while _session(sid) and time.monotonic() < deadline:
        time.sleep(0.05)
    print(f"batch.sh ended {took:.2f} s after {signal.Signals(signum).name}, its last process "
          f"{time.monotonic() - start:.2f} s after it")
    return took, _session(sid)


def test_ctrl_c_stops_the_whole_batch(batch):
    """Ctrl-C (SIGINT to the process group): the script stops instead of starting anything else, choreo
    cleans up (the dance whose video was cut off leaves none of its set: no .npy, .json or video, no temp
    file), nothing is left running."""
    proc, out = batch
    os.killpg(proc.pid, signal.SIGINT)
    _, left = _stopped(proc, proc.pid, signal.SIGINT)
    assert left == []
    assert not out.exists() or not list(out.iterdir()), sorted(p.name for p in out.iterdir())


def test_kill_on_the_script_leaves_no_choreo_behind(batch):
    """`kill PID` (SIGTERM to the script alone): the script passes it on to choreo and waits for it."""
    proc, out = batch
    os.kill(proc.pid, signal.SIGTERM)
    _, left = _stopped(proc, proc.pid, signal.SIGTERM)
    assert left == []
    assert not list(out.glob(".*")), sorted(p.name for p in out.iterdir())


def test_one_choreo_call_for_all_styles(tmp_path):
    """The script calls `choreo generate` once, with every style (the model loads once), and passes on
    --skip-existing; a stand-in for choreo records the calls."""
    songs = tmp_path / "songs"
    songs.mkdir()
    for name in ("a.wav", "b.mp3"):
        (songs / name).write_bytes(b"")
    log = tmp_path / "calls.txt"
    fake = tmp_path / "choreo"
    fake.write_text(f'#!/bin/sh\necho "$@" >> "{log}"\n')
    fake.chmod(0o755)
    r = subprocess.run(["bash", str(BATCH), "--skip-existing", str(songs), str(tmp_path / "out"), "locking", "hip-hop"],
                       env=dict(os.environ, CHOREO=str(fake)), capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    calls = log.read_text().splitlines()
    assert len(calls) == 1, calls
    assert f"generate {songs}/a.wav {songs}/b.mp3 --style locking --style hip-hop" in calls[0]
    assert "--render" in calls[0] and "--skip-existing" in calls[0] and f"-o {tmp_path / 'out'}" in calls[0]
