"""The grid every song is put on: ``SAMPLE_RATE`` Hz, ``HOP_LENGTH`` samples per frame, ``FPS`` frames a second.

Why 15360 Hz, hop 512: the hop of a 30-fps frame must be an integer, and librosa's CQT is only fast when
the hop is divisible by 2^(n_octaves - 1) (it then halves the signal once per octave instead of using
ever longer filters): 22050 Hz gives hop 735 (odd: 15-18 s for 3 minutes), 24000 Hz gives hop 800 = 32 * 25
(6 octaves at most, ~2.3 s of features), 15360 Hz gives 512 = 2^9, so librosa's default 7-octave chroma
(C1-B7) runs on the fast path, and the whole feature set takes 1.2-1.8 s for 3 minutes (benchmarks/
bench_audio.py; the 24 kHz hop-800 option measured 2.3 s with one octave less). The cost is the band
above 7.68 kHz, which only the MFCC and onset channels could see (cymbal sizzle); chroma tops out at
4 kHz anyway.
"""

from __future__ import annotations

from ..constants import FPS

SAMPLE_RATE = 15360  # Hz; SAMPLE_RATE / HOP_LENGTH == FPS exactly, and HOP_LENGTH is a power of two
HOP_LENGTH = 512  # samples per frame
assert SAMPLE_RATE == FPS * HOP_LENGTH


def frames_for_duration(n_samples: int, sr: int) -> int:
    """Number of 30-fps frames of ``n_samples`` at ``sr``: ``floor(n_samples * FPS / sr + 1/2)``.

    This is the duration times 30 rounded half up, computed in integers so that no float rounding can
    change it.
    """
    return (2 * int(n_samples) * FPS + int(sr)) // (2 * int(sr))
