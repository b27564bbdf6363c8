"""Fault injection: choreo's promises under races, signals, kills, full disks and hostile files.

Each trial runs the real command line (``python -m choreo.cli``, this checkout's) in a fresh folder
with its own TMPDIR, does something hostile to it, and checks the promises:

- **failures**: the outcome was not the promised one (a race with two winners, a hostile file accepted,
  a refused run that exits 0, a signal that left the command running);
- **tracebacks**: a Python traceback or a raw warning on stderr;
- **stray files**: anything of choreo's temporaries left in the output folder or TMPDIR once the run is
  over (after a SIGKILL: once the next run has swept);
- **lost outputs**: an output that was there before and is gone or changed without --force succeeding,
  or an output reported written that is not whole.

    python benchmarks/fault_injection.py            # every class, 3 trials each
    python benchmarks/fault_injection.py -n 10      # more trials

The hostile inputs are generated here, never stored. The full-disk class mounts a 1-MB tmpfs and runs
only as root (skipped otherwise). The tests (tests/test_faults.py) run one trial of each class.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

REPO = Path(__file__).resolve().parents[1]


@dataclass
class Outcome:
    failures: list = field(default_factory=list)
    tracebacks: int = 0
    strays: list = field(default_factory=list)
    lost: list = field(default_factory=list)

    def merge(self, other: "Outcome") -> None:
        self.failures += other.failures
        self.tracebacks += other.tracebacks
        self.strays += other.strays
        self.lost += other.lost


def _env(tmpdir: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["OMP_NUM_THREADS"] = "1"
    env["TMPDIR"] = str(tmpdir)
    env["CHOREO_CACHE_DIR"] = str(tmpdir.parent / "cache")
    env.pop("CHOREO_DEBUG", None)
    env["COLUMNS"] = "200"
    return env


def choreo(args: list, cwd: Path, tmpdir: Path, **kw) -> subprocess.Popen:
    """The real ``choreo`` of this checkout, as a child process (SIGHUP at its default, as from a terminal)."""
    return subprocess.Popen([sys.executable, "-m", "choreo.cli", *map(str, args)], cwd=cwd, env=_env(tmpdir),
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            errors="replace", preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_DFL), **kw)


# A wrapper that runs one command and reports that command's own peak memory: RUSAGE_CHILDREN of this process
# is the largest of every child it has waited for (a test run's earlier 1.5-GB video extraction, say).
_PEAK = ("import resource, subprocess, sys; code = subprocess.run(sys.argv[1:]).returncode; "
         "sys.stderr.write('choreo-peak-kb %d\\n' % resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); sys.exit(code)")


def choreo_measured(args: list, cwd: Path, tmpdir: Path) -> subprocess.Popen:
    """:func:`choreo` inside :data:`_PEAK`: its stderr ends with a line ``choreo-peak-kb N`` (see :func:`peak_mb`)."""
    proc = subprocess.Popen([sys.executable, "-c", _PEAK, sys.executable, "-m", "choreo.cli", *map(str, args)], cwd=cwd,
                            env=_env(tmpdir), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, errors="replace", start_new_session=True)
    proc.choreo_group = True  # finish() kills the wrapper and its command together
    return proc


def peak_mb(stderr: str) -> tuple[float, str]:
    """(the command's peak memory in MB, its stderr without the wrapper's line); NaN when the line is missing."""
    lines = stderr.rstrip("\n").split("\n")
    if lines and lines[-1].startswith("choreo-peak-kb "):
        return int(lines[-1].split()[1]) / 1024, "\n".join(lines[:-1]) + "\n"
    return float("nan"), stderr


def finish(proc: subprocess.Popen, timeout: float) -> tuple[str, bool]:
    """(stderr, still running at ``timeout``): a process that does not end in time is killed."""
    try:
        return proc.communicate(timeout=timeout)[1], False
    except subprocess.TimeoutExpired:
        if getattr(proc, "choreo_group", False):
            os.killpg(proc.pid, signal.SIGKILL)
        else:
            proc.kill()
        return proc.communicate()[1], True


def run(args: list, cwd: Path, tmpdir: Path, timeout: float = 60) -> tuple[int, str, str]:
    proc = choreo(args, cwd, tmpdir)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


_RAW = re.compile(r"Traceback \(most recent call last\)|\w+Warning: |^\s+warnings\.warn", re.M)


def tracebacks(stderr: str) -> int:
    return len(_RAW.findall(stderr))


def strays(*folders: Path) -> list[str]:
    """choreo's temporaries (hidden ``.choreo-``/``.part`` names, ``choreo-*`` in TMPDIR) left in ``folders``."""
    found = []
    for folder in folders:
        if not folder.exists():
            continue
        for entry in folder.rglob("*"):
            name = entry.name
            if ".part" in name or ".choreo-" in name or name.startswith("choreo-") or name.endswith(".old"):
                found.append(str(entry))
    return found


