"""`choreo live`: the live dancer on click tracks with a known tempo, the shipped model, the CLI.

The dance is checked as danced: its moves start on the clicks once the tracker has locked, its bones keep
their lengths across joins, a break is held, the same audio and seed give the same dance whether it comes
from a file or from stdin, in any block sizes, and Ctrl-C ends a run with its record kept and nothing left
behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from choreo.constants import FPS

SR = 22050
CHOREO = [sys.executable, "-m", "choreo.cli"]


@pytest.fixture(scope="module")
def model():
    from choreo import api

    return api.load_model("default")


def _dance(model, audio, style="house", seed=0, block=512, **options):
    from choreo.live.dancer import LiveDancer

    dancer = LiveDancer(model, style, sr=SR, seed=seed, **options)
    frames = []
    for i in range(0, len(audio), block):
        frames += dancer.push(audio[i : i + block])
    return frames, dancer


def _click(bpm, seconds, offset=0.3):
    from choreo.synth import click_track

    return click_track(bpm, seconds, SR, offset=offset).astype(np.float32)


def test_moves_start_on_the_clicks_once_locked(model):
    """At 120 BPM the tracker locks within 5 s; every step planned after that starts within 2 frames of a
    click; the dance's own motion beats are nearer the clicks than beats shifted off them (BAS gain)."""
    from choreo.metrics.rhythm import beat_alignment_report

    bpm, offset = 120.0, 0.3
    frames, dancer = _dance(model, _click(bpm, 30.0, offset))
    locked = np.array([f.status["locked"] for f in frames])
    assert locked.any() and np.argmax(locked) / FPS < 5.0
    tempo = np.median([f.status["tempo"] for f in frames[-150:]])
    assert abs(tempo - bpm) / bpm < 0.02
    clicks = offset + 60.0 / bpm * np.arange(80)
    lock_frame = int(np.argmax(locked))
    starts = np.array([s["frame"] for s in dancer.planner.step_log if s["frame"] > lock_frame + 2 * FPS])
    assert len(starts) >= 8
    error = np.abs(starts[:, None] / FPS - clicks[None]).min(1)
    assert np.all(error <= 2.0 / FPS), error
    poses = np.stack([f.pose for f in frames])
    report = beat_alignment_report(poses[lock_frame:], clicks[clicks > lock_frame / FPS] - lock_frame / FPS)
    assert report["gain"] > 1.3, report


def test_same_audio_same_dance_in_any_blocks(model):
    audio = _click(100.0, 12.0)
    a, _ = _dance(model, audio, seed=4, block=512)
    b, _ = _dance(model, audio, seed=4, block=1777)
    c, _ = _dance(model, audio, seed=5, block=512)
    pa, pb, pc = (np.stack([f.pose for f in x]) for x in (a, b, c))
    assert pa.shape == pb.shape and np.array_equal(pa, pb)
    assert not np.allclose(pa, pc)


def _bones_hold(poses, dancer):
    """No bone of the dance is ever longer than the body's (x the foreshortening bound): one body across
    every join, whatever move or style it dances."""
    from choreo.generators.graph import body

    lengths = np.linalg.norm(poses[:, body.CHILD] - poses[:, body.PARENT], axis=-1)
    ratio = lengths / dancer.planner.lengths[None]
    assert ratio.max() <= body.MAX_RATIO * 1.02, ratio.max(0)


def test_joins_keep_the_bones_and_a_break_is_held(model):
    """One body across every join (no bone longer than the body's; the typical join changes the 2D bones
    as little as the offline dance's do); in 4 s of silence between two click passages the dancer moves far
    less than while the clicks play, and the tracker lets go of the beat there."""
    from choreo.metrics import mean_joint_speed
    from choreo.metrics.naturalness import join_bone_change

    audio = np.concatenate([_click(110.0, 12.0), np.zeros(4 * SR, np.float32), _click(110.0, 10.0)])
    frames, dancer = _dance(model, audio, style="locking")
    poses = np.stack([f.pose for f in frames])
    _bones_hold(poses, dancer)
    change = join_bone_change(poses, dancer.metadata()["joins"])
    assert change["joins"] >= 8 and change["median"] <= 0.12, change  # enough joins to judge; offline on this track: 0.05-0.11
    speed = mean_joint_speed(poses)
    silent = speed[int(13.5 * FPS) : int(16 * FPS)].mean()
    playing = speed[int(6 * FPS) : int(12 * FPS)].mean()
    assert silent < 0.35 * playing, (silent, playing)
    assert not any(f.status["locked"] for f in frames[int(14.5 * FPS) : int(16 * FPS)])


def test_style_and_strength_change_while_it_dances(model):
    from choreo.live.dancer import LiveDancer

    audio = _click(120.0, 16.0)
    dancer = LiveDancer(model, "popping", sr=SR, seed=1)
    frames = []
    for i in range(0, len(audio), 512):
        if i <= 8 * SR < i + 512:
            dancer.control({"style": "waltz"})
            dancer.control({"strength": 2.0})
            dancer.control({"style": "no-such-style"})  # refused in one line; the dance goes on
        frames += dancer.push(audio[i : i + 512])
    assert frames[-1].status["style"] == "waltz" and frames[-1].status["strength"] == 2.0
    assert any("no-such-style" in f.status.get("error", "") for f in frames)
    late = [s for s in dancer.planner.step_log if s["frame"] > 9 * FPS]
    styles = {int(dancer.planner.graph.move_style[s["move"]]) for s in late}
    assert styles == {dancer.planner.graph.bank.styles.index("waltz")}
    _bones_hold(np.stack([f.pose for f in frames]), dancer)


