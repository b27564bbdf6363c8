"""Speed and memory of the music side: load + features for a 3-minute song, and a 1-hour file.

    python benchmarks/bench_audio.py              (both; ~2 minutes, writes ~0.7 GB of temp files)
    python benchmarks/bench_audio.py --no-hour    (the 3-minute song only)

The 3-minute song is a real recording from ../shared/data/music looped to 3 minutes when the data is
present, else the synthetic example song; it is written as a 44.1 kHz stereo WAV, the usual input.
Every measurement runs in a fresh Python process so that its peak RSS is its own:

- cold: a new process that imports choreo and extracts once (what one `choreo extract song` pays,
  including librosa's lazy imports and numba compiling the beat tracker);
- warm: a second song in the same process (what every further song of a batch costs);
- stages: where the warm time goes (cProfile, cumulative time of the librosa calls).

Prints a markdown table. The machine is shared with other jobs, so the times are upper bounds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SHARED_MUSIC = Path(os.environ.get("CHOREO_SHARED", REPO.parent / "shared")) / "data" / "music"

# Run inside the child processes: measure, print one JSON line.
CHILD = r"""
import json, resource, sys, time
def peak_rss_mb():
    # VmHWM is this process's own peak; ru_maxrss can inherit the parent's peak across fork + exec.
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
t0 = time.perf_counter()
import numpy as np
from choreo import audio
mode, path = sys.argv[1], sys.argv[2]
imported = time.perf_counter()
rss_after_import = peak_rss_mb()
result = {"import_s": imported - t0, "rss_import_mb": rss_after_import}
t = time.perf_counter(); y = audio.load_audio(path); result["load_s"] = time.perf_counter() - t
result["audio_mb"] = y.nbytes / 2**20
t, c = time.perf_counter(), time.process_time(); m = audio.music_features(y)
result["features_s"], result["features_cpu_s"] = time.perf_counter() - t, time.process_time() - c
result["frames"], result["tempo"], result["beats"] = m.n_frames, m.tempo, len(m.beat_times)
result["rss_peak_mb"] = peak_rss_mb()
if mode == "warm":
    t = time.perf_counter(); y = audio.load_audio(path); result["load_warm_s"] = time.perf_counter() - t
    t, c = time.perf_counter(), time.process_time(); m = audio.music_features(y)
    result["features_warm_s"], result["features_warm_cpu_s"] = time.perf_counter() - t, time.process_time() - c
    import cProfile, pstats
    profile = cProfile.Profile(); profile.enable(); audio.music_features(y); profile.disable()
    stats = pstats.Stats(profile).stats
    stages = {
        "tuning (piptrack)": ("piptrack",), "STFT + mel (60 fps)": ("stft", "melspectrogram"),
        "CQT chroma": ("chroma_cqt",), "YIN pitch": ("yin",), "RMS": ("rms",),
        "dB + MFCC": ("power_to_db", "mfcc"), "onset strength (x2)": ("onset_strength",),
        "tempo + beat tracker": ("_track_beats",),
    }
    times = {}
    for label, names in stages.items():  # time of the calls made directly from choreo/audio/features.py
        total = 0.0
        for (file, line, func), (cc, nc, tt, ct, callers) in stats.items():
            if func in names:
                total += sum(c[3] for (cfile, _, _), c in callers.items() if cfile.endswith(("choreo/audio/features.py",)))
        times[label] = total
    result["stages"] = times
