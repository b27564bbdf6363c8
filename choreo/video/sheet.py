"""Contact sheets: evenly spaced (or chosen) frames of a dance in one PNG, each labelled with its time."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence, Union

import cv2
import numpy as np

from ..errors import OutputError
from ..io_utils import atomic_path
from .draw import DEFAULT_BACKGROUND, RGB, PathLike, _bgr, _check_poses, _following, check_size, default_line_width, draw_frame, fit_frame, parse_color

def render_sheet(
    poses: np.ndarray,
    out_png: PathLike,
    n: int = 12,
    columns: Optional[int] = None,
    cell_size: tuple[int, int] = (200, 240),
    fps: float = 30.0,
    colors=None,
    background: Union[str, RGB] = DEFAULT_BACKGROUND,
    line_width: Optional[int] = None,
    force: bool = False,
    follow: Union[bool, str] = "auto",
    frames: Optional[Sequence[int]] = None,
) -> Path:
    """A contact sheet PNG of ``n`` evenly spaced frames of ``poses (T, 21, 2)``, each labelled with its time
    (or of the given ``frames``: e.g. a strip across a join).

    All cells share one fit (the same scale as a video of the clip), in ``columns`` columns (default
    up to 6) of ``cell_size`` (width, height) pixels. ``follow`` as in :func:`render_video`.
    """
    p = _following(_check_poses(poses), fps, follow)
    if n < 1:
        raise OutputError(f"a contact sheet needs n >= 1 frames, got {n}")
    out_png = Path(out_png)
    if out_png.suffix.lower() != ".png":
        raise OutputError(f"{out_png}: the contact sheet must be a .png file")
    if frames is not None:
        indices = np.clip(np.asarray(list(frames), int), 0, len(p) - 1)
        n = len(indices)
    n = min(n, len(p))
    cols = columns or min(n, 6)
    rows = -(-n // cols)
    cw, ch = check_size(cell_size)
    fit = fit_frame(p, (cw, ch))
    lw = line_width or max(2, default_line_width((cw, ch)))
    bg = _bgr(parse_color(background))
    sheet = np.empty((rows * ch, cols * cw, 3), dtype=np.uint8)
    sheet[:] = bg
    if frames is None:
        indices = np.linspace(0, len(p) - 1, n).round().astype(int)
    label = tuple(min(255, v + 110) for v in bg)
    for k, t in enumerate(indices):
        r, c = divmod(k, cols)
        cell = sheet[r * ch : (r + 1) * ch, c * cw : (c + 1) * cw]
        draw_frame(cell, fit.to_pixels(p[t]), colors, lw, fit.head_radius_px)
        cv2.putText(cell, f"{t / fps:.1f}s", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, label, 1, cv2.LINE_AA)
        cv2.rectangle(cell, (0, 0), (cw - 1, ch - 1), label, 1)
    ok, data = cv2.imencode(".png", sheet)
    if not ok:
        raise OutputError(f"{out_png}: could not encode the PNG")
    with atomic_path(out_png, force) as tmp:
        tmp.write_bytes(data.tobytes())
    return out_png
