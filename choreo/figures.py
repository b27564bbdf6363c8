"""The paper's pictures, drawn with OpenCV (no plotting library needed).

- :func:`pca_figure` — Fig. 3: style embeddings projected on their first two principal components,
  one colour per style.
- :func:`attention_figure` — Fig. 4: the distribution (mean and +-1 std, 5-95 % whiskers) of the
  attention weight on every (head, prototype) pair, one panel per style.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import cv2
import numpy as np

from .io_utils import atomic_path
from .metrics import fit_pca

# Tableau-like palette, BGR.
PALETTE = [(180, 119, 31), (14, 127, 255), (44, 160, 44), (40, 39, 214), (189, 103, 148), (75, 86, 140), (194, 119, 227), (127, 127, 127), (34, 189, 188), (207, 190, 23)]
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _text(img, text, org, scale=0.45, color=(40, 40, 40), thickness=1):
    cv2.putText(img, text, (int(org[0]), int(org[1])), FONT, scale, color, thickness, cv2.LINE_AA)


def pca_figure(embeddings: Mapping[str, np.ndarray], title: str = "style embeddings (PCA)", size=(760, 560)) -> np.ndarray:
    """Fig. 3: ``{style: (N, D) embeddings}`` -> BGR image."""
    names = list(embeddings)
    stacked = np.concatenate([np.asarray(embeddings[n], dtype=np.float64) for n in names])
    if len(stacked) >= 2:
        pca = fit_pca(stacked, 2)  # choreo.metrics' PCA: the one the style distances are measured in
        projected, var = pca.transform(stacked), np.nan_to_num(pca.explained_variance_ratio)
    else:
        projected, var = np.zeros((len(stacked), 2)), np.zeros(2)
    if projected.shape[1] < 2:  # a single embedding dimension: draw it on a flat second axis
        projected, var = np.pad(projected, ((0, 0), (0, 2 - projected.shape[1]))), np.pad(var, (0, 2 - len(var)))
    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    left, top, right, bottom = 60, 40, w - 150, h - 50
    lo, hi = projected.min(0), projected.max(0)
    span = np.maximum(hi - lo, 1e-9)
    lo, span = lo - 0.05 * span, span * 1.1
    cv2.rectangle(img, (left, top), (right, bottom), (120, 120, 120), 1)
    start = 0
    for k, name in enumerate(names):
        n = len(embeddings[name])
        pts = projected[start : start + n]
        start += n
        color = PALETTE[k % len(PALETTE)]
        for x, y in pts:
            px = left + (x - lo[0]) / span[0] * (right - left)
            py = bottom - (y - lo[1]) / span[1] * (bottom - top)
            cv2.circle(img, (int(px), int(py)), 3, color, -1, cv2.LINE_AA)
        cv2.circle(img, (right + 18, top + 12 + 22 * k), 5, color, -1, cv2.LINE_AA)
        _text(img, f"{name} ({n})", (right + 30, top + 17 + 22 * k))
    _text(img, title, (left, 25), 0.6)
    _text(img, f"PC1 ({100 * var[0]:.0f}% var)", ((left + right) // 2 - 50, h - 18))
    _text(img, f"PC2 ({100 * var[1]:.0f}%)", (5, top + 15), 0.4)
    return img


def attention_figure(attention: Mapping[str, np.ndarray], title: str = "attention weights per style", panel=(900, 170)) -> np.ndarray:
    """Fig. 4: ``{style: (N, H, P) attention}`` -> BGR image, a panel per style, a bar per (head, prototype)."""
    names = list(attention)
    w, ph = panel
    img = np.full((40 + ph * len(names), w, 3), 255, np.uint8)
    _text(img, title, (10, 25), 0.6)
    for k, name in enumerate(names):
        a = np.asarray(attention[name], dtype=np.float64)
        n, heads, protos = a.shape
        flat = a.reshape(n, heads * protos)
        mean, std = flat.mean(0), flat.std(0)
        p5, p95 = np.percentile(flat, 5, 0), np.percentile(flat, 95, 0)
        top = 40 + k * ph + 20
        bottom = 40 + (k + 1) * ph - 25
        left, right = 70, w - 10
        ymax = max(1e-6, float(p95.max()) * 1.1)
        cv2.line(img, (left, bottom), (right, bottom), (120, 120, 120), 1)
        _text(img, name, (5, top + 15), 0.5, PALETTE[k % len(PALETTE)], 2)
        _text(img, f"max {ymax:.2f}", (5, top + 35), 0.35)
        slot = (right - left) / (heads * protos)
        for j in range(heads * protos):
            x0 = left + j * slot
            cx = int(x0 + slot / 2)
            y = lambda v: int(bottom - v / ymax * (bottom - top))  # noqa: E731
            color = PALETTE[(j // protos) % len(PALETTE)]
            cv2.rectangle(img, (int(x0 + 2), y(mean[j])), (int(x0 + slot - 2), bottom), color, -1)
            cv2.line(img, (cx, y(p5[j])), (cx, y(p95[j])), (30, 30, 30), 1)
            cv2.line(img, (cx - 3, y(min(ymax, mean[j] + std[j]))), (cx + 3, y(min(ymax, mean[j] + std[j]))), (30, 30, 30), 1)
        for hd in range(heads):
            _text(img, f"head {hd + 1}", (left + hd * protos * slot + 4, bottom + 15), 0.35)
    return img


def write_png(path, image: np.ndarray, force: bool = False) -> Path:
    with atomic_path(path, force) as tmp:
        if not cv2.imwrite(str(tmp), image):
            raise OSError(f"could not encode {path}")
    return Path(path)
