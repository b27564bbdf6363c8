"""The graph's moves: every bank clip cut at its (snapped) beats into moves of 1, 2 and 4 beats, their
style embedding, energy and accents, the hand-overs between them (:func:`.plan.find_transitions`) as
edges between plan states, and the time warp that lands a move's beats on the song's.

:class:`Moves` is a part of :class:`choreo.generators.graph.GraphGenerator`: it reads the generator's
``bank`` and ``config`` and keeps the move tables on it."""

from __future__ import annotations

import numpy as np

from ...constants import FPS, NUM_JOINTS
from ...errors import ModelError
from ...skeleton import JOINT_INDEX, mirror
from . import body, plan


def snap_to_motion_beats(beats: np.ndarray, poses: np.ndarray, fraction: float, return_snapped: bool = False):
    """Move each beat (s) of a clip to its dancer's nearest motion beat (a slow-down, the moment the eye
    reads as the dancer's beat) within ``fraction`` of the local beat period; others stay. poses (T, 21, 2).

    Cutting moves there and warping those points onto the song's beats puts the dance's accents on the
    music's beats even where the source's own sync is loose (the Dance-with-Melody offsets)."""
    from ...metrics import motion_beats

    beats = np.sort(np.asarray(beats, float))
    events = np.asarray(motion_beats(poses, FPS), float) if len(beats) >= 2 and fraction > 0 else np.zeros(0)
    if len(events) == 0:
        return (beats, np.zeros(len(beats), bool)) if return_snapped else beats
    period = np.gradient(beats)
    position = np.clip(np.searchsorted(events, beats), 1, len(events) - 1)
    left, right = events[position - 1], events[position]
    nearest = np.where(np.abs(left - beats) < np.abs(right - beats), left, right)
    on_event = np.abs(nearest - beats) <= fraction * period
    snapped = np.where(on_event, nearest, beats)
    keep = np.concatenate([[True], np.diff(snapped) > 0.25 * np.median(period)])  # two beats on one slow-down: one
    return (snapped[keep], on_event[keep]) if return_snapped else snapped[keep]



def _energy_ranks(values: np.ndarray) -> np.ndarray:
    """Ranks in [0, 1] (0 = quietest)."""
    if len(values) < 2:
        return np.full(len(values), 0.5)
    return np.argsort(np.argsort(values)) / (len(values) - 1)