class Sandbox:
    """A fresh working folder with its own TMPDIR (removed at the end)."""

    def __init__(self):
        self.root = Path(tempfile.mkdtemp(prefix="fault-"))
        self.work = self.root / "work"
        self.tmp = self.root / "tmp"
        self.work.mkdir()
        self.tmp.mkdir()

    def close(self):
        shutil.rmtree(self.root, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def write_dance(path: Path, frames: int = 150, seed: int = 0) -> Path:
    """A small (T, 21, 2) dance of the generated kind (model space) for render and export."""
    import numpy as np

    rng = np.random.default_rng(seed)
    base = np.zeros((21, 2), np.float32)
    base[:, 1] = np.linspace(-1, 1, 21)
    base[:, 0] = rng.normal(0, 0.2, 21)
    t = np.arange(frames)[:, None, None] / 30.0
    poses = base[None] + 0.1 * np.sin(2 * np.pi * t + rng.uniform(0, 6, (1, 21, 2)))
    np.save(path, poses.astype(np.float32))
    return path


def _tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# ------------------------------------------------------------------------------------------- races


def trial_race(kind: str) -> Outcome:
    """Two processes write the same output at once: exactly one wins, the other says "already exists",
    the output is whole, nothing stray."""
    o = Outcome()
    with Sandbox() as box:
        write_dance(box.work / "d.npy", 300)
        if kind == "render":
            args, target = ["render", "d.npy", "-o", "same.mp4", "--fast", "--no-music"], box.work / "same.mp4"
        else:
            args, target = ["export", "d.npy", "--format", "pose-images", "--size", "64x96", "-o", "out"], box.work / "out" / "d-pose-images"
        procs = [choreo(args, box.work, box.tmp) for _ in range(2)]
        results = [(p.wait(120), *p.communicate()) for p in procs]
        codes = sorted(r[0] for r in results)
        o.tracebacks += sum(tracebacks(r[2]) for r in results)
        if codes != [0, 1]:
            o.failures.append(f"race {kind}: exit codes {codes}, expected one 0 and one 1")
        loser = [r for r in results if r[0] == 1]
        if loser and "already exists" not in loser[0][2]:
            o.failures.append(f"race {kind}: the loser said {loser[0][2].strip()[-200:]!r}")
        if not target.exists():
            o.lost.append(str(target))
        elif kind == "export" and not (target / "choreo" / "export.json").is_file():
            o.lost.append(f"{target} without choreo/export.json")
        o.strays += strays(box.work, box.tmp)
    return o


def trial_skip_existing_race() -> Outcome:
    """Two ``export`` runs of the same three dances into one folder: every folder is whole, none lost."""
    o = Outcome()
    with Sandbox() as box:
        names = [write_dance(box.work / f"d{k}.npy", 120, k).name for k in range(3)]
        procs = [choreo(["export", *names, "--format", "csv", "-o", "out"], box.work, box.tmp) for _ in range(2)]
        results = [(p.wait(120), *p.communicate()) for p in procs]
        o.tracebacks += sum(tracebacks(r[2]) for r in results)
        for k in range(3):
            folder = box.work / "out" / f"d{k}-csv"
            if not ((folder / "choreo" / "export.json").is_file() and (folder / f"d{k}.csv").is_file()):
                o.lost.append(str(folder))
        o.strays += strays(box.work, box.tmp)
    return o


# ----------------------------------------------------------------------------------------- signals


def trial_signal(sig: int, delay: float) -> Outcome:
    """A signal ``delay`` s into a render: the command ends by the signal (or finished first), with either
    the whole video or none, a one-line message, nothing stray."""
    o = Outcome()
    with Sandbox() as box:
        write_dance(box.work / "d.npy", 900)
        (box.work / "old.txt").write_text("the user's")
        proc = choreo(["render", "d.npy", "-o", "v.mp4", "--sheet", "v.png", "--no-music"], box.work, box.tmp)
        time.sleep(delay)
        proc.send_signal(sig)
        err, hung = finish(proc, 60)
        if hung:
            o.failures.append(f"{signal.Signals(sig).name} at {delay} s: still running after 60 s")
        o.tracebacks += tracebacks(err)
        code = proc.returncode
        made = [(box.work / n).exists() for n in ("v.mp4", "v.png")]
        if code == 0:
            if not all(made):
                o.lost.append("exit 0 without both outputs")
        else:
            if code not in (-sig, 128 + sig, 1):
                o.failures.append(f"{signal.Signals(sig).name} at {delay} s: exit code {code}")
            if any(made) and not all(made):  # a signal after the set was placed leaves it whole: allowed
                o.failures.append(f"{signal.Signals(sig).name} at {delay} s: half a set left: {made}")
        if (box.work / "old.txt").read_text() != "the user's":
            o.lost.append("old.txt")
        o.strays += strays(box.work, box.tmp)
    return o


def trial_sigkill(delay: float) -> Outcome:
    """SIGKILL mid-render leaves what it leaves; the next run (of another output) sweeps it."""
    o = Outcome()
    with Sandbox() as box:
        write_dance(box.work / "d.npy", 900)
        write_dance(box.work / "e.npy", 60)
        proc = choreo(["render", "d.npy", "-o", "v.mp4", "--no-music", "--fast"], box.work, box.tmp)
        time.sleep(delay)
        proc.kill()
        proc.communicate()
        code, _, err = run(["render", "e.npy", "-o", "e.mp4", "--no-music", "--fast"], box.work, box.tmp)
        o.tracebacks += tracebacks(err)
        if code != 0:
            o.failures.append(f"the run after a SIGKILL failed: {err.strip()[-200:]}")
        o.strays += strays(box.work, box.tmp)
    return o


def trial_signal_while_starting(sig: int, delay: float) -> Outcome:
    """A signal while the program still imports its libraries: one line and the end by the signal, never a
    KeyboardInterrupt traceback from inside numpy's import (on a busy machine start-up takes a second). The
    first ~0.15 s on this machine are the interpreter's own start (site, runpy), before any of choreo runs:
    a signal then is Python's, so the trials begin at 0.25 s."""
    o = Outcome()
    with Sandbox() as box:
        write_dance(box.work / "d.npy", 60)
        proc = choreo(["render", "d.npy", "-o", "v.mp4", "--no-music"], box.work, box.tmp)
        time.sleep(delay)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        o.tracebacks += tracebacks(err)
        if proc.returncode not in (-sig, 128 + sig, 0):
            o.failures.append(f"{signal.Signals(sig).name} at {delay} s of start-up: exit code {proc.returncode}")
        if proc.returncode != 0 and len(err.strip().splitlines()) != 1:
            o.failures.append(f"{signal.Signals(sig).name} at {delay} s of start-up: said {err.strip()[-300:]!r}")
        o.strays += strays(box.work, box.tmp)
    return o


_SLOW_EXIT = ("import atexit, sys, time; atexit.register(time.sleep, 20); sys.argv[0] = 'choreo'; "
              "from choreo.cli import app; app(prog_name='choreo')")


def trial_signal_while_exiting(sig: int) -> Outcome:
    """A signal after the command said what it wrote, while Python exits (an atexit callback as slow as
    torch's can be): one line and the end by the signal, no traceback; the output is whole."""
    o = Outcome()
    with Sandbox() as box:
        write_dance(box.work / "d.npy", 60)
        proc = subprocess.Popen([sys.executable, "-c", _SLOW_EXIT, "export", "d.npy", "--format", "csv", "-o", "out"],
                                cwd=box.work, env=_env(box.tmp), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, errors="replace")
        written = proc.stdout.readline().strip()  # the path, printed once the export is in place
        time.sleep(0.5)  # the command is over: the interpreter is in its atexit callbacks
        proc.send_signal(sig)
        err, hung = finish(proc, 15)
        if hung:
            o.failures.append(f"{signal.Signals(sig).name} while exiting: still running after 15 s")
        o.tracebacks += tracebacks(err)
        if "while exiting" not in err:
            o.failures.append(f"{signal.Signals(sig).name} while exiting: said {err.strip()[-200:]!r}")
        if proc.returncode not in (-sig, 128 + sig):
            o.failures.append(f"{signal.Signals(sig).name} while exiting: exit code {proc.returncode}")
        if not written.endswith("d-csv") or not (box.work / "out" / "d-csv" / "d.csv").is_file():
            o.lost.append(f"the export said {written!r}")
        o.strays += strays(box.work, box.tmp)
    return o


# ----------------------------------------------------------------------------------- hostile inputs


def humanoid_bvh(path, value="0", frames=40):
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


def _hostile_inputs(folder: Path) -> dict[str, Path]:
    """Hostile files, made here (never committed): name -> path."""
    import numpy as np

    from choreo.skeleton import JOINTS

    files = {}
    k = (np.random.default_rng(0).random((300, 21, 2)) * 100).astype(np.float32)
    np.savez_compressed(folder / "fps-bomb.npz", keypoints=k, fps=np.float32(0.001), joint_names=np.array(JOINTS))
    files["npz fps=0.001 (20 KB)"] = folder / "fps-bomb.npz"
    np.savez_compressed(folder / "zeros.npz", keypoints=np.zeros((5_000_000, 25, 3), np.float32), fps=np.float32(30))
    files["npz of 1.5 GB zeros (1.5 MB)"] = folder / "zeros.npz"
    lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 0 0 0", "CHANNELS 3 Xposition Yposition Zposition"]
    for i in range(5000):
        lines += [f"JOINT j{i}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * 5001
    lines += ["MOTION", "Frames: 1", "Frame Time: 0.033333", " ".join(["0"] * (3 + 3 * 5000))]
    (folder / "deep.bvh").write_text("\n".join(lines))
    files["BVH 5000 levels deep"] = folder / "deep.bvh"
    os.mkfifo(folder / "pipe.npz")
    files["FIFO clip"] = folder / "pipe.npz"
    os.mkfifo(folder / "pipe.wav")
    files["FIFO song"] = folder / "pipe.wav"
    files["/dev/zero"] = Path("/dev/zero")
    (folder / "text.npy").write_text("not an array")
    files["text named .npy"] = folder / "text.npy"
    (folder / "empty.npz").mkdir()
    files["folder named like a clip"] = folder / "empty.npz"
    humanoid_bvh(folder / "huge.bvh", "1e308")
    files["BVH of 1e308 values"] = folder / "huge.bvh"
    import soundfile as sf

    with sf.SoundFile(folder / "silence.flac", "w", 8000, 1, format="FLAC", subtype="PCM_16") as f:
        for _ in range(30):
            f.write(np.zeros(8000 * 60, np.int16))
    files["FLAC of 30 min of silence (40 KB)"] = folder / "silence.flac"
    os.mkfifo(folder / "pipe.mp4")
    files["FIFO video"] = folder / "pipe.mp4"
    long_name = folder / ("x" * 245 + ".npy")
    write_dance(long_name, 30)
    files["output name > 255 bytes"] = long_name
    return files


def trial_hostile() -> Outcome:
    """Each hostile file, in one ``extract`` batch with a good clip: each is its own one-line failure, the
    good clip is written, exit 1; no file takes more than 1 GB or 10 s."""
    o = Outcome()
    with Sandbox() as box:
        files = _hostile_inputs(box.work)
        good = write_dance(box.work / "good.npy", 60)
        for label, path in files.items():
            began = time.perf_counter()
            proc = choreo_measured(["extract", path, "-o", "out", "--layout", "choreo21"], box.work, box.tmp)
            err, _ = finish(proc, 30)  # a hang shows as the time taken, below
            seconds = time.perf_counter() - began
            peak, err = peak_mb(err)
            o.tracebacks += tracebacks(err)
            lines = [line for line in err.strip().splitlines() if line.startswith("error:")]
            if proc.returncode != 1 or len(lines) != 1:
                o.failures.append(f"{label}: exit {proc.returncode}, stderr {err.strip()[-300:]!r}")
            if "unexpected" in err:
                o.failures.append(f"{label}: {lines[-1] if lines else err!r}")
            if seconds > 10:
                o.failures.append(f"{label}: took {seconds:.1f} s")
            if not peak <= 1024:  # (NaN: the wrapper was killed before it could say)
                o.failures.append(f"{label}: peak memory {peak:.0f} MB")
        # all at once, in one batch with the good clip: the batch goes on
        code, _, err = run(["extract", *files.values(), good, "-o", "batch", "--layout", "choreo21"], box.work, box.tmp)
        o.tracebacks += tracebacks(err)
        if code != 1 or not (box.work / "batch" / "good.motion.npz").is_file():
            o.failures.append(f"batch: exit {code}, good clip written: {(box.work / 'batch' / 'good.motion.npz').is_file()}")
        listed = err.count("\n  - ")
        if listed != len(files):
            o.failures.append(f"batch: {listed} failures listed for {len(files)} hostile inputs")
        o.strays += strays(box.work / "out", box.work / "batch", box.tmp)
    return o


def trial_escape() -> Outcome:
    """A file name with terminal escapes is printed without them."""
    o = Outcome()
    with Sandbox() as box:
        name = "\x1b]0;pwned\x07\x1b[2Jsong.npy"
        code, out, err = run(["render", name, "-o", "x.mp4"], box.work, box.tmp)
        if "\x1b" in err or "\x07" in err or "\x1b" in out:
            o.failures.append("an escape sequence reached the terminal")
        if code != 1:
            o.failures.append(f"exit {code}")
        o.tracebacks += tracebacks(err)
    return o


# ---------------------------------------------------------------------------------------- full disk


@contextlib.contextmanager
def small_disk(size: str = "1m"):
    """A tmpfs of ``size`` (root only): yields its folder, or None when it cannot be mounted."""
    folder = Path(tempfile.mkdtemp(prefix="fault-disk-"))
    mounted = False
    try:
        if os.geteuid() == 0:
            mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                                     capture_output=True).returncode == 0
        yield folder if mounted else None
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(folder)], capture_output=True)
        shutil.rmtree(folder, ignore_errors=True)


