"""`choreo live mic` through the real CLI, with a stand-in for the sound card.

This machine has no PortAudio, so the ``sounddevice`` package is replaced by a module of the test's own
(put first on PYTHONPATH): its input stream hands the CLI a click track in 512-sample blocks from a
thread, as PortAudio's callback does, at four times real time. What is tested is choreo's side of it: the
stream opened mono at the asked rate, the blocks danced as they come, the beat found, the record written
with the audio heard (.npy, .json and .wav), and the one-line errors for a missing package and for a
machine with no microphone."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

from choreo.constants import FPS

SR = 22050
CHOREO = [sys.executable, "-m", "choreo.cli"]

FAKE = '''
"""A stand-in for the sounddevice package: one input device that plays CHOREO_TEST_MIC (a .npy of float32
samples) into the callback, in blocks, from a thread, at four times real time; then silence."""
import os
import threading
import time

import numpy as np

opened = []


def query_devices(kind=None):
    if os.environ.get("CHOREO_TEST_NO_MIC"):
        raise ValueError("no input device")
    return {"name": "test microphone", "max_input_channels": 1}


class InputStream:
    def __init__(self, samplerate, channels, dtype, blocksize, callback):
        assert channels == 1 and dtype == "float32", (channels, dtype)
        self.samplerate, self.blocksize, self.callback = samplerate, blocksize, callback
        self.audio = np.load(os.environ["CHOREO_TEST_MIC"]).astype(np.float32)
        self.running = False
        with open(os.environ["CHOREO_TEST_MIC"] + ".opened", "w") as f:
            f.write(f"{samplerate} {channels} {dtype} {blocksize}")

    def start(self):
        self.running = True
        threading.Thread(target=self._play, daemon=True).start()

    def _play(self):
        n = self.blocksize
        for i in range(0, len(self.audio), n):
            if not self.running:
                return
            block = self.audio[i : i + n]
            if len(block) < n:
                block = np.pad(block, (0, n - len(block)))
            self.callback(block[:, None].copy(), n, None, None)
            time.sleep(0.25 * n / self.samplerate)
        while self.running:  # the room goes quiet: the stream goes on
            self.callback(np.zeros((n, 1), np.float32), n, None, None)
            time.sleep(0.25 * n / self.samplerate)

    def stop(self):
        self.running = False

    def close(self):
        self.running = False
'''


def _env(tmp_path: Path, **extra) -> dict:
    fake = tmp_path / "fake"
    fake.mkdir(exist_ok=True)
    (fake / "sounddevice.py").write_text(textwrap.dedent(FAKE))
    path = [str(fake)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    return dict(os.environ, PYTHONPATH=os.pathsep.join(path), OMP_NUM_THREADS="1", **extra)


def test_the_mic_is_danced_as_it_plays_and_the_record_keeps_what_it_heard(tmp_path):
    from choreo.synth import click_track

    audio = click_track(120.0, 12.0, SR, offset=0.3).astype(np.float32)
    np.save(tmp_path / "mic.npy", audio)
    env = _env(tmp_path, CHOREO_TEST_MIC=str(tmp_path / "mic.npy"))
    run = subprocess.run(CHOREO + ["live", "mic", "--style", "house", "--record", "room.npy", "--seconds", "10", "-s", "0"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "mic.npy.opened").read_text() == f"{SR} 1 float32 512"  # mono, at the asked rate
    poses = np.load(tmp_path / "room.npy")
    assert len(poses) == 10 * FPS and np.isfinite(poses).all()
    meta = json.loads((tmp_path / "room.json").read_text())
    import soundfile

    heard, rate = soundfile.read(str(tmp_path / "room.wav"), dtype="float32")
    assert rate == SR and abs(len(heard) - 10 * SR) <= 2 * 512  # the audio as heard, for `choreo render`
    assert np.allclose(heard[: 8 * SR], audio[: 8 * SR], atol=1e-4)
    assert abs(meta["tempo_bpm"] - 120.0) < 3.0, meta.get("tempo_bpm")  # the clicks' tempo, found live
    speed = np.linalg.norm(np.diff(poses, axis=0), axis=-1).mean(-1)
    assert speed[3 * FPS :].mean() > 0.005  # it dances


def test_no_package_and_no_microphone_are_one_line_each(tmp_path):
    run = subprocess.run(CHOREO + ["live", "mic", "--style", "house", "--record", "x.npy"], cwd=tmp_path,
                         env=dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(tmp_path / "nothing")),
                         capture_output=True, text=True, timeout=120)
    has_sounddevice = subprocess.run([sys.executable, "-c", "import sounddevice"], capture_output=True).returncode == 0
    if not has_sounddevice:
        assert run.returncode == 1 and len(run.stderr.strip().splitlines()) == 1, run.stderr
        assert "sounddevice" in run.stderr and "Traceback" not in run.stderr
    np.save(tmp_path / "mic.npy", np.zeros(SR, np.float32))
    env = _env(tmp_path, CHOREO_TEST_MIC=str(tmp_path / "mic.npy"), CHOREO_TEST_NO_MIC="1")
    run = subprocess.run(CHOREO + ["live", "mic", "--style", "house", "--record", "x.npy"], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 1 and run.stderr.strip().splitlines() == ["error: choreo live mic: no input device (microphone) found"], run.stderr
    assert not (tmp_path / "x.npy").exists()
