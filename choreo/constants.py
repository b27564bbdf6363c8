"""The numbers every part of choreo agrees on, defined once.

Dances and music share one frame clock (``FPS``); a pose is the 21 choreo joints in (x, y), flattened
joint-major to ``POSE_DIM`` values; the music input of every generator is ``MUSIC_INPUT_DIM`` channels
per frame (``choreo.conditioning`` builds it): the audio features, then the rhythm channels below.
"""

from __future__ import annotations

FPS = 30  # dance and music frames per second
NUM_JOINTS = 21  # the choreo skeleton (choreo.skeleton.JOINTS)
POSE_DIM = 2 * NUM_JOINTS  # 42: (x, y) of the 21 joints, flattened joint-major
NUM_AUDIO_FEATURES = 36  # choreo.audio.NUM_FEATURES: MFCC, chroma, pitch, RMS, beat, onset

# Rhythm channels appended to the audio features (choreo.conditioning.raw_music_input), in this order.
BEAT_CHANNEL = NUM_AUDIO_FEATURES  # 1 at the frame of each beat
PHASE_SIN = NUM_AUDIO_FEATURES + 1  # sin(2 pi beat phase)
PHASE_COS = NUM_AUDIO_FEATURES + 2  # cos(2 pi beat phase)
HAS_AUDIO = NUM_AUDIO_FEATURES + 3  # 1 where the audio features are real (0: a clip without its music)
HAS_BEATS = NUM_AUDIO_FEATURES + 4  # 1 where the beat phase is known
NUM_RHYTHM_CHANNELS = 5
MUSIC_INPUT_DIM = NUM_AUDIO_FEATURES + NUM_RHYTHM_CHANNELS  # 41