def trial_full_disk() -> Optional[Outcome]:
    """A disk that fills up: the export fails in one plain line naming the disk-full condition; a --force
    rerun over an existing export that fails leaves the old one whole; nothing stray."""
    o = Outcome()
    with small_disk("1m") as disk:
        if disk is None:
            return None
        with Sandbox() as box:
            write_dance(box.work / "big.npy", 3000)
            write_dance(box.work / "small.npy", 30)
            code, _, err = run(["export", "small.npy", "--format", "csv", "-o", disk], box.work, box.tmp)
            if code != 0:
                o.failures.append(f"small export on the small disk failed: {err.strip()[-200:]}")
            shutil.copy(box.work / "big.npy", box.work / "small.npy")  # the same name, now too big for the disk
            before = _tree(disk)
            code, _, err = run(["export", "small.npy", "--format", "json", "-o", disk], box.work, box.tmp)
            code2, _, err2 = run(["export", "small.npy", "--format", "csv", "-o", disk, "--force"], box.work, box.tmp)
            for c, e, what in ((code, err, "export"), (code2, err2, "export --force")):
                o.tracebacks += tracebacks(e)
                if c != 1 or "no space left" not in e:
                    o.failures.append(f"{what} on a full disk: exit {c}, {e.strip()[-200:]!r}")
            after = _tree(disk)
            if before != after:
                o.lost.append("the old export changed after a failed --force")
            o.strays += strays(disk, box.tmp)
    return o


