"""``choreo export``: dances out to OpenPose JSON, OpenPose pose images / video, CSV and JSON."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, List, Optional

import typer

from ..errors import OutputError
from ._common import Force, Quiet, command, console, each_input, escape, print_paths, progress, report_batch

FORMAT_HELP = "openpose-json, pose-images, pose-video, csv or json."
# One rule for where exports go, the same as `generate --export`: beside the dance, unless -o says where.
ExportDir = Annotated[
    Optional[Path], typer.Option("--out-dir", "-o", help="Folder for the export folders (default: beside each dance).")
]


def check_export_options(
    fmt: str, size: str, margin: float, layout: str, fps: Optional[float], option: str = "--format", look: str = "openpose"
) -> tuple[int, int]:
    """Refuse bad options once, before any dance is read: -> (width, height)."""
    from ..export import FORMATS, LOOKS, OPENPOSE_LAYOUTS, parse_size

    if fmt not in FORMATS:
        raise OutputError(f"unknown {option} {fmt!r} (choose {', '.join(FORMATS)})")
    if look not in LOOKS:
        raise OutputError(f"unknown --look {look!r} (choose {', '.join(LOOKS)})")
    if look != "openpose" and fmt not in ("pose-images", "pose-video"):
        raise OutputError(f"--look {look} draws pose-images and pose-video; {option} {fmt} has no drawing")
    if layout not in OPENPOSE_LAYOUTS:
        raise OutputError(f"unknown --layout {layout!r} (choose {', '.join(OPENPOSE_LAYOUTS)})")
    if not (math.isfinite(margin) and 0 <= margin < 0.5):
        raise OutputError(f"--margin must be from 0 to 0.5 (a fraction of the frame), got {margin}")
    if fps is not None and not (math.isfinite(fps) and 1 <= fps <= 240):
        raise OutputError(f"--fps must be between 1 and 240, got {fps}")
    return parse_size(size)


def export_owned(stem: str):
    """Which entries of an existing ``<stem>-<format>/`` folder an export wrote, so that --force replaces
    them (and refuses a folder holding anything else: a NOTES.txt of the user's is never deleted)."""
    from ..export import LEGACY_PROVENANCE_NAME, PROVENANCE_NAME

    record = {PROVENANCE_NAME.split("/")[0], LEGACY_PROVENANCE_NAME}  # choreo/ (its export.json); an older export.json
    return lambda name: name in record or name.startswith(stem)


@command("export")
def export_command(
    dances: Annotated[
        List[Path],
        typer.Argument(help="Dances: .npy of `choreo generate` (with its .json) or .motion.npz of `choreo extract`.", show_default=False),
    ],
    fmt: Annotated[str, typer.Option("--format", "-F", help=FORMAT_HELP, show_default=False)] = "",
    out_dir: ExportDir = None,
    size: Annotated[str, typer.Option("--size", help="Frame size WIDTHxHEIGHT in pixels (even numbers).")] = "512x768",
    margin: Annotated[float, typer.Option("--margin", help="Fraction of the frame kept free on every side.")] = 0.05,
    layout: Annotated[str, typer.Option("--layout", help="openpose-json keypoints: body25 or coco18.")] = "body25",
    fps: Annotated[Optional[float], typer.Option("--fps", help="Frame rate to resample to (e.g. 8 or 16 for video models). Default: the dance's (30).")] = None,
    travel: Annotated[bool, typer.Option("--travel", help="Restore the floor travel where the source has it (a .motion.npz).")] = False,
    look: Annotated[str, typer.Option("--look", help="pose-images / pose-video drawing: openpose (ControlNet's annotator) or dwpose (MimicMotion's DWPose drawing).")] = "openpose",
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Export dances to the formats pose tools read: one folder [bold]<dance>-<format>/[/] each, with choreo/export.json (the dance's metadata, size and transform).

    openpose-json: <dance>_<frame>_keypoints.json per frame (BODY_25 or COCO-18); pose-images: the
    OpenPose drawing of ControlNet's annotator (ControlNet-OpenPose, AnimateDiff) as a PNG per frame;
    pose-video: the same as an MP4 (BT.709, tagged); csv / json: frame, time, pixel x, y and confidence
    of the 21 joints. The dancer fills the frame with one transform for the whole dance. The folders go
    beside each dance (as with `choreo generate --export`), or into -o.

    --look dwpose draws pose-images and pose-video as MimicMotion's DWPose pipeline does (the pictures
    MimicMotion-style models were trained on): sticks and dots 4 px at a 2160-px shorter side, so thin
    at 512 px; red and blue swapped against the OpenPose look (the nose is blue); each limb and dot
    dimmed by its confidence, and keypoints of confidence 0.3 or less left out. No hands or face (choreo
    has one point per hand). Pictures of both looks: docs/export-look-openpose.png, docs/export-look-dwpose.png.

    Examples:

      choreo export song.locking.npy --format pose-video --fps 16

      choreo export song.locking.npy --format pose-video --look dwpose --size 576x1024

      choreo export dances/*.npy --format openpose-json --layout coco18 -o poses/

      choreo export song.locking.npy --format pose-images --size 768x1024
    """
    from ..export import export_dance, export_folder
    from ..outputs import OutputSet

    if not fmt:
        raise OutputError(f"--format is required: {FORMAT_HELP}")
    w, h = check_export_options(fmt, size, margin, layout, fps, look=look)
    failures: list[tuple[str, str]] = []
    seen: dict[Path, Path] = {}
    missing = [d for d in dances if not d.exists()]
    failures.extend((str(d), f"{d}: no such dance file") for d in missing)  # said before any progress bar
    present = [d for d in dances if d not in missing]
    with progress(quiet or len(present) < 2) as bar:  # one dance: a 1/1 bar says nothing (and came before its error)
        task = bar.add_task("exporting", total=len(present))
        for dance in present:
            bar.update(task, description=dance.name)
            with each_input(failures, dance):
                folder = out_dir if out_dir is not None else dance.parent
                name = dance.name[: -len(".motion.npz")] if dance.name.endswith(".motion.npz") else dance.stem
                target = export_folder(folder, name, fmt).resolve()
                if target in seen:
                    raise OutputError(f"{dance}: same name as {seen[target]} (both would write {target.name})")
                with OutputSet(force=force) as outputs:
                    # The folder is made in a staging folder beside it and appears whole, exclusively (a
                    # second export racing this one fails instead of replacing it); --force replaces only
                    # a folder that holds nothing but what an export writes.
                    staged = outputs.folder(export_folder(folder, name, fmt), owned=export_owned(name))
                    result = export_dance(dance, fmt, staged.parent, size=(w, h), margin=margin, layout=layout, fps=fps,
                                          travel=travel, look=look)
                    outputs.commit()
                seen[target] = dance
                for note in result.notes:
                    if not quiet:
                        console.print(f"[yellow]note:[/] {escape(note)}", soft_wrap=True)
                print_paths([export_folder(folder, name, fmt)])
            bar.advance(task)
    report_batch(failures, len(dances), "dance")
