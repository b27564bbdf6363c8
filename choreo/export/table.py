"""``csv`` / ``json``: frame, time and pixel x, y (y down) of the 21 joints, with a header naming them."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .. import skeleton
from .pixels import round_px


def _cell(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.3f}"


def _write_table(tmp: Path, stem: str, fmt: str, pixels: np.ndarray, fps: float, size: tuple[int, int]) -> int:
    T = len(pixels)
    times = np.arange(T) / fps
    if fmt == "csv":
        header = ["frame", "time"] + [f"{n}_{axis}" for n in skeleton.JOINTS for axis in ("x", "y")]
        lines = [",".join(header)]
        flat = pixels.reshape(T, -1)
        for t in range(T):
            lines.append(f"{t},{times[t]:.6f}," + ",".join(_cell(v) for v in flat[t]))
        (tmp / f"{stem}.csv").write_text("\n".join(lines) + "\n")
    else:
        frames = [
            {"frame": t, "time": round(float(times[t]), 6),
             "keypoints": [[round_px(x), round_px(y)] if math.isfinite(x) and math.isfinite(y) else None for x, y in pixels[t]]}
            for t in range(T)
        ]  # fmt: skip
        doc = {"joints": list(skeleton.JOINTS), "fps": fps, "width": size[0], "height": size[1],
               "units": "pixels, x right, y down", "frames": frames}  # fmt: skip
        (tmp / f"{stem}.json").write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    return 1