print(json.dumps(result))
"""


def run_child(mode: str, path: Path) -> dict:
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", CHILD, mode, str(path)], capture_output=True, text=True, check=True)
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["process_wall_s"] = time.perf_counter() - start
    return result


def song_3min(folder: Path) -> tuple[Path, str]:
    import soundfile as sf

    from choreo import synth

    seconds, sr = 180.0, 44100
    source = SHARED_MUSIC / "lets-go-fishin.ogg"
    if source.is_file():
        y, file_sr = sf.read(str(source), dtype="float32", always_2d=True)
        import soxr

        y = soxr.resample(y, file_sr, sr) if file_sr != sr else y
        reps = int(np.ceil(seconds * sr / len(y)))
        stereo = np.tile(y, (reps, 1))[: int(seconds * sr)]
        what = f"{source.name} (real, looped to 3:00)"
    else:
        mono = synth.example_song(seconds=seconds, sr=sr)
        stereo = np.stack([mono, mono], axis=1)
        what = "synthetic example song, 3:00"
    path = folder / "song-3min.wav"
    sf.write(str(path), stereo, sr, subtype="PCM_16")
    return path, what


def song_1hour(folder: Path, three_minutes: Path) -> Path:
    """One hour of 44.1 kHz stereo 16-bit WAV (635 MB), written in blocks."""
    import soundfile as sf

    block, sr = sf.read(str(three_minutes), dtype="int16", always_2d=True)
    path = folder / "song-1hour.wav"
    with sf.SoundFile(str(path), "w", samplerate=sr, channels=block.shape[1], subtype="PCM_16") as f:
        for _ in range(20):
            f.write(block)
    return path


def cli_wall(path: Path, out: Path) -> float:
    exe = Path(sys.executable).with_name("choreo")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-c", "from choreo.cli import app; app()"]
    start = time.perf_counter()
    subprocess.run([*cmd, "extract", str(path), "-o", str(out), "-q", "--force"], check=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-hour", action="store_true", help="skip the 1-hour file")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="choreo-bench-audio-") as tmp:
        folder = Path(tmp)
        song, what = song_3min(folder)
        cold = run_child("cold", song)
        warm = run_child("warm", song)
        cli = cli_wall(song, folder)
        hour = None
        if not args.no_hour:
            long_song = song_1hour(folder, song)
            hour = run_child("cold", long_song)
            hour["file_mb"] = long_song.stat().st_size / 2**20

    print(f"## choreo.audio: 3-minute song = {what}, 44.1 kHz stereo WAV; {os.cpu_count()} cores, shared machine\n")
    print("| measurement | value |")
    print("|---|---|")
    print(f"| `choreo extract song.wav` (new process, wall) | {cli:.2f} s |")
    print(f"| cold process: import choreo.audio | {cold['import_s']:.2f} s |")
    print(f"| cold process: load_audio (decode, downmix, resample to 15360 Hz) | {cold['load_s']:.2f} s |")
    print(f"| cold process: music_features (first call: lazy imports + numba JIT) | {cold['features_s']:.2f} s "
          f"(CPU {cold['features_cpu_s']:.2f} s) |")
    print(f"| warm: load_audio | {warm['load_warm_s']:.2f} s |")
    print(f"| **warm: music_features, 3 minutes** | **{warm['features_warm_s']:.2f} s** "
          f"(CPU {warm['features_warm_cpu_s']:.2f} s) |")
    for label, seconds in warm["stages"].items():
        print(f"| &nbsp;&nbsp; stage: {label} (profiled) | {seconds:.2f} s |")
    print(f"| frames, tempo, beats | {warm['frames']}, {warm['tempo']:.1f} BPM, {warm['beats']} |")
    print(f"| peak RSS, 3-minute song (whole process) | {cold['rss_peak_mb']:.0f} MB "
          f"(after `import choreo.audio`: {cold['rss_import_mb']:.0f} MB; librosa, scipy and numba, "
          f"loaded on first use, are ~230 MB of the peak) |")
    if hour is not None:
        print(f"| 1-hour file ({hour['file_mb']:.0f} MB WAV): load_audio + music_features | "
              f"{hour['load_s']:.1f} s + {hour['features_s']:.1f} s (CPU {hour['features_cpu_s']:.1f} s), "
              f"{hour['frames']} frames |")
        print(f"| **peak RSS, 1-hour file (whole process)** | **{hour['rss_peak_mb']:.0f} MB** "
              f"(the mono 15360 Hz audio itself: {hour['audio_mb']:.0f} MB) |")


if __name__ == "__main__":
    main()
