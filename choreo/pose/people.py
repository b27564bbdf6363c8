"""Who is in the video: people found by a sparse scan, linked into tracks, numbered and chosen.

The scan (:class:`~choreo.pose.blazepose.PersonScanner`, every few frames) gives every person's
landmarks. :func:`link_tracks` links them frame to frame by torso position (Hungarian matching on the
distance from each track's predicted torso centre, in units of the person's size), so a track is one
person (by position and by the colours of clothes and hair, :func:`appearance`); :func:`merge_tracks`
joins the pieces of one dancer who was lost for a while. :func:`people_from_tracks` drops short-lived tracks (false detections), numbers the people
left to right (1 = leftmost on average) and gives each a per-frame box to crop and a torso centre that
the tracking pass checks every pose against, so a clip never moves from one dancer to another.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .blazepose import MIN_VISIBILITY, _B

TORSO = [_B["left_shoulder"], _B["right_shoulder"], _B["left_hip"], _B["right_hip"]]
MATCH_GATE = 0.6  # max torso-centre distance to a track's prediction, in person sizes (grows while lost)
DUPLICATE_GATE = 0.25  # two detections closer than this (person sizes) are one person
MAX_LOST_SECONDS = 2.0  # a track unseen this long is closed; its person comes back as a new track
MIN_TRACK_SHARE = 0.15  # a person must be seen in this share of the scanned frames of the clip ...
MIN_TRACK_SCANS = 3  # ... and in at least this many scans
OWNER_GATE = 0.5  # a tracked pose must lie this close (person sizes) to its dancer's torso centre


APPEARANCE_WEIGHT = 1.0  # cost of a full appearance mismatch (Bhattacharyya distance 1), in gate units
LOOK_MARGIN = 0.12  # a detection this much closer in looks to another known dancer is never given to a track
LOOK_MERGE = 0.35  # two tracks that never meet are joined only when their looks are this close
ESTABLISHED = 3  # clear detections before a track's look is trusted
#: Bones whose pixels make a dancer's appearance: arms, torso sides, thighs (clothes), and the head (hair).
_LOOK_BONES = [(_B[a], _B[b]) for a, b in (
    ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"), ("right_shoulder", "right_elbow"),
    ("right_elbow", "right_wrist"), ("left_shoulder", "left_hip"), ("right_shoulder", "right_hip"),
    ("left_shoulder", "right_hip"), ("right_shoulder", "left_hip"), ("left_hip", "left_knee"),
    ("right_hip", "right_knee"), ("nose", "left_ear"), ("nose", "right_ear"),
)]  # fmt: skip


@dataclass
class Detection:
    frame: int
    center: np.ndarray  # (2,) torso centre, pixels
    box: np.ndarray  # (4,) x0, y0, x1, y1 of the visible landmarks, pixels
    score: float  # mean visibility
    look: Optional[np.ndarray] = None  # (H x S x V,) colour histogram of the dancer's clothes and hair

    @property
    def size(self) -> float:
        return float(max(self.box[2] - self.box[0], self.box[3] - self.box[1], 1.0))


def detection(frame: int, landmarks: np.ndarray, visibility: np.ndarray) -> Optional[Detection]:
    """One scanned pose -> a Detection (None when its torso is not seen)."""
    seen = visibility >= MIN_VISIBILITY
    if seen[TORSO].sum() < 3 or seen.sum() < 8:
        return None
    torso = landmarks[TORSO][seen[TORSO]]
    pts = landmarks[seen]
    box = np.array([pts[:, 0].min(), pts[:, 1].min(), pts[:, 0].max(), pts[:, 1].max()])
    return Detection(frame, torso.mean(0), box, float(visibility.mean()))


def appearance(hsv: np.ndarray, landmarks: np.ndarray, visibility: np.ndarray, size: float) -> Optional[np.ndarray]:
    """A colour histogram (HSV, 8 x 4 x 4 bins, sums to 1) of the pixels along the dancer's arms, torso,
    thighs and head: what tells two dancers apart when they cross."""
    import cv2

    mask = np.zeros(hsv.shape[:2], np.uint8)
    width = max(2, int(round(0.08 * size)))
    seen = visibility >= MIN_VISIBILITY
    for a, b in _LOOK_BONES:
        if seen[a] and seen[b]:
            pa, pb = np.round(landmarks[a]).astype(int), np.round(landmarks[b]).astype(int)
            cv2.line(mask, (int(pa[0]), int(pa[1])), (int(pb[0]), int(pb[1])), 255, width)
    if not mask.any():
        return None
    hist = cv2.calcHist([hsv], [0, 1, 2], mask, [8, 4, 4], [0, 180, 0, 256, 0, 256]).reshape(-1)
    total = hist.sum()
    return (hist / total).astype(np.float32) if total > 0 else None


def look_distance(a: Optional[np.ndarray], b: Optional[np.ndarray]) -> float:
    """Bhattacharyya distance of two appearance histograms (0 same, 1 disjoint; 0.5 when one is unknown)."""
    if a is None or b is None:
        return 0.5
    bc = float(np.sum(np.sqrt(a * b)))
    return float(np.sqrt(max(0.0, 1.0 - min(bc, 1.0))))


def deduplicate(dets: list[Detection]) -> list[Detection]:
    """The detections of one frame with near-copies of the same person removed (the best one kept)."""
    kept: list[Detection] = []
    for d in sorted(dets, key=lambda d: -d.score):
        if all(np.linalg.norm(d.center - k.center) > DUPLICATE_GATE * max(d.size, k.size) for k in kept):
            kept.append(d)
    return kept


@dataclass
class Track:
    dets: list[Detection] = field(default_factory=list)
    look_sum: Optional[np.ndarray] = None  # sum of the appearance of its clear detections
    n_looks: int = 0

    @property
    def look(self) -> Optional[np.ndarray]:
        return None if self.look_sum is None else self.look_sum / self.n_looks

    @property
    def established(self) -> bool:
        return self.n_looks >= ESTABLISHED

    def add(self, det: Detection, clear: bool = True) -> None:
        """Append a detection; its appearance counts for the track's when the dancer stood clear of others."""
        self.dets.append(det)
        if det.look is not None and clear:
            self.look_sum = det.look.copy() if self.look_sum is None else self.look_sum + det.look
            self.n_looks += 1

    def frames(self) -> set[int]:
        return {d.frame for d in self.dets}

    def predict(self, frame: int) -> np.ndarray:
        last = self.dets[-1]
        if len(self.dets) < 2:
            return last.center
        prev = self.dets[-2]
        velocity = (last.center - prev.center) / max(last.frame - prev.frame, 1)
        return last.center + velocity * min(frame - last.frame, 15)


