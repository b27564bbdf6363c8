"""The picture of docs/architecture.md: song -> features -> style -> generator family -> dance -> outputs.

    python scripts/architecture_figure.py [--out docs/architecture.png]

Each box names what flows; the small text under each arrow names the module that does it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# (label, what it is, x, y): the stages of the flow, left to right, then the three outputs
STAGES = [
    ("song", "wav, mp3, m4a, ...", 0.08, 0.68),
    ("features", "(T, 36) at 30 fps,\nbeats, tempo", 0.33, 0.68),
    ("style", "encoder -> attention\n-> Gaussian", 0.33, 0.18),
    ("generator family", "graph (default), gendance,\ntokens, baseline", 0.58, 0.43),
    ("dance", "(T, 21, 2)\n.npy + .json", 0.83, 0.43),
]
OUTPUTS = [
    ("render", "stick-figure MP4,\ncontact sheet", 1.07, 0.74),
    ("export", "OpenPose, CSV, JSON", 1.07, 0.43),
    ("live", "planned", 1.07, 0.12),
]
# (from, to, module doing it, where its label goes)
ARROWS = [
    ("song", "features", "audio/", (0.235, 0.72)),
    ("features", "generator family", "conditioning.py", (0.51, 0.62)),
    ("style", "generator family", "style_encoder/\nstyles/", (0.51, 0.22)),
    ("generator family", "dance", "generators/", (0.72, 0.29)),
    ("dance", "render", "video/", (0.925, 0.66)),
    ("dance", "export", "export/", (0.955, 0.475)),
    ("dance", "live", "", None),
]


def draw(out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

    fig, ax = plt.subplots(figsize=(13, 4.8), dpi=120)
    ax.set_xlim(-0.01, 1.15)
    ax.set_ylim(0, 1)
    ax.axis("off")
    where = {}
    for label, note, x, y in STAGES + OUTPUTS:
        planned = note == "planned"
        w, h = (0.19 if label == "generator family" else 0.14, 0.18) if (label, note, x, y) in STAGES else (0.14, 0.14)
        box = FancyBboxPatch((x - w / 2, y - h / 2), w, h, boxstyle="round,pad=0.01,rounding_size=0.02",
                             facecolor="#f4f4f4" if planned else "#e8f0fb", edgecolor="#999" if planned else "#2b5d9e",
                             linestyle="--" if planned else "-", linewidth=1.4)
        ax.add_patch(box)
        ax.text(x, y + 0.03, label, ha="center", va="center", fontsize=11, weight="bold", color="#222")
        ax.text(x, y - 0.035, note, ha="center", va="center", fontsize=7.5, color="#444")
        where[label] = (x, y, w, h)
    for a, b, module, label_at in ARROWS:
        xa, ya, wa, ha = where[a]
        xb, yb, wb, hb = where[b]
        if abs(ya - yb) > 0.25 and abs(xa - xb) < 0.05:  # straight down
            start, end = (xa, ya - ha / 2), (xb, yb + hb / 2)
        else:
            start, end = (xa + wa / 2, ya), (xb - wb / 2, yb)
        planned = b == "live"
        ax.add_patch(FancyArrowPatch(start, end, arrowstyle="-|>", mutation_scale=14, linewidth=1.3,
                                     color="#999" if planned else "#2b5d9e", linestyle="--" if planned else "-"))
        if module:
            ax.text(*label_at, module, ha="center", va="center", fontsize=8, family="monospace", color="#a0401a",
                    bbox={"facecolor": "white", "edgecolor": "none", "pad": 1.0})
    ax.text(0.57, 0.99, "choreo: a song and a style -> a dance", ha="center", va="top", fontsize=12, color="#222")
    ax.text(0.57, 0.0, "choreo/api/ strings these together; choreo/cli/ parses, calls the API and prints",
            ha="center", va="bottom", fontsize=8, color="#666")
    ax.set_ylim(-0.02, 1.0)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, bbox_inches="tight", facecolor="white")
    plt.close(fig)
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "architecture.png")
    args = parser.parse_args(argv)
    print(draw(args.out))


if __name__ == "__main__":
    main()
