"""``csv`` / ``json``: frame, time and pixel x, y (y down) and confidence of the 21 joints, with a header naming
them and their units.

CSV columns: ``frame``, ``time_s`` (seconds), then per joint ``<joint>_x_px``, ``<joint>_y_px`` (pixels of the
export frame, x right, y down, empty for a missing joint) and ``<joint>_conf`` (0-1: the dance's confidence,
see :func:`choreo.export.joint_confidence`; 0 for a missing joint). The units are in the names, so any CSV
reader (pandas, a spreadsheet) takes the header as it is."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .. import skeleton
from .pixels import round_px


def _cell(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.3f}"


def _conf(c: float) -> str:
    return f"{c:.4f}" if c > 0 else "0"


def _write_table(
    tmp: Path, stem: str, fmt: str, pixels: np.ndarray, conf: np.ndarray, fps: float, size: tuple[int, int]
) -> int:
    """``pixels (T, 21, 2)`` y down, ``conf (T, 21)`` -> ``<stem>.csv`` or ``<stem>.json`` in ``tmp``."""
    T = len(pixels)
    times = np.arange(T) / fps
    present = np.isfinite(pixels).all(-1)
    conf = np.where(present, conf, 0.0)
    if fmt == "csv":
        header = ["frame", "time_s"] + [f"{n}_{col}" for n in skeleton.JOINTS for col in ("x_px", "y_px", "conf")]
        lines = [",".join(header)]
        for t in range(T):
            cells = [f"{_cell(x)},{_cell(y)},{_conf(c)}" for (x, y), c in zip(pixels[t], conf[t])]
            lines.append(f"{t},{times[t]:.6f}," + ",".join(cells))
        (tmp / f"{stem}.csv").write_text("\n".join(lines) + "\n")
    else:
        frames = [
            {"frame": t, "time": round(float(times[t]), 6),
             "keypoints": [[round_px(x), round_px(y)] if math.isfinite(x) and math.isfinite(y) else None for x, y in pixels[t]],
             "confidence": [round(float(c), 4) for c in conf[t]]}
            for t in range(T)
        ]  # fmt: skip
        doc = {"joints": list(skeleton.JOINTS), "fps": fps, "width": size[0], "height": size[1],
               "units": "pixels, x right, y down", "time_units": "seconds",
               "confidence": "0-1 per joint, the dance's (1.0 for a generated dance); 0 for a missing joint",
               "frames": frames}  # fmt: skip
        (tmp / f"{stem}.json").write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    return 1
