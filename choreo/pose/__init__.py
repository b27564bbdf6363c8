"""Dance poses from videos: MediaPipe BlazePose, offline, with choreo's own multi-person tracking.

``read_video(path, person=None | N | "all", start=, end=)`` -> :class:`VideoPoses` (its ``.motion(k)``
is a coach clip); ``is_video(path)``; ``VIDEO_SUFFIXES``. See :mod:`choreo.pose.extract` for how it works
and :mod:`choreo.pose.blazepose` for the 33-landmark -> 21-joint rules.
"""

from .blazepose import BLAZEPOSE_NAMES, CHOREO_VOCABULARY, INSTALL_HINT, MEDIAPIPE_PIN, to_choreo_names
from .extract import VideoPoses, cache_root, read_video
from .video import IMAGE_SUFFIXES, VIDEO_SUFFIXES, VideoInfo, is_video, probe, write_soundtrack

__all__ = [
    "BLAZEPOSE_NAMES", "CHOREO_VOCABULARY", "INSTALL_HINT", "MEDIAPIPE_PIN", "IMAGE_SUFFIXES", "VIDEO_SUFFIXES",
    "VideoInfo", "VideoPoses", "cache_root", "is_video", "probe", "read_video", "to_choreo_names", "write_soundtrack",
]