def link_tracks(scans: list[list[Detection]], fps: float) -> list[Track]:
    """Per-scan detections (in frame order) -> tracks, one per person (Hungarian matching)."""
    from scipy.optimize import linear_sum_assignment

    open_tracks: list[Track] = []
    closed: list[Track] = []
    for dets in scans:
        if not dets:
            continue
        frame = dets[0].frame
        still = []
        for t in open_tracks:
            (still if (frame - t.dets[-1].frame) / fps <= MAX_LOST_SECONDS else closed).append(t)
        open_tracks = still
        matched_dets: set[int] = set()
        if open_tracks:
            cost = np.full((len(open_tracks), len(dets)), 1e6)
            known = [t for t in open_tracks + closed if t.established]
            for i, t in enumerate(open_tracks):
                lost = (frame - t.dets[-1].frame) / fps
                gate = MATCH_GATE * (1.0 + lost)
                pred, size = t.predict(frame), t.dets[-1].size
                for j, d in enumerate(dets):
                    dist = np.linalg.norm(d.center - pred) / max(size, d.size)
                    if dist >= gate:
                        continue
                    mine = look_distance(t.look, d.look)
                    if t.established and d.look is not None and any(
                        look_distance(o.look, d.look) + LOOK_MARGIN < mine for o in known if o is not t
                    ):
                        continue  # it looks like another dancer we know: not this track's
                    cost[i, j] = dist / gate + APPEARANCE_WEIGHT * mine
            rows, cols = linear_sum_assignment(cost)
            clear = [_clear_of_others(d, dets) for d in dets]
            for i, j in zip(rows, cols):
                if cost[i, j] < 1e6:
                    open_tracks[i].add(dets[j], clear[j])
                    matched_dets.add(j)
        for j, d in enumerate(dets):
            if j not in matched_dets:
                open_tracks.append(Track())
                open_tracks[-1].add(d)
    return closed + open_tracks


def _clear_of_others(det: Detection, dets: list[Detection]) -> bool:
    """No other detection's box overlaps this one's (so its colours are its own)."""
    for other in dets:
        if other is det:
            continue
        ox = min(det.box[2], other.box[2]) - max(det.box[0], other.box[0])
        oy = min(det.box[3], other.box[3]) - max(det.box[1], other.box[1])
        if ox > 0 and oy > 0:
            return False
    return True


