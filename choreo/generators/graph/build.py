"""Building the motion graph's bank: clean, distinct, one body, with the dancer's travel and foot contacts.

For every clip's train split (:func:`bank_from_data`):

1. glitches are repaired and the unusable frames (still openings and endings, T-poses) found
   (:mod:`.clean`);
2. its beat grid is made regular at the music's *fundamental* beat (:func:`fundamental_beats`: the
   Motorica grids skip beats, so their median interval spans two or three real beats);
3. beats whose motion repeats material already kept are dropped (:func:`.clean.duplicate_beats`), and
   a style over its budget keeps evenly spread blocks of beats (not the clips' openings);
4. what is left is cut into segments (runs of kept beats at least one style window long), each
   retargeted to its style's one body (:func:`.body.retarget`), with its travel, its foot contacts,
   the style encoder's window embeddings and where it came from (clip id, seconds, terms).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ...conditioning import regular_beats
from ...constants import FPS, NUM_JOINTS
from ...errors import ModelError
from ..bank import ClipBank, _half, motion_beat_grid
from . import body, clean


def fundamental_beats(beat_times: np.ndarray, tolerance: float = 0.18) -> np.ndarray:
    """Beats (s) at the music's fundamental period: the longest of the median interval, its half and its
    third of which nearly every interval is a whole multiple, with the skipped beats filled in."""
    beats = np.unique(np.asarray(beat_times, np.float64))
    beats = beats[np.isfinite(beats)]
    if len(beats) < 3:
        return regular_beats(beats)[0] if len(beats) >= 2 else beats
    intervals = np.diff(beats)
    median = float(np.median(intervals))
    for divisor in (1, 2, 3):
        period = median / divisor
        ratio = intervals / period
        if np.mean(np.abs(ratio - np.round(ratio)) < tolerance) >= 0.85 and np.mean(ratio >= 1 - tolerance) >= 0.95:
            break
    filled = [beats[:1]]
    for a, b in zip(beats[:-1], beats[1:]):
        k = max(1, int(round((b - a) / period)))
        filled.append(a + (b - a) * np.arange(1, k + 1) / k)
    return np.concatenate(filled)


def manifest_terms(data_dir) -> dict[str, str]:
    """Clip id -> its licence line from the pack's manifest.json (empty when there is none)."""
    path = Path(data_dir) / "manifest.json"
    try:
        clips = json.loads(path.read_text()).get("clips", [])
    except (OSError, ValueError, AttributeError):
        return {}
    return {str(c.get("id")): str(c.get("license", "")) for c in clips if isinstance(c, dict)}


REDISTRIBUTABLE = ("MIT", "free to modify and redistribute")  # licence lines of the pack that allow sharing the motion


def redistributable(terms: str) -> bool:
    """Whether a clip's licence line (the pack manifest's ``license``) allows redistributing its motion:
    it starts with "MIT", or says the motion is "free to modify and redistribute". Research-only, no
    licence stated and unknown terms do not."""
    terms = (terms or "").strip()
    return terms.startswith(REDISTRIBUTABLE[0]) or REDISTRIBUTABLE[1] in terms


def keep_redistributable(data) -> list[str]:
    """Drop from a TrainingData every clip whose terms do not allow redistribution, and every style left
    without a clip. Returns the names of the clips left out."""
    terms = manifest_terms(data.data_dir)
    kept = [c.name for c in data.clips if redistributable(terms.get(c.name, ""))]
    if not kept:
        raise ModelError("no clip of the pack allows redistribution")
    left_out = [c.name for c in data.clips if c.name not in set(kept)]
    data.keep_clips(kept)
    return left_out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def shared_skeleton(clips: list[np.ndarray]) -> np.ndarray:
    """The one body (B,): the median over clips of each clip's own bone lengths, left and right alike,
    scaled so that the torso (Neck - MidHip) is 1, as in model space."""
    lengths = np.median(np.stack([body.reference_lengths(c) for c in clips]), axis=0)
    lengths = 0.5 * (lengths + lengths[body.MIRROR_BONE])  # symmetric: a mirrored move has the same body
    torso = [k for k in range(body.N_BONES) if {int(body.PARENT[k]), int(body.CHILD[k])} == {1, 8}][0]
    return (lengths / lengths[torso]).astype(np.float32).astype(np.float64)  # as stored: a built bank and a loaded one agree


