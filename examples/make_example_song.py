"""Write the bundled example song, examples/song.wav: 30 s of synthetic drums, bass and chords at 120 BPM.

The song is made by choreo itself (choreo.synth.example_song, deterministic), so it can be shipped and
used in the quick start without any licence question. 22050 Hz mono 16-bit: 1.3 MB.

    python examples/make_example_song.py            (re-creates examples/song.wav)
"""

from __future__ import annotations

import sys
from pathlib import Path

from choreo.synth import example_song, write_wav

SECONDS, BPM, SAMPLE_RATE, SEED = 30.0, 120.0, 22050, 0


def main(out: Path = Path(__file__).resolve().parent / "song.wav") -> Path:
    audio = example_song(seconds=SECONDS, bpm=BPM, sr=SAMPLE_RATE, seed=SEED)
    return write_wav(out, audio, SAMPLE_RATE, force=True)


if __name__ == "__main__":
    path = main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent / "song.wav")
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB, {SECONDS:.0f} s at {BPM:.0f} BPM)")
