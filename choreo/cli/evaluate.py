"""``choreo evaluate``: rhythm, tempo and realism numbers for dances (a thin layer over choreo.metrics)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, List, Optional

import numpy as np
import typer

from ..constants import FPS
from ..errors import AudioError, ChoreoError, DataError, MotionError, OutputError
from ..messages import describe_failure
from ._common import Force, Quiet, command, console, out, progress, report_batch

if TYPE_CHECKING:
    from rich.table import Table

MIN_FRAMES = 30  # one second: shorter dances have no meaningful rhythm numbers
MOTION_SUFFIXES = (".npy", ".npz", ".json", ".bvh", ".csv")


# ---------------------------------------------------------------------------------------------- loading
def _to_model_space(poses: np.ndarray, confidence: Optional[np.ndarray] = None) -> np.ndarray:
    """Any (T, 21, 2) y-up poses -> model space (idempotent up to round-off for a dance already in it)."""
    from ..skeleton import fill_missing, normalize

    if confidence is not None or not np.isfinite(poses).all():
        poses = fill_missing(np.asarray(poses, np.float32), confidence)
    normed, _ = normalize(poses)
    return normed


def load_dance(path: Path) -> np.ndarray:
    """A dance file -> (T, 21, 2) float32 model space, read with ``choreo.motion_io.read_motion`` (a
    ``.npy`` of ``choreo generate`` as it is; any other motion file converted to the 21 joints, projected, y up)."""
    return _load(path)[0]


def _load(path: Path) -> tuple[np.ndarray, Optional[Path], float, Optional[np.ndarray]]:
    """(model-space poses, the clip's own song or None, time in the song of frame 0, the clip's own beat
    times in s when its source gives beats but no music)."""
    path = Path(path)
    if not path.exists():
        raise MotionError(f"{path}: file not found")
    from ..motion_io import read_motion  # imported when needed: `choreo --help` stays fast

    motion = read_motion(path)
    poses, confidence = motion.poses, motion.confidence
    song, offset = motion.music, float(motion.music_offset_s or 0.0)
    own_beats = None
    if motion.beat_times is not None and len(motion.beat_times) >= 2:
        own_beats = np.asarray(motion.beat_times, dtype=np.float64)
    poses = np.asarray(poses)
    if poses.ndim != 3 or poses.shape[1:] != (21, 2) or not np.issubdtype(poses.dtype, np.number):
        raise MotionError(f"{path}: expected poses of shape (T, 21, 2), got {poses.shape} {poses.dtype}")
    if len(poses) < MIN_FRAMES:
        raise MotionError(f"{path}: only {len(poses)} frames; a dance needs at least {MIN_FRAMES} (1 s at 30 fps)")
    finite = np.isfinite(poses).all(axis=(1, 2))
    if finite.mean() < 0.5:
        raise MotionError(f"{path}: {100 * (1 - finite.mean()):.0f} % of the frames contain NaN or inf")
    try:
        normed = _to_model_space(poses.astype(np.float32), confidence)
    except ChoreoError as exc:
        raise MotionError(f"{path}: {exc}") from None
    return normed, (Path(song) if song else None), offset, own_beats


def sidecar_song(dance_path: Path) -> Optional[Path]:
    """The song named by the dance's JSON sidecar ``<stem>.json`` (key ``song``), if there is one."""
    from ..api import sidecar_song as _sidecar_song

    return _sidecar_song(dance_path)


def music_beats(song: Path) -> np.ndarray:
    """Beat times (s) of a song file or of a ``.music.npz`` from ``choreo extract``."""
    song = Path(song)
    if not song.is_file():
        raise AudioError(f"{song}: music file not found")
    from ..api import load_music

    beats = np.asarray(load_music(song).beat_times, dtype=np.float64)
    if len(beats) < 2:
        raise AudioError(f"{song}: fewer than 2 beats found; no rhythm to score against")
    return beats


def _reference_files(path: Path) -> list[tuple[Path, bool]]:
    """(file, held-out split only) pairs of a reference: a file, a folder of dances or a training data folder."""
    if path.is_file():
        return [(path, False)]
    if not path.is_dir():
        raise DataError(f"--reference {path}: not found")
    if (path / "manifest.json").is_file() or any(p.is_dir() for p in path.iterdir()):
        from ..data import list_sources

        try:
            sources = list_sources(path)
        except ChoreoError:
            sources = []
        if sources:
            return [(s.motion_path, True) for s in sources]
    files = sorted(p for p in path.rglob("*") if p.suffix.lower() in MOTION_SUFFIXES and p.is_file() and not _is_sidecar(p))
    if not files:
        raise DataError(f"--reference {path}: no dance files (.npy, .npz, ...) in this folder")
    return [(f, False) for f in files]


