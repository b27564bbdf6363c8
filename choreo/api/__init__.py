"""The Python API under the CLI: load a model, fit and sample styles, generate and render dances.

    import choreo
    model = choreo.load_model()                      # the shipped default (sha256-checked)
    dance = choreo.generate("song.mp3", style="locking", model=model, seed=7)
    dance.save("song.locking.npy")                   # poses (T, 21, 2) + a JSON sidecar
    choreo.render(dance, "song.locking.mp4", music="song.mp3")

Every function raises :class:`choreo.ChoreoError` (with a one-line message) for bad input and prints
nothing; long work reports through an optional ``progress(done, total)`` callback. ``models`` loads
models, ``styles`` finds, fits and samples styles, ``dances`` generates, reads music and renders.
"""

from .dances import (DANCE_FORMAT_VERSION, FROZEN_SPEED, FROZEN_WARNING, MUSIC_SUFFIX, SHORT_STYLE_SECONDS, Dance, add_harmony,
                     generate, is_audio_song, load_music, read_init_pose, render, sidecar_song, song_seed)  # fmt: skip
from .models import Progress, accepted_fingerprints, load_model, model_styles_dir
from .styles import (MAX_SAMPLES, StyleSpec, canonical_style, fit_style, is_mix, load_style, motion_windows, read_clips,
                     sample_style, style_dirs, style_label, style_sources, usable_styles)  # fmt: skip

__all__ = [
    "DANCE_FORMAT_VERSION", "FROZEN_SPEED", "FROZEN_WARNING", "MAX_SAMPLES", "MUSIC_SUFFIX", "SHORT_STYLE_SECONDS", "Dance",
    "Progress", "StyleSpec", "accepted_fingerprints", "add_harmony", "canonical_style", "fit_style", "generate", "is_audio_song",
    "is_mix", "load_model", "load_music", "load_style", "model_styles_dir", "motion_windows", "read_clips", "read_init_pose",
    "render", "sample_style", "sidecar_song", "song_seed", "style_dirs", "style_label", "style_sources", "usable_styles",
]