class Moves:
    """The move tables of a graph (see the module docstring)."""

    def _cut_points(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per clip: its beats moved to the dancer's slow-downs (:func:`snap_to_motion_beats`), and which moved."""
        return [snap_to_motion_beats(np.asarray(self.bank.beats[k], float), self.bank.clip(k), self.config.snap_fraction, return_snapped=True)
                for k in range(self.bank.n_clips)]

    def _index_moves(self) -> None:
        """Cut every clip at its (snapped) beats into moves; keep their times, style embedding, energy."""
        bank, config = self.bank, self.config
        clip_of, first_beat, length_of, embedding, speed, accents = [], [], [], [], [], []
        self.clip_beats, self.beat_offset = [], []
        offset = 0
        for k in range(bank.n_clips):
            poses = bank.clip(k)
            beats, accented = self.cut_points[k]
            inside = (beats >= 0) & (beats * FPS <= len(poses) - 2 - config.cut_frames)
            beats, accented = beats[inside], accented[inside]
            self.clip_beats.append(beats)
            self.beat_offset.append(offset)
            windows = bank.window_embeddings[k]
            step_speed = np.linalg.norm(np.diff(poses, axis=0), axis=-1).mean(-1)
            cumulative = np.concatenate([[0.0], np.cumsum(step_speed)])
            accent_sum = np.concatenate([[0.0], np.cumsum(accented)])
            for length in config.move_beats:
                i = np.arange(max(0, len(beats) - length))
                a, b = beats[i], beats[i + length]
                lo = (a * FPS).astype(np.int64)
                hi = np.minimum(np.ceil(b * FPS).astype(np.int64) + 1, len(poses))
                ok = hi - lo >= 3
                i, a, b, lo, hi = i[ok], a[ok], b[ok], lo[ok], hi[ok]
                mean_speed = (cumulative[hi - 1] - cumulative[lo]) / (hi - 1 - lo) * FPS
                ok = mean_speed >= config.min_move_speed
                i, a, b, mean_speed = i[ok], a[ok], b[ok], mean_speed[ok]
                centre = 0.5 * (a + b) * FPS
                j = np.clip(np.round((centre - bank.window / 2) / bank.hop), 0, len(windows) - 1).astype(np.int64)
                clip_of.append(np.full(len(i), k))
                first_beat.append(offset + i)
                length_of.append(np.full(len(i), length))
                embedding.append(windows[j])
                speed.append(mean_speed)
                accents.append((accent_sum[i + length + 1] - accent_sum[i]) / (length + 1))
            offset += len(beats)
        clip_of, first_beat, length_of = np.concatenate(clip_of), np.concatenate(first_beat), np.concatenate(length_of)
        if not len(clip_of):
            raise ModelError("the motion bank has no move: every clip is too still or has fewer than 2 beats")
        embedding, speed, accents = np.concatenate(embedding), np.concatenate(speed), np.concatenate(accents)
        self.n_beats = offset
        self.beat_clip = np.concatenate([np.full(len(b), k) for k, b in enumerate(self.clip_beats)]).astype(np.int64)
        self.beat_time = np.concatenate(self.clip_beats)
        self.move_clip = np.asarray(clip_of, np.int64)
        self.move_first = np.asarray(first_beat, np.int64)  # global beat number of the entry
        self.move_length = np.asarray(length_of, np.int64)
        self.move_exit = self.move_first + self.move_length  # global beat number of the exit
        self.move_start = self.beat_time[self.move_first]
        self.move_end = self.beat_time[self.move_exit]
        self.move_embedding = np.asarray(embedding, np.float32)
        self.move_style = bank.style_of[self.move_clip]
        self.style_centroids = bank.style_centroids()
        self.move_accent = np.asarray(accents)
        self.move_energy = np.zeros(len(speed))
        speed = np.asarray(speed)
        for s in np.unique(self.move_style):
            members = self.move_style == s
            self.move_energy[members] = _energy_ranks(speed[members])
        # moves by their entry beat (CSR): who can start where a transition lands
        order = np.argsort(self.move_first, kind="stable")
        self._moves_by_entry = order
        self._entry_bounds = np.searchsorted(self.move_first[order], np.arange(self.n_beats + 1))
        first = self._poses_of_moves(self.move_start)
        self.first_pose = np.concatenate([first, self._mirror(first)]).reshape(-1, NUM_JOINTS * 2)

    def _find_transitions(self) -> dict:
        c = self.config
        entry, cost, offset = plan.find_transitions([self.bank.clip(k) for k in range(self.bank.n_clips)], self.clip_beats,
                                                    c.velocity_weight, c.transitions_per_beat, c.transition_threshold, c.cut_frames,
                                                    groups=self.bank.style_of)
        return {"entry": entry, "cost": cost.astype(np.float16).astype(np.float32), "offset": offset}  # as stored

    @staticmethod
    def _mirror(poses: np.ndarray) -> np.ndarray:
        """(N, 21, 2) poses or velocities -> their mirror image (x negated, left and right swapped)."""
        return mirror(poses, axis=0.0)

    def _poses_of_moves(self, seconds: np.ndarray) -> np.ndarray:
        out = np.empty((self.n_moves, NUM_JOINTS, 2), np.float32)
        for clip in np.unique(self.move_clip):
            members = self.move_clip == clip
            out[members] = self._poses_at(int(clip), seconds[members])
        return out

    def material(self, moves: np.ndarray, threshold: float = 0.15) -> np.ndarray:
        """One label per move of ``moves``: moves whose poses at their start, a third, two thirds and end
        differ by less than ``threshold`` (RMS, torso lengths, hips at x 0) are the same material, wherever
        in the bank they come from (a choreography that repeats its chorus holds the same move at several
        beats; a move of 1, 2 or 4 beats from one beat starts alike). Leader clustering in the given order."""
        moves = np.asarray(moves, np.int64)
        descriptor = np.empty((len(moves), 4, NUM_JOINTS, 2), np.float32)
        clips = self.move_clip[moves]
        for clip in np.unique(clips):
            members = np.flatnonzero(clips == clip)
            a, b = self.move_start[moves[members]], self.move_end[moves[members]]
            times = a[:, None] + (b - a)[:, None] * np.array([0.0, 1 / 3, 2 / 3, 1.0])
            descriptor[members] = self._poses_at(int(clip), times.ravel()).reshape(len(members), 4, NUM_JOINTS, 2)
        descriptor[..., 0] -= descriptor[..., JOINT_INDEX["MidHip"], None, 0]  # MidHip's x: where the dancer stands does not matter
        flat = descriptor.reshape(len(moves), -1).astype(np.float64)
        squared = (flat**2).sum(1)
        distance = np.sqrt(np.maximum(squared[:, None] + squared[None, :] - 2 * flat @ flat.T, 0.0) / flat.shape[1])
        label = np.full(len(moves), -1, np.int64)
        for i in range(len(moves)):
            if label[i] < 0:
                label[(label < 0) & (distance[i] < threshold)] = i
        return label

    def _poses_at(self, clip: int, seconds: np.ndarray) -> np.ndarray:
        """Linearly interpolated poses (N, 21, 2) of a bank clip at times (s)."""
        return body.frames_at(self.bank.clip(clip), seconds, np.float32)

    def warp(self, knots: np.ndarray, song_beats: np.ndarray, song_times: np.ndarray) -> np.ndarray:
        """Song times (s) inside one step -> source times of a move whose beats are ``knots``: a monotone cubic
        (piecewise linear for two knots) through the beats, each of the move's beats on a song beat. A move of L beats on a step of S song
        beats pairs every (L / n)-th move beat with every (S / n)-th song beat, n = min(L, S)."""
        length, steps = len(knots) - 1, len(song_beats) - 1
        n = max(1, min(length, steps))
        if length % n or steps % n:
            knots, song_beats = knots[[0, -1]], song_beats[[0, -1]]
        else:
            knots, song_beats = knots[:: length // n], song_beats[:: steps // n]
        if len(knots) > 2 and np.all(np.diff(knots) > 0) and np.all(np.diff(song_beats) > 0):
            from scipy.interpolate import PchipInterpolator  # monotone and smooth: no speed jump at the inner beats

            return PchipInterpolator(song_beats, knots, extrapolate=True)(song_times)
        return np.interp(song_times, song_beats, knots)

    @property
    def n_moves(self) -> int:
        return len(self.move_clip)

    def _edges(self, moves: np.ndarray):
        """Transitions among candidate moves, as edges between states (2 per move: plain, mirrored): (src, dst,
        cost, offset, playing_on), sorted by dst."""
        t = self.transitions
        slot = np.full(self.n_moves, -1, np.int64)
        slot[moves] = np.arange(len(moves))
        exits = self.move_exit[moves]  # (N,)
        codes, costs, offsets = t["entry"][exits], t["cost"][exits], t["offset"][exits]  # (N, K)
        src_move = np.repeat(np.arange(len(moves)), codes.shape[1])
        codes, costs, offsets = codes.reshape(-1), costs.reshape(-1), offsets.reshape(-1)
        valid = codes >= 0
        src_move, codes, costs, offsets = src_move[valid], codes[valid], costs[valid], offsets[valid]
        beat, flip = codes // 2, codes % 2
        lo, hi = self._entry_bounds[beat], self._entry_bounds[beat + 1]
        counts = hi - lo
        rep = np.repeat(np.arange(len(beat)), counts)
        within = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        dst_move = slot[self._moves_by_entry[lo[rep] + within]]
        keep = dst_move >= 0
        rep, dst_move = rep[keep], dst_move[keep]
        s_move, f, c, o = src_move[rep], flip[rep], costs[rep], offsets[rep]
        on = (beat[rep] == exits[s_move]) & (f == 0)
        n = len(moves)
        # plain source: (m, 0) -> (m', f); mirrored source: (m, 1) -> (m', 1 - f)
        src = np.concatenate([s_move, s_move + n])
        dst = np.concatenate([dst_move + n * f, dst_move + n * (1 - f)])
        cost, offset, on = np.concatenate([c, c]), np.concatenate([o, o]), np.concatenate([on, on])
        order = np.argsort(dst, kind="stable")
        return src[order], dst[order], cost[order], offset[order], on[order]
