"""Read coach dances from the formats people's tools write, as 21-joint :class:`Motion` clips at 30 fps.

Formats (picked from the path, see :func:`read_motion`):

* the data pack's ``.npz`` clips (``keypoints``, ``joint_names``, ``confidence``, ``fps``; 2D pixels y down
  or 3D metres y up), and the ``.motion.npz`` files :func:`extract_motion` writes;
* OpenPose output: a folder of ``*_keypoints.json`` (one per frame) or one such file; BODY_25, COCO-18
  and MPI-15 models; the main person is tracked across frames;
* BVH motion capture (parsed here, forward kinematics, joint names mapped to the choreo vocabulary);
* plain ``.npy`` arrays ``(T, J, 2|3)`` in a named ``layout``.

Every clip goes through the same steps: convert to the 21 joints (:func:`choreo.skeleton.convert`),
reject it if more than half of its frames lack the core joints, interpolate gaps up to 0.5 s, resample
to 30 fps, fill what is still missing from the parent joint (confidence stays 0 there), and for 3D
clips project to the front view. Every failure is a one-line :class:`~choreo.errors.MotionError`
naming the file.

Modules: ``common`` (the :class:`Motion` clip and those shared steps), one per format (``npz``: the
pack's clips and ``.motion.npz`` files, read and written; ``openpose``; ``bvh``; ``npy``), and ``read``
(:func:`read_motion`, :func:`find_motion_inputs`, :func:`extract_motion`). Everything is importable from
``choreo.motion_io`` itself.
"""

from __future__ import annotations

from ..errors import ChoreoError, MotionError
from .bvh import BvhJoint, bvh_forward_kinematics, bvh_joint_map, parse_bvh
from .common import (
    FPS,
    LAYOUT_NAMES,
    MAX_GAP_SECONDS,
    MAX_MISSING_FRACTION,
    MOTION_FORMAT_VERSION,
    MOTION_SUFFIX,
    Motion,
    PathLike,
    Progress,
    _clip_name,
)
from .npy import _read_npy
from .npz import write_motion_features
from .read import extract_motion, find_motion_inputs, motion_output_path, read_motion, without_extracted_sources

__all__ = [
    "FPS",
    "LAYOUT_NAMES",
    "MAX_GAP_SECONDS",
    "MAX_MISSING_FRACTION",
    "MOTION_FORMAT_VERSION",
    "MOTION_SUFFIX",
    "BvhJoint",
    "ChoreoError",
    "Motion",
    "MotionError",
    "PathLike",
    "Progress",
    "bvh_forward_kinematics",
    "bvh_joint_map",
    "extract_motion",
    "find_motion_inputs",
    "without_extracted_sources",
    "motion_output_path",
    "parse_bvh",
    "read_motion",
    "write_motion_features",
]
