"""The README's layout block matches the tree, and no module of choreo/ outgrows the size the project set."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MAX_LINES = 500
OVER_LIMIT_FOR_NOW: set[str] = set()  # a module allowed over MAX_LINES for a while, with the reason beside it

NAME = re.compile(r"(?<![\w./-])([A-Za-z_][\w]*(?:/[\w]+)*(?:\.py|\.sh|/))(?![\w])")


def _layout_entries() -> list[tuple[Path, list[str], list[str]]]:
    """(folder the entry is in, the names it starts with, the names in its description), from the README."""
    lines = (REPO / "README.md").read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("Layout (`tests/test_layout.py`"))
    entries: list[tuple[Path, list[str], list[str]]] = []
    for line in lines[start + 1 :]:
        if not line.strip():
            if entries:
                break
            continue
        indent = len(line) - len(line.lstrip())
        if indent in (4, 6):
            base = REPO if indent == 4 else REPO / "choreo"
            head, _, rest = line.strip().partition("  ")
            heads = [h.strip() for h in head.split(",") if h.strip()]
            entries.append((base, heads, NAME.findall(rest)))
        elif entries:
            entries[-1][2].extend(NAME.findall(line))
    return entries


def test_the_layout_block_is_found():
    entries = _layout_entries()
    assert len(entries) > 15
    assert any(heads == ["choreo/"] for _, heads, _ in entries)


def test_every_module_the_layout_names_exists():
    missing = []
    for base, heads, names in _layout_entries():
        for head in heads:
            if not (base / head).exists():
                missing.append(str((base / head).relative_to(REPO)))
        folders = [base / h for h in heads if h.endswith("/")] or [base]
        for name in names:
            candidates = [folder / name for folder in folders] + [base / name, REPO / name, REPO / "choreo" / name]
            if any(c.exists() for c in candidates):
                continue
            if any(any(folder.rglob(name.rstrip("/"))) for folder in folders if folder.is_dir()):
                continue  # e.g. nets/ inside generators/gendance/, named in the generators/ entry
            missing.append(f"{name} (in the entry {', '.join(heads)})")
    assert not missing, f"the README's layout names what the tree does not have: {missing}"


def test_no_module_is_over_the_limit():
    sizes = {p.relative_to(REPO).as_posix(): len(p.read_text().splitlines()) for p in (REPO / "choreo").rglob("*.py")}
    over = {path: n for path, n in sorted(sizes.items()) if n > MAX_LINES and path not in OVER_LIMIT_FOR_NOW}
    assert not over, f"modules over {MAX_LINES} lines (split them): {over}"
