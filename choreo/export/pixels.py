"""Pixel space: ONE transform for the whole dance (``px = x * scale + x0``, ``py = y0 - y * scale``), the
renderer's own fit (:func:`choreo.video.fit_frame`), so the dancer fills the frame without pulsing."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np

from ..errors import OutputError

DEFAULT_SIZE: tuple[int, int] = (512, 768)
DEFAULT_MARGIN = 0.05  # fraction of the frame kept free on every side


@dataclass
class Transform:
    """Model space (y up) -> pixels (y down): ``px = x * scale + x0``, ``py = y0 - y * scale``."""

    scale: float
    x0: float
    y0: float

    def to_pixels(self, poses: np.ndarray) -> np.ndarray:
        from ..video.draw import pixels_from_model

        return pixels_from_model(poses, self.scale, self.x0, self.y0)

    def to_model(self, pixels: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`to_pixels`."""
        q = np.asarray(pixels, dtype=np.float64)
        return np.stack([(q[..., 0] - self.x0) / self.scale, (self.y0 - q[..., 1]) / self.scale], axis=-1)

    def to_dict(self) -> dict:
        return {
            "scale": self.scale,
            "x0": self.x0,
            "y0": self.y0,
            "pixels_from_model": "px = x * scale + x0; py = y0 - y * scale (model space: y up, torso ~ 1)",
            "model_from_pixels": "x = (px - x0) / scale; y = (y0 - py) / scale",
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Transform":
        return cls(float(d["scale"]), float(d["x0"]), float(d["y0"]))


def parse_size(text: Union[str, Sequence[int]]) -> tuple[int, int]:
    """'512x768' (or a (w, h) pair) -> (w, h): even numbers from 16 to 7680x4320, else OutputError."""
    from ..video import check_size

    if isinstance(text, str):
        parts = text.lower().replace("*", "x").split("x")
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise OutputError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 512x768")
        text = (int(parts[0]), int(parts[1]))
    return check_size(text)


def fit_transform(poses: np.ndarray, size: tuple[int, int], margin: float = DEFAULT_MARGIN) -> Transform:
    """One transform for the whole dance that fits every frame (and the head) into ``size``."""
    from ..video import fit_frame

    if not (0 <= margin < 0.5):
        raise OutputError(f"--margin must be from 0 to 0.5 (a fraction of the frame), got {margin}")
    f = fit_frame(poses, size, margin=margin)
    return Transform(f.scale, f.x0, f.y0)


def round_px(v: float) -> float:
    """A pixel coordinate as written: 3 decimals."""
    return round(float(v), 3)