def trial_full_tmpdir() -> Optional[Outcome]:
    """TMPDIR on a disk that is full (a 300-KB tmpfs): render fails in one line that says the temporary
    folder is full and which it is (it said only "ffmpeg failed (exit code 228)"); nothing is left."""
    o = Outcome()
    with small_disk("300k") as disk:
        if disk is None:
            return None
        with Sandbox() as box:
            write_dance(box.work / "d.npy", 900)
            env_tmp = disk / "tmp"
            env_tmp.mkdir()
            code, _, err = run(["render", "d.npy", "-o", "v.mp4", "--no-music"], box.work, env_tmp)
            o.tracebacks += tracebacks(err)
            if code != 1 or "temporary folder" not in err or str(env_tmp) not in err.replace("\n", ""):
                o.failures.append(f"render with a full TMPDIR: exit {code}, {err.strip()[-300:]!r}")
            if ".stage" in err or "v.mp4" not in err:
                o.failures.append(f"the message names a staged file, not v.mp4: {err.strip()[-300:]!r}")
            if (box.work / "v.mp4").exists():
                o.lost.append("v.mp4 written although the render failed")
            o.strays += strays(box.work, env_tmp)
    return o


# ------------------------------------------------------------------------------------------- caches


def trial_corrupt_cache() -> Outcome:
    """Cache entries spoiled four ways (cut, a poisoned array, another source, an old schema) and a corrupt
    MediaPipe bundle: each is detected, removed and reported in one note; a good entry is used."""
    import numpy as np

    from choreo import cache_entry
    from choreo.pose.blazepose import _bundle_ok

    o = Outcome()
    notes: list = []
    cache_entry.note_sink = notes.append
    try:
        with Sandbox() as box:
            arrays = {"landmarks_0": np.random.default_rng(0).random((50, 33, 2)).astype(np.float32)}
            good = box.work / "good.npz"
            cache_entry.write_entry(good, arrays, "a" * 64, "poses-v9")
            hit = cache_entry.read_entry(good, "a" * 64, "poses-v9")
            if hit is None or not np.array_equal(hit["landmarks_0"], arrays["landmarks_0"]):
                o.failures.append("a good cache entry was not used")

            def spoil_cut(p):
                p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])

            def spoil_poison(p):
                with np.load(p) as z:
                    data = {k: z[k] for k in z.files}
                data["landmarks_0"] = data["landmarks_0"] + 1  # the header's checksum is the old one
                np.savez(p, **data)

            cases = {"cut": (spoil_cut, "a" * 64, "poses-v9"), "poisoned": (spoil_poison, "a" * 64, "poses-v9"),
                     "another source": (None, "b" * 64, "poses-v9"), "old schema": (None, "a" * 64, "poses-v10")}
            for label, (spoil, source, schema) in cases.items():
                entry = box.work / f"{label.replace(' ', '-')}.npz"
                cache_entry.write_entry(entry, arrays, "a" * 64, "poses-v9")
                if spoil is not None:
                    spoil(entry)
                before = len(notes)
                if cache_entry.read_entry(entry, source, schema) is not None:
                    o.failures.append(f"a {label} cache entry was used")
                if entry.exists():
                    o.strays.append(f"the {label} entry was not removed")
                if len(notes) != before + 1:
                    o.failures.append(f"the {label} entry gave {len(notes) - before} notes, expected 1")
            bundle = box.work / "pose_landmarker_full.task"
            bundle.write_bytes(b"PK\x03\x04 not a zip")
            if _bundle_ok(bundle):
                o.failures.append("a corrupt .task bundle passed")
            o.strays += strays(box.work, box.tmp)
    finally:
        cache_entry.note_sink = None
    return o


