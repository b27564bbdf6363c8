"""The 21-joint choreo skeleton: layout, converters from other joint sets, projection, model space.

A dance is ``poses (T, 21, 2)`` float32 at 30 fps, y UP, joints in the order of :data:`JOINTS`; model
space is what :func:`normalize` gives (see :mod:`choreo.skeleton.space`).

Modules: ``layout`` (the joints, bones, mirror map), ``convert`` (other joint sets -> the 21 joints),
``space`` (projection, mirror, lengths, :func:`normalize` / :func:`denormalize`) and ``gaps``
(:func:`interpolate_gaps`, :func:`fill_missing`, :func:`resample`, :func:`repair_spikes`). Everything is importable from
``choreo.skeleton`` itself.
"""

from __future__ import annotations

from ..errors import MotionError
from .convert import (
    BODY25_NAMES,
    COCO17_NAMES,
    COCO18_NAMES,
    EAR_HALF_SPACING,
    HAND_FOREARM_RATIO,
    LAYOUTS,
    MPI15_NAMES,
    NOSE_FORWARD,
    TOE_FORWARD_3D,
    TOE_SHIN_2D,
    TOE_SHIN_3D,
    convert,
    from_body25,
    from_coco,
)
from .gaps import fill_missing, interpolate_gaps, repair_spikes, resample
from .layout import BONES, CENTER, CORE_JOINTS, JOINT_INDEX, JOINTS, LEFT, MIRROR, NUM_JOINTS, RIGHT
from .space import (
    STANDARD_ROOT_HEIGHT,
    STANDARD_TORSO,
    NormParams,
    bone_lengths,
    denormalize,
    mirror,
    normalize,
    project,
    torso_length,
)

__all__ = [
    "BODY25_NAMES",
    "BONES",
    "CENTER",
    "COCO17_NAMES",
    "COCO18_NAMES",
    "CORE_JOINTS",
    "EAR_HALF_SPACING",
    "HAND_FOREARM_RATIO",
    "JOINTS",
    "JOINT_INDEX",
    "LAYOUTS",
    "LEFT",
    "MIRROR",
    "MPI15_NAMES",
    "MotionError",
    "NOSE_FORWARD",
    "NUM_JOINTS",
    "NormParams",
    "RIGHT",
    "STANDARD_ROOT_HEIGHT",
    "STANDARD_TORSO",
    "TOE_FORWARD_3D",
    "TOE_SHIN_2D",
    "TOE_SHIN_3D",
    "bone_lengths",
    "convert",
    "denormalize",
    "fill_missing",
    "from_body25",
    "from_coco",
    "interpolate_gaps",
    "mirror",
    "normalize",
    "project",
    "repair_spikes", "resample",
    "torso_length",
]
