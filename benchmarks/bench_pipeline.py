"""Speed and memory of the whole pipeline for a 3-minute song, as a user runs it (one process each).

    python benchmarks/bench_pipeline.py [--model default] [--style locking] [--seconds 180] [--repeat 3] [--fresh-only]
    python benchmarks/bench_pipeline.py --song real-3-minutes.flac --repeat 3 --fresh-only
    python benchmarks/bench_pipeline.py --repeat 3 --compare ../main   (A/B against another checkout)

Prints a markdown table: wall time and peak RSS of `choreo extract`, `choreo generate` on the extracted
features, `choreo render`, and the whole `choreo generate song.wav --render`; then, in one process, the
model load, generation alone (features already extracted), and ten songs in one call vs ten calls.
The song is synthesised (choreo.synth.example_song, 22.05 kHz mono), so anyone can rerun this; ``--song``
takes a real one instead. With ``--repeat N`` each
fresh-process row is run N times, interleaved (extract, generate, render, whole, extract, ...), and the
best and the median are printed: the machine is shared with other jobs, whose load the header states.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHOREO = [str(Path(sys.executable).with_name("choreo"))]  # the console script of this interpreter


def timed(cmd: list[str], cwd: Path, env: dict | None = None) -> tuple[float, float]:
    """Wall seconds and peak RSS (MB, from GNU time) of one command in a fresh process."""
    start = time.perf_counter()
    result = subprocess.run(["/usr/bin/time", "-v", *cmd], cwd=cwd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(f"failed: {' '.join(cmd)}\n{result.stderr[-2000:]}")
    peak = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", result.stderr).group(1)) / 1024
    return wall, peak


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", default="default")
    parser.add_argument("--style", default="locking")
    parser.add_argument("--seconds", type=float, default=180.0, help="length of the synthetic song")
    parser.add_argument("--song", type=Path, help="a real song file instead of the synthetic one (used whole)")
    parser.add_argument("--repeat", type=int, default=1, help="runs of each fresh-process row (best and median shown)")
    parser.add_argument("--fresh-only", action="store_true", help="only the fresh-process table (skip the in-process rows)")
    parser.add_argument("--compare", type=Path, help="another checkout (e.g. main): each fresh-process run is repeated "
                        "with PYTHONPATH=COMPARE right after, so both see the same load (implies --fresh-only)")  # fmt: skip
    args = parser.parse_args()


    import torch

    torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))
    import choreo
    from choreo.synth import example_song, write_wav

    work = Path(tempfile.mkdtemp(prefix="choreo-bench-"))
    try:
        if args.song is not None:  # a real song (e.g. a 3-minute stereo FLAC), used whole
            song = work / f"song{args.song.suffix.lower()}"
            shutil.copy(args.song, song)
        else:
            song = work / "song.wav"
            write_wav(song, example_song(seconds=args.seconds, bpm=120, sr=22050, seed=0), 22050)
        name = song.name
        m = ["--model", args.model]
        whole = work / "whole"
        whole.mkdir()
        shutil.copy(song, whole / name)
        commands = [
            (f"choreo extract {name}", [*CHOREO, "extract", name, "-q", "--force"], work),
            ("choreo generate song.music.npz (features given)",
             [*CHOREO, "generate", "song.music.npz", "--style", args.style, "--seed", "0", "-q", "--force", *m], work),
            (f"choreo render song.<style>.npy --music {name}",
             [*CHOREO, "render", f"song.{args.style}.npy", "--music", name, "-q", "--force"], work),
            (f"choreo generate {name} --render (everything)",
             [*CHOREO, "generate", name, "--style", args.style, "--seed", "0", "--render", "-q", "--force", *m], whole),
        ]  # fmt: skip
        load_before = os.getloadavg()
        trees: dict[str, dict | None] = {"this": None}  # without --compare: choreo as the environment finds it
        if args.compare is not None:  # this script's checkout vs the other, each first on PYTHONPATH
            repo = Path(__file__).resolve().parents[1]
            trees = {str(path): {**os.environ, "PYTHONPATH": str(path)} for path in (repo, args.compare.resolve())}
        runs: dict[tuple[str, str], list[tuple[float, float]]] = {(t, n): [] for n, _, _ in commands for t in trees}
        for _ in range(max(1, args.repeat)):
            for name, cmd, cwd in commands:
                for tree, env in trees.items():  # interleaved: A, B, A, B, ...
                    runs[(tree, name)].append(timed(cmd, cwd, env))
        load_after = os.getloadavg()

        what = f"{args.song.name}" if args.song is not None else f"a {args.seconds / 60:.0f}-minute synthetic song"
        print(f"\n### Pipeline for {what} ({os.cpu_count()} cores, load average "
              f"{load_before[0]:.1f} before, {load_after[0]:.1f} after)\n")  # fmt: skip
        code = "| code " if len(trees) > 1 else ""
        if args.repeat > 1:
            print(f"| command (fresh process) {code}| best of {args.repeat}, wall s | median wall s | peak RSS MB |")
            print("|---|" + "---|" * bool(code) + "---:|---:|---:|")
        else:
            print(f"| command (fresh process) {code}| wall s | peak RSS MB |")
            print("|---|" + "---|" * bool(code) + "---:|---:|")
        for (tree, name), results in runs.items():
            walls = sorted(w for w, _ in results)
            peak = max(p for _, p in results)
            median = walls[len(walls) // 2] if len(walls) % 2 else (walls[len(walls) // 2 - 1] + walls[len(walls) // 2]) / 2
            label = f"| `{name}` " + (f"| {tree} " if code else "")
            if args.repeat > 1:
                print(f"{label}| {walls[0]:.2f} | {median:.2f} | {peak:.0f} |")
            else:
                print(f"{label}| {walls[0]:.2f} | {peak:.0f} |")

        if args.fresh_only or args.compare is not None:
            return
        # In one process: the pieces a Python user pays.
        t = time.perf_counter()
        model = choreo.load_model(args.model)
        load_s = time.perf_counter() - t
        music = choreo.load_music(work / "song.music.npz")
        choreo.generate(song, args.style, model=model, seed=0, music=music)  # warm-up
        t = time.perf_counter()
        dance = choreo.generate(song, args.style, model=model, seed=1, music=music)
        gen_s = time.perf_counter() - t
        short = [work / f"s{i}.wav" for i in range(10)]
        for i, path in enumerate(short):
            write_wav(path, example_song(seconds=20, bpm=100 + 5 * i, sr=22050, seed=i), 22050)
        out1, out10 = work / "one-call", work / "ten-calls"
        t = time.perf_counter()
        subprocess.run([*CHOREO, "generate", *map(str, short), "--style", args.style, "--seed", "0", "-q", "-o", str(out1), *m], check=True)
        one_call = time.perf_counter() - t
        t = time.perf_counter()
        for path in short:
            subprocess.run([*CHOREO, "generate", str(path), "--style", args.style, "--seed", "0", "-q", "-o", str(out10), *m], check=True)
        ten_calls = time.perf_counter() - t
        print("\n| in one process | value |")
        print("|---|---:|")
        print(f"| model load (`choreo.load_model`) | {load_s:.2f} s |")
        print(f"| generate {dance.seconds / 60:.0f} min of dance, features given | {gen_s:.2f} s ({dance.seconds / gen_s:.0f}x real time) |")
        print(f"| ten 20-s songs: one `choreo generate` call | {one_call:.1f} s |")
        print(f"| ten 20-s songs: ten calls | {ten_calls:.1f} s |")

    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