def _is_sidecar(path: Path) -> bool:
    return path.suffix.lower() == ".json" and any(path.with_suffix(s).exists() for s in (".npy", ".npz"))


def load_reference(path: Path) -> list[np.ndarray]:
    """Real dances to compare with, model space. From a training data folder (the pack or
    ``<style>/<clip>`` folders) only each clip's held-out test split (its last 20 %, choreo.data.split_point)."""
    dances = []
    problems = []
    for file, held_out in _reference_files(Path(path)):
        try:
            poses = load_dance(file)
        except ChoreoError as exc:
            problems.append(str(exc))
            continue
        if held_out:
            from ..data import split_point

            poses = poses[split_point(len(poses)) :]
        if len(poses) >= MIN_FRAMES:
            dances.append(poses)
    if not dances:
        detail = f" (first problem: {problems[0]})" if problems else ""
        raise DataError(f"--reference {path}: no usable reference dance{detail}")
    return dances


# ---------------------------------------------------------------------------------------------- printing
def _fmt(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return f"{value:.{digits}f}"


def _bpm(period: Any) -> str:
    return f"{60.0 / period:.0f}" if isinstance(period, float) and math.isfinite(period) and period > 0 else "-"


def _tempo_cell(row: dict) -> str:
    if "tempo_ok_share" in row:
        return f"{100 * row['tempo_ok_share']:.0f} % ok"
    if "beat_period_s" not in row:
        return _bpm(row.get("dance_period_s"))
    verdict = "ok" if row.get("tempo_ok") else "no"
    return f"{_bpm(row.get('dance_period_s'))}/{_bpm(row.get('beat_period_s'))} {verdict}"


def _table(names: list[str], result: dict) -> "Table":
    from rich import box
    from rich.table import Table

    table = Table(box=box.SIMPLE_HEAD, show_edge=False, pad_edge=False, padding=(0, 1), collapse_padding=True)
    table.add_column("dance", overflow="fold", min_width=12)  # whole names (folded when narrow): two mixes never print alike
    for header, width in (("BAS", 5), ("shifted", 7), ("gain", 5), ("tempo", 11), ("jerk", 4), ("frozen", 6), ("bone CV", 7)):
        table.add_column(header, justify="right", no_wrap=True, min_width=width)

    def cells(row: dict) -> list[str]:
        frozen = row.get("frozen_share")
        return [
            _fmt(row.get("bas_own")), _fmt(row.get("bas_shifted")), _fmt(row.get("bas_gain"), 2), _tempo_cell(row),
            _fmt(row.get("jitter"), 0), "-" if frozen is None else f"{100 * frozen:.1f}%", _fmt(row.get("bone_cv")),
        ]  # fmt: skip

    for name, row in zip(names, result["dances"]):
        table.add_row(name, *cells(row))
    table.add_section()
    table.add_row(f"[bold]all {len(names)}[/]", *cells(result["summary"]))
    if "reference" in result:
        ref = result["reference"]
        table.add_row("real (reference)", "", "", "", "", _fmt(ref.get("jitter"), 0),
                      f"{100 * ref['frozen_share']:.1f}%", _fmt(ref.get("bone_cv")))  # fmt: skip
    return table


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


# ---------------------------------------------------------------------------------------------- command
@command("evaluate")
def evaluate_command(
    dances: Annotated[List[Path], typer.Argument(help="Dance files: .npy (T, 21, 2) from `choreo generate`, or any motion file.", show_default=False)],
    music: Annotated[
        Optional[List[Path]],
        typer.Option("--music", "-M", help="The music of the dances: once for all, or once per dance in order. Default: the song named in each dance's <stem>.json, or a real clip's own music (with its offset)."),
    ] = None,
    reference: Annotated[
        Optional[Path],
        typer.Option("--reference", "-R", help="Real dances to compare with (FID_k): a training data folder (its held-out 20 %), a folder of dances, or a file."),
    ] = None,
    json_out: Annotated[Optional[Path], typer.Option("--json", "-j", help="Also write every number to this JSON file (- prints the JSON alone on stdout).")] = None,
    seed: Annotated[int, typer.Option("--seed", "-s", min=0, help="Seed of the shifted-beat control (same seed, same numbers).")] = 0,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Score dances: beat alignment against their music and against off-beat control beats, tempo, realism.

    [bold]BAS[/] (paper Eq. 6, for every music beat its nearest dance beat, sigma 50 ms) is printed beside
    its control, the same dance against the same music's beats shifted by 1/4..3/4 of a beat: the
    [bold]gain[/] own / shifted is what counts (1 = no better than chance). [bold]tempo[/]: the dominant
    period of the joint speed over the music's beat period (ok at x0.5, x1 or x2, within 8 %).
    [bold]jitter[/]: mean jerk (torso/s^3); [bold]frozen[/]: share of near-still frames;
    [bold]bone CV[/]: variation of the 2D bone lengths. With [bold]--reference[/]: FID_k and Div_k on
    kinetic features, and the real dances' own row.

    Examples:

      choreo evaluate song.locking.npy

      choreo evaluate dances/*.npy --music song.wav --reference ../data/coach-v1 --json scores.json
    """
    from .. import metrics
    from ..io_utils import check_writable, save_json

    to_stdout = json_out is not None and str(json_out) == "-"
    if json_out is not None and not to_stdout:
        if json_out.exists() and not json_out.is_file():
            raise OutputError(f"--json {json_out}: not a regular file (use --json - to print the JSON)")
        check_writable(json_out, force)
    music = list(music or [])
    if len(music) not in (0, 1, len(dances)):
        raise ChoreoError(f"--music given {len(music)} times for {len(dances)} dances: give it once (for all) or once per dance")

    failures: list[tuple[str, str]] = []
    names, paths, poses_list, beats_list = [], [], [], []
    beat_cache: dict[Path, np.ndarray] = {}
    with progress(quiet, transient=True) as bar:
        task = bar.add_task("reading", total=len(dances))
        for i, path in enumerate(dances):
            try:
                poses, own_song, offset, own_beats = _load(path)
                song = music[i] if len(music) == len(dances) and len(music) > 1 else (music[0] if music else None)
                beats = None
                if song is None:  # the song a generated dance was made for, or a real clip's own music/beats
                    song = sidecar_song(path)
                    if song is None and own_song is not None:
                        song = own_song
                    elif song is None:
                        beats = own_beats
                    else:
                        offset = 0.0
                else:
                    offset = 0.0
                if song is not None:
                    key = Path(song).resolve()
                    if key not in beat_cache:
                        beat_cache[key] = music_beats(Path(song))
                    beats = beat_cache[key] - offset  # dance time: frame 0 happens at `offset` in the song
            except Exception as exc:  # noqa: BLE001 - the batch runner's rule: any failure is this dance's line
                if os.environ.get("CHOREO_DEBUG") and not isinstance(exc, ChoreoError):
                    raise
                failures.append((str(path), describe_failure(exc, path)))
            else:
                names.append(path.stem)
                paths.append(path)
                poses_list.append(poses)
                beats_list.append(beats)
            bar.advance(task)

        ref_dances = load_reference(reference) if reference is not None else None
        if not poses_list:
            report_batch(failures, len(dances), "dance")
        task = bar.add_task("scoring", total=len(poses_list))
        result = metrics.evaluate_dances(
            poses_list, beats_list, reference=ref_dances, seed=seed, progress=lambda done, total: bar.update(task, completed=done)
        )
    for row, path in zip(result["dances"], paths):
        row["file"] = str(path)
    result["settings"] = {
        "fps": FPS, "bas_sigma_s": metrics.BEAT_SIGMA_S, "bas_direction": "music_to_dance",
        "motion_smoothing_sigma_s": metrics.MOTION_SMOOTH_S, "shifts": "8 stratified in [0.25, 0.75] of the local beat period",
        "seed": seed, "tempo_multiples": list(metrics.TEMPO_MULTIPLES), "tempo_tolerance": 0.08,
        "frozen_threshold_torso_per_s": 0.05,
    }  # fmt: skip

    if to_stdout:
        quiet = True  # stdout carries the JSON only
    if not quiet:
        out.print(_table(names, result))
        out.print(
            "BAS: beat alignment (Eq. 6, sigma 50 ms) on the music's beats; shifted: on beats moved 1/4..3/4 of a beat; "
            "gain = BAS / shifted. tempo: dance/music BPM. jerk: torso/s^3. frozen: frames below 0.05 torso/s.",
            style="dim",
        )
        summary = result["summary"]
        if "fid_k" in summary:
            ref = result["reference"]
            line = f"FID_k {summary['fid_k']:.2f}  Div_k {summary['div_k']:.2f}  (real: Div_k {ref['div_k']:.2f}"
            if "fid_k_real_vs_real" in ref:
                line += f", real vs real FID_k {ref['fid_k_real_vs_real']:.2f}"
            out.print(line + f"; {ref['segment_frames']}-frame segments)")
        if not any(b is not None for b in beats_list):
            console.print("no music: give --music SONG (or keep the <stem>.json sidecar beside each dance) for BAS and tempo")
    if to_stdout:
        out.print_json(json.dumps(_json_safe(result)))
    elif json_out is not None:
        save_json(json_out, _json_safe(result), force=force)
        if not quiet:
            console.print(f"wrote {json_out}")
    report_batch(failures, len(dances), "dance")
