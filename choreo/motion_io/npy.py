"""Plain ``.npy`` arrays ``(T, J, 2|3)`` in a named ``layout`` (what ``choreo generate`` writes is choreo21)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from .. import skeleton
from ..errors import MotionError
from ..io_utils import load_numpy
from .common import _COUNT_TO_LAYOUT, FPS, LAYOUT_NAMES, Motion, _clip_name, _finish


def _read_npy(path: Path, layout: Optional[str], fps: Optional[float]) -> Motion:
    try:
        array = load_numpy(path, archive=False)
    except (OSError, ValueError, EOFError) as exc:
        raise MotionError(f"{path}: not a readable .npy array ({exc})") from None
    if not np.issubdtype(array.dtype, np.number):
        raise MotionError(f"{path}: array of {array.dtype}, expected numbers")
    if array.ndim != 3 or array.shape[2] not in (2, 3):
        raise MotionError(
            f"{path}: array of shape {array.shape}, expected (frames, joints, 2 or 3) "
            "(a dance of choreo generate is (T, 21, 2))"
        )
    joints = array.shape[1]
    if layout is None:
        layout = _COUNT_TO_LAYOUT.get(joints)
        if layout is None:
            raise MotionError(f"{path}: {joints} joints match no known layout (use --layout: {', '.join(LAYOUT_NAMES)})")
    if layout not in skeleton.LAYOUTS:
        raise MotionError(f"{path}: unknown layout {layout!r} (choose {', '.join(LAYOUT_NAMES)})")
    names = skeleton.LAYOUTS[layout]
    if joints != len(names):
        guess = _COUNT_TO_LAYOUT.get(joints)
        hint = f" (try --layout {guess})" if guess else ""
        raise MotionError(f"{path}: {joints} joints, but layout {layout} has {len(names)}{hint}")
    kp = array.astype(np.float64)
    conf = None
    if layout == "choreo21":
        source = "npy"  # 2D: x, y up (model space or any units); 3D: x, y up, z
    elif kp.shape[2] == 3:
        # OpenPose/COCO arrays with a third column are (x, y, score) in pixels, y down.
        conf = kp[..., 2]
        kp = kp[..., :2].copy()
        kp[conf <= 0] = np.nan
        kp[..., 1] = -kp[..., 1]
        source = "npy"
    else:
        kp = kp.copy()
        kp[..., 1] = -kp[..., 1]  # pixels, y down -> y up
        source = "npy"
    return _finish(path, kp, names, conf, fps or FPS, source, name=_clip_name(path))