def test_the_m_key_mixes_towards_the_next_style_a_quarter_at_a_time(model):
    from choreo.live.dancer import LiveDancer
    from choreo.live.session import Session

    styles = ["popping", "waltz", "house"]
    audio = _click(120.0, 12.0)
    dancer = LiveDancer(model, "popping", sr=SR, seed=2)
    blocks = [audio[i : i + 512] for i in range(0, len(audio), 512)]
    session = Session(dancer, iter(blocks), styles=styles)
    sent, control = [], dancer.control
    dancer.control = lambda change: (sent.append(change), control(change))
    seen = []
    for k, block in enumerate(blocks):
        if k in (30, 90, 150, 210):  # m four times, 1.4 s apart
            session._key("m")
        frames = dancer.push(block)
        if frames:
            seen.append((frames[-1].status["mix"], frames[-1].status["style"]))
    assert sent == [{"mix": "popping=0.75,waltz=0.25"}, {"mix": "popping=0.5,waltz=0.5"}, {"mix": "popping=0.25,waltz=0.75"},
                    {"style": "waltz"}]
    mixes = [m for m, _ in seen if m]
    assert len(dict.fromkeys(mixes)) == 3  # each mix was danced, in turn
    assert seen[-1] == ("", "waltz")  # the fourth press lands on the next style itself
    late = [s for s in dancer.planner.step_log if s["frame"] > 10.5 * FPS]
    assert {int(dancer.planner.graph.move_style[s["move"]]) for s in late} == {dancer.planner.graph.bank.styles.index("waltz")}
    session._key("p")  # n/p go on from where the mix ended
    assert sent[-1] == {"style": "popping"}


def _write_song(path: Path, audio: np.ndarray) -> Path:
    import soundfile

    soundfile.write(str(path), audio, SR, subtype="FLOAT")
    return path


def test_file_and_stdin_give_the_same_dance_and_a_record_renders(tmp_path):
    from choreo.audio import load_audio
    from choreo.synth import drum_loop

    song = _write_song(tmp_path / "loop.wav", drum_loop(118.0, 10.0, SR, seed=2).astype(np.float32))
    env = dict(os.environ, OMP_NUM_THREADS="1")
    a = subprocess.run(CHOREO + ["live", str(song), "--style", "house", "--seed", "3", "--pace", "fast", "--record", "a.npy", "-q"],
                       cwd=tmp_path, capture_output=True, text=True, env=env, timeout=300)
    assert a.returncode == 0, a.stderr
    assert a.stdout.strip() == "a.npy"
    pcm = load_audio(song, SR).astype("<f4").tobytes()
    b = subprocess.run(CHOREO + ["live", "-", "--rate", str(SR), "--style", "house", "--seed", "3", "--record", "b.npy", "-q"],
                       cwd=tmp_path, input=pcm, capture_output=True, env=env, timeout=300)
    assert b.returncode == 0, b.stderr.decode()
    da, db = np.load(tmp_path / "a.npy"), np.load(tmp_path / "b.npy")
    assert da.shape[0] >= 9 * FPS and np.array_equal(da, db)
    assert (tmp_path / "b.wav").is_file()  # a stream's audio is kept beside its record
    import json

    meta = json.loads((tmp_path / "a.json").read_text())
    assert meta["live"] and meta["song"] == str(song.resolve()) and meta["sources"]
    r = subprocess.run(CHOREO + ["render", "b.npy", "--no-video", "--sheet", "b.png", "-q"], cwd=tmp_path, capture_output=True,
                       text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "b.png").stat().st_size > 1000


def test_bad_input_is_one_line(tmp_path):
    env = dict(os.environ, OMP_NUM_THREADS="1")

    def run(*args):
        r = subprocess.run(CHOREO + ["live", *args], cwd=tmp_path, capture_output=True, text=True, env=env, timeout=120)
        lines = [line for line in r.stderr.splitlines() if line.strip()]
        return r.returncode, lines

    song = _write_song(tmp_path / "s.wav", _click(100.0, 3.0))
    code, lines = run(str(song), "--style", "house")
    assert code == 1 and len(lines) == 1 and "--serve" in lines[0]
    code, lines = run("nope.wav", "--style", "house", "--record", "x.npy")
    assert code == 1 and len(lines) == 1 and "no such file" in lines[0]
    code, lines = run(str(song), "--style", "lockng", "--record", "x.npy")
    assert code == 1 and len(lines) == 1 and "locking" in lines[0]
    code, lines = run(str(song), "--style", "house", "--osc", "localhost", "--record", "x.npy")
    assert code == 1 and len(lines) == 1
    (tmp_path / "x.npy").write_bytes(b"mine")
    code, lines = run(str(song), "--style", "house", "--record", "x.npy", "--pace", "fast")
    assert code == 1 and len(lines) == 1 and "exists" in lines[0]
    assert (tmp_path / "x.npy").read_bytes() == b"mine"


def test_ctrl_c_keeps_the_record_and_leaves_nothing_behind(tmp_path):
    import socket

    song = _write_song(tmp_path / "long.wav", _click(120.0, 60.0))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.Popen(CHOREO + ["live", str(song), "--style", "house", "--record", "run.npy", "--serve", "--port", str(port)],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, start_new_session=True)
    try:
        deadline = time.time() + 60
        while time.time() < deadline:  # wait until the page is served: the dance is running
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.2)
        time.sleep(3.0)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == -signal.SIGINT, err.decode()  # it dies by the signal: a script stops too
    poses = np.load(tmp_path / "run.npy")
    assert 2 * FPS <= len(poses) <= 60 * FPS
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.wav", "run.json", "run.npy"]
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))  # the port is free again