def prepare_clip(poses: np.ndarray, travel: np.ndarray | None, beat_times, skeleton: np.ndarray, reference=None):
    """One clip's poses (T, 21, 2) model space -> (retargeted poses, world travel (T, 2), contacts (T, 2),
    beat grid (s), repaired frame count, usable mask (T,)), before deduplication."""
    poses, repaired = clean.repair_glitches(poses)
    usable = clean.usable_frames(poses)
    if beat_times is not None and len(beat_times) >= 2:
        grid = fundamental_beats(beat_times)
    else:
        grid = motion_beat_grid(poses)
    grid = grid[(grid >= 0) & (grid < len(poses) / FPS)]
    retargeted = body.retarget(poses, skeleton, reference)
    travel = np.zeros((len(poses), 2), np.float32) if travel is None else np.asarray(travel, np.float32)[: len(poses)]
    contacts = body.foot_contacts(retargeted + travel[:, None, :])
    return retargeted, travel, contacts, grid, repaired, usable


def bank_from_data(data, encoder, max_style_frames: int | None, duplicate_threshold: float = 0.06, report=None,
                   terms: dict | None = None) -> ClipBank:
    """A graph bank from a :class:`choreo.data.TrainingData` (train splits, front view); see the module.
    ``terms``: clip id -> licence line (default: the manifest of the data folder); a clip named
    ``<style>/<id>`` (a folder without manifest) is looked up by its id."""
    terms = manifest_terms(data.data_dir) if terms is None else terms
    window, hop = encoder.window_frames, 15
    raw = []
    for clip in data.clips:
        keep = int(clip.train_end)
        if keep < window + 1:
            continue
        poses = clip.poses[0.0][:keep].reshape(keep, NUM_JOINTS, 2).astype(np.float32)
        raw.append((clip, poses))
    if not raw:
        raise ModelError("no clip long enough for a style window: nothing to put in the bank")
    # one body per style: the sources define their joints differently (a Motorica thigh is 0.66 of the
    # torso, the pack's median 0.99), so one body for all would deform every style but the commonest
    skeleton = np.stack([shared_skeleton([p for c, p in raw if c.style == s] or [p for _, p in raw]) for s in data.styles])
    prepared = []
    for clip, poses in raw:
        travel = None if clip.travel is None else clip.travel[: len(poses)]
        prepared.append((clip, *prepare_clip(poses, travel, clip.beat_times, skeleton[data.styles.index(clip.style)])))
    # per clip: which beats (beat i spans grid[i] .. grid[i + 2]) are usable and distinct
    by_style: dict[str, list[int]] = {}
    for i, item in enumerate(prepared):
        by_style.setdefault(item[0].style, []).append(i)
    beat_keep: dict[int, np.ndarray] = {}
    stats = {}
    for style, members in by_style.items():
        descriptors, flags = [], []
        for i in members:
            _, poses, _, _, grid, _, usable = prepared[i]
            d, ok = [], []
            for b in range(len(grid) - 2):
                lo, hi = int(grid[b] * FPS), int(np.ceil(grid[b + 2] * FPS)) + 1
                ok.append(bool(usable[lo:hi].all()))
                d.append(clean.beat_descriptor(poses, grid[b], grid[b + 2]))
            descriptors.append(np.asarray(d).reshape(len(d), -1) if d else np.zeros((0, 8 * NUM_JOINTS * 2)))
            flags.append(np.asarray(ok, bool))
        # distinct beats only, among the usable ones
        usable_desc = [d[f] for d, f in zip(descriptors, flags)]
        dup = clean.duplicate_beats(usable_desc, duplicate_threshold)
        kept_total = 0
        for i, f, du in zip(members, flags, dup):
            keep = f.copy()
            keep[np.flatnonzero(f)[du]] = False
            beat_keep[i] = keep
            grid = prepared[i][4]
            kept_total += int(sum(grid[b + 1] - grid[b] for b in np.flatnonzero(keep)) * FPS)
        budget = 1.0 if not max_style_frames else min(1.0, max_style_frames / max(kept_total, 1))
        if budget < 1.0:  # evenly spread blocks of 16 beats, not the clips' openings
            for i in members:
                keep = beat_keep[i]
                block = (np.arange(len(keep)) // 16)
                chosen = np.floor(block * budget + 1e-9) != np.floor((block + 1) * budget + 1e-9)
                beat_keep[i] = keep & chosen
        stats[style] = {"distinct_s": round(kept_total / FPS, 1), "budget": round(budget, 3)}
    poses_out, starts, style_of, names, beats_out, embeddings = [], [0], [], [], [], []
    travel_out, contacts_out, sources = [], [], []
    for i, (clip, poses, travel, contacts, grid, repaired, usable) in enumerate(prepared):
        keep = beat_keep.get(i, np.zeros(0, bool))
        frames = np.zeros(len(poses), bool)
        for b in np.flatnonzero(keep):
            frames[int(grid[b] * FPS) : int(np.ceil(grid[b + 2] * FPS)) + 1] = True
        for lo, hi in _runs(frames):
            if hi - lo < window + 1:
                continue
            segment = poses[lo:hi]
            seg_beats = grid[(grid * FPS >= lo) & (grid * FPS <= hi - 1)] - lo / FPS
            if len(seg_beats) < 3:
                continue
            wins = np.stack([segment[s : s + window] for s in range(0, len(segment) - window + 1, hop)])
            poses_out.append(segment)
            starts.append(starts[-1] + len(segment))
            style_of.append(data.styles.index(clip.style))
            names.append(clip.name)
            beats_out.append(np.asarray(seg_beats, np.float32))
            embeddings.append(_half(encoder.embed(wins)))
            travel_out.append(_half(travel[lo:hi] - travel[lo]))
            contacts_out.append(contacts[lo:hi])
            sources.append({"clip": clip.name, "start_s": round(lo / FPS, 3),
                            "terms": terms.get(clip.name, terms.get(clip.name.split("/")[-1], ""))})
    if not poses_out:
        raise ModelError("every clip was left out of the bank (too short, too still or duplicated)")
    if report is not None:
        report.update(stats)
    return ClipBank(_half(np.concatenate(poses_out)), np.asarray(starts, np.int64), np.asarray(style_of, np.int64), list(data.styles),
                    names, beats_out, embeddings, window, hop, travel=travel_out, contacts=contacts_out, sources=sources,
                    skeleton=skeleton)


def distinct_seconds(clips: list[tuple[np.ndarray, np.ndarray | None]], threshold: float = 0.06) -> float:
    """Seconds of distinct, usable material in clips [(poses (T, 21, 2) model space, beat times or None)]:
    what the motion graph can dance from them (still openings, T-poses and repeated beats not counted)."""
    descriptors, spans = [], []
    for poses, beat_times in clips:
        poses, _ = clean.repair_glitches(np.asarray(poses, np.float32))
        usable = clean.usable_frames(poses)
        grid = fundamental_beats(beat_times) if beat_times is not None and len(beat_times) >= 2 else motion_beat_grid(poses)
        grid = grid[(grid >= 0) & (grid < len(poses) / FPS)]
        rows, lengths = [], []
        for b in range(len(grid) - 2):
            lo, hi = int(grid[b] * FPS), int(np.ceil(grid[b + 2] * FPS)) + 1
            if usable[lo:hi].all():
                rows.append(clean.beat_descriptor(poses, grid[b], grid[b + 2]))
                lengths.append(grid[b + 1] - grid[b])
        descriptors.append(np.asarray(rows, np.float32).reshape(len(rows), 8 * NUM_JOINTS * 2))
        spans.append(np.asarray(lengths))
    duplicate = clean.duplicate_beats(descriptors, threshold)
    return float(sum(s[~d].sum() for s, d in zip(spans, duplicate) if len(s)))
