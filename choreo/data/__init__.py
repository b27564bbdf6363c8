"""Training data every family shares: clips, the hold-out split, the music offsets, training windows.

``config`` (:class:`DataConfig`, :func:`split_point`), ``sources`` (:func:`list_sources`, the music cache),
``align`` (:func:`check_alignment`), ``training`` (:class:`TrainingData`, :class:`Clip`).
"""

from .align import ALIGN_MIN_CONSISTENCY, ALIGN_MIN_DEPTH, ALIGN_SEGMENTS, Alignment, align_features, check_alignment
from .config import DataConfig, dataclass_from_dict, split_point
from .sources import AUDIO_EXTENSIONS, ClipSource, list_sources, load_music_features
from .training import Clip, TrainingData

__all__ = [
    "ALIGN_MIN_CONSISTENCY", "ALIGN_MIN_DEPTH", "ALIGN_SEGMENTS", "AUDIO_EXTENSIONS", "Alignment", "Clip", "ClipSource", "DataConfig",
    "TrainingData", "align_features", "check_alignment", "dataclass_from_dict", "list_sources", "load_music_features", "split_point",
]