def merge_tracks(tracks: list[Track], fps: float) -> list[Track]:
    """Join tracks that are one dancer, lost for a while or mixed up in a crowd: two tracks that never
    share a scan are joined when their looks are close (within LOOK_MERGE), or, where a look is not
    known, when one starts near where the other ended (half a person size, plus half per second apart);
    the closest pair first (looks, plus a little for the jump between them)."""
    tracks = [t for t in tracks if t.dets]
    while True:
        best = None
        for i, a in enumerate(tracks):
            fa = a.frames()
            for j in range(i + 1, len(tracks)):
                b = tracks[j]
                if fa & b.frames():
                    continue  # seen at the same moment: two dancers
                first, second = (a, b) if a.dets[0].frame <= b.dets[0].frame else (b, a)
                end = max((d for d in first.dets if d.frame < second.dets[0].frame), key=lambda d: d.frame, default=first.dets[-1])
                gap = abs(second.dets[0].frame - end.frame) / fps
                jump = np.linalg.norm(second.dets[0].center - end.center) / max(end.size, second.dets[0].size)
                if a.established and b.established:
                    looks = look_distance(a.look, b.look)
                    if looks >= LOOK_MERGE:
                        continue
                    cost = looks + 0.1 * min(jump / (1.0 + gap), 3.0)
                elif jump < 0.5 + 0.5 * gap and second.dets[0].frame > first.dets[-1].frame:
                    cost = LOOK_MERGE + jump
                else:
                    continue
                if best is None or cost < best[0]:
                    best = (cost, i, j)
        if best is None:
            return tracks
        _, i, j = best
        a, b = tracks[i], tracks[j]
        merged = Track(sorted(a.dets + b.dets, key=lambda d: d.frame))
        if a.look_sum is not None or b.look_sum is not None:
            merged.look_sum = sum(x.look_sum for x in (a, b) if x.look_sum is not None)
            merged.n_looks = a.n_looks + b.n_looks
        tracks[i] = merged
        del tracks[j]


@dataclass
class Person:
    """One dancer over the clip: ``number`` (1 = leftmost), where to look in every frame, and its score."""

    number: int
    frames: np.ndarray  # (F,) frame indices where the person is expected (absolute, in the video)
    centers: np.ndarray  # (F, 2) torso centre per frame, interpolated between scans
    boxes: np.ndarray  # (F, 4) box per frame, interpolated
    seen_share: float  # share of the clip's scans that found the person
    mean_size: float  # mean box size, pixels
    mean_x: float
    prominence: float = 0.0  # size x centrality x share: the default choice is the largest

    def at(self, frame: int) -> Optional[tuple[np.ndarray, np.ndarray]]:
        i = np.searchsorted(self.frames, frame)
        if i < len(self.frames) and self.frames[i] == frame:
            return self.centers[i], self.boxes[i]
        return None


def _interpolate(track: Track, every: int, fps: float, first: int, last: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A track's scans -> per-frame (frames, centres, boxes): linear between scans up to 2 s apart, held
    for one scan interval beyond its first and last scan."""
    f = np.array([d.frame for d in track.dets])
    c = np.array([d.center for d in track.dets])
    b = np.array([d.box for d in track.dets])
    spans = [np.arange(max(first, f[0] - every), f[0])]
    for a, z in zip(f[:-1], f[1:]):
        if (z - a) / fps <= MAX_LOST_SECONDS:
            spans.append(np.arange(a, z))
        else:
            spans += [np.arange(a, min(a + every, z)), np.arange(max(z - every, a + every), z)]
    spans.append(np.arange(f[-1], min(last, f[-1] + every) + 1))
    frames = np.unique(np.concatenate(spans)).astype(np.int64)
    centers = np.stack([np.interp(frames, f, c[:, k]) for k in range(2)], axis=1)
    boxes = np.stack([np.interp(frames, f, b[:, k]) for k in range(4)], axis=1)
    return frames, centers, boxes


def people_from_tracks(tracks: list[Track], n_scans: int, every: int, fps: float, first: int, last: int,
                       width: int, height: int) -> list[Person]:
    """The tracks that are people (seen often enough), numbered left to right, with per-frame boxes."""
    need = max(MIN_TRACK_SCANS, int(np.ceil(MIN_TRACK_SHARE * n_scans)))
    people = []
    for t in tracks:
        if len(t.dets) < min(need, max(n_scans, 1)):
            continue
        frames, centers, boxes = _interpolate(t, every, fps, first, last)
        size = float(np.mean([d.size for d in t.dets]))
        mean_x = float(np.mean([d.center[0] for d in t.dets]))
        share = len(t.dets) / max(n_scans, 1)
        centrality = 1.0 - 0.5 * abs(mean_x / width - 0.5) * 2.0
        people.append(Person(0, frames, centers, boxes, share, size, mean_x,
                             prominence=share * size / np.hypot(width, height) * centrality))
    people.sort(key=lambda p: p.mean_x)
    for i, p in enumerate(people, start=1):
        p.number = i
    return people