# ------------------------------------------------------------------------------------------ tables


def classes(n: int) -> dict[str, Callable[[], list]]:
    sigs = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]
    delays = [0.6, 1.2, 2.0, 3.0]
    return {
        "race: two renders, one .mp4": lambda: [trial_race("render") for _ in range(n)],
        "race: two exports, one folder": lambda: [trial_race("export") for _ in range(n)],
        "race: two batches, same dances": lambda: [trial_skip_existing_race() for _ in range(n)],
        "signal mid-render (INT/TERM/HUP)": lambda: [trial_signal(sigs[k % 3], delays[k % len(delays)]) for k in range(n)],
        "signal while starting (INT/TERM/HUP)": lambda: [trial_signal_while_starting(sigs[k % 3], 0.25 + 0.15 * (k % 4))
                                                         for k in range(n)],
        "signal while exiting (INT/TERM/HUP)": lambda: [trial_signal_while_exiting(sigs[k % 3]) for k in range(n)],
        "SIGKILL mid-render, then a run": lambda: [trial_sigkill(delays[k % len(delays)]) for k in range(n)],
        "hostile inputs (12 kinds + batch)": lambda: [trial_hostile() for _ in range(n)],
        "escapes in a file name": lambda: [trial_escape() for _ in range(n)],
        "full disk (1-MB tmpfs, root)": lambda: [trial_full_disk() for _ in range(n)],
        "full TMPDIR (300-KB tmpfs, root)": lambda: [trial_full_tmpdir() for _ in range(n)],
        "corrupt caches (4 kinds + .task)": lambda: [trial_corrupt_cache() for _ in range(n)],
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-n", type=int, default=3, help="trials per class")
    args = parser.parse_args(argv)
    rows, bad = [], 0
    for name, make in classes(args.n).items():
        began = time.perf_counter()
        results = make()
        ran = [r for r in results if r is not None]
        if not ran:
            rows.append((name, 0, "-", "-", "-", "-", "skipped (needs root)"))
            continue
        total = Outcome()
        for r in ran:
            total.merge(r)
        bad += len(total.failures) + total.tracebacks + len(total.strays) + len(total.lost)
        rows.append((name, len(ran), len(total.failures), total.tracebacks, len(total.strays), len(total.lost),
                     f"{time.perf_counter() - began:.0f} s"))
        for detail in total.failures + total.strays + total.lost:
            print(f"  {name}: {detail}", file=sys.stderr)
    header = ("class", "trials", "failures", "tracebacks", "stray files", "lost outputs", "time")
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    line = lambda r: "| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths)) + " |"  # noqa: E731
    print(line(header))
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print(line(r))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
