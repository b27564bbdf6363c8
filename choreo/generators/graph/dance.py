"""The song's steps and the dance made on them: the beat grid of the whole song, each step's loudness,
energy and timbre, and the planned moves turned into one dancer: time-warped pieces joined by
inertialisation (:func:`.body.inertialize`), made smaller or held in quiet passages, carried across the
floor by their own travel inside a stage, their planted feet pinned (:func:`.body.lock_feet`).

:class:`Dance` is a part of :class:`choreo.generators.graph.GraphGenerator`."""

from __future__ import annotations

import numpy as np

from ...audio import MFCC, ONSET, RMS
from ...conditioning import regular_beats
from ...constants import FPS, NUM_JOINTS
from . import body
from .moves import _energy_ranks


def song_beat_grid(beat_times: np.ndarray, n_frames: int, default_bpm: float) -> np.ndarray:
    """Beats (s) covering the whole song: the music's beats with skipped ones filled, extended before the
    first and after the last at the median period; a fixed tempo where the music has fewer than 2."""
    seconds = n_frames / FPS
    beats, period = regular_beats(np.asarray(beat_times if beat_times is not None else [], float))
    if len(beats) < 2 or period <= 0:
        period = 60.0 / default_bpm
        return np.arange(0.0, seconds + 2 * period, period)
    before = beats[0] - period * np.arange(int(np.ceil(beats[0] / period)) + 1, 0, -1)
    after = beats[-1] + period * np.arange(1, int(np.ceil((seconds - beats[-1]) / period)) + 2)
    return np.concatenate([before, beats, after])


def _smooth(x: np.ndarray, frames: int) -> np.ndarray:
    """A centred moving average over ``frames`` (odd-ised), edges held."""
    k = max(1, frames | 1)
    padded = np.concatenate([np.full(k // 2, x[0]), x, np.full(k // 2, x[-1])])
    return np.convolve(padded, np.ones(k) / k, mode="valid")


class Dance:
    """Steps of the song and the dance on them (see the module docstring)."""

    def _music(self, music, spans):
        """Per step: energy rank, loudness under the song's loud steps (dB), and the timbre for repeats, each
        rounded so that the last bits of the features (one BLAS thread or two) never change a dance."""
        features = np.round(np.asarray(music.features, np.float64), 4)
        rms = np.maximum(features[:, RMS], 1e-6)
        onset = features[:, ONSET]
        loudness = rms + onset / (np.abs(onset).max() + 1e-6) * rms.mean()
        level = np.array([20 * np.log10(np.mean(rms[a:b]) + 1e-6) if b > a else -120.0 for a, b in spans])
        energy = _energy_ranks(np.array([loudness[a:b].mean() if b > a else 0.0 for a, b in spans]))
        loud = np.percentile(level, 90) if len(level) else 0.0
        timbre = np.array([np.concatenate([features[a:b, MFCC].mean(0), [level[i] / 10.0]]) if b > a else np.zeros(21)
                           for i, (a, b) in enumerate(spans)])
        return energy, np.round(level - loud, 2), np.round(timbre, 2)

    def _dance(self, spans, step_knots, moves, path, hard, edges, init_pose, level, has_audio, total):
        """The planned states ``path`` (one per step; ``moves`` the candidate moves, a state = move or its
        mirror) as poses (T, 21, 2) with travel, plus the plan's provenance and the detail of the dance."""
        config = self.config
        src, dst, cost, offset, on = edges
        n = len(moves)
        out = np.empty((total, NUM_JOINTS, 2), np.float32)
        move_of, flip_of = moves[path % n], path >= n
        exit_offset = np.zeros(len(path), np.int64)
        join_cost = np.full(len(path), np.nan)  # the transition's cost at each step's start
        kinds = []
        for t in range(1, len(path)):
            lo_, hi_ = np.searchsorted(dst, path[t], "left"), np.searchsorted(dst, path[t], "right")
            match = np.flatnonzero(src[lo_:hi_] == path[t - 1])
            if hard[t] or not len(match):
                kinds.append("cut")
                continue
            e = lo_ + match[0]
            exit_offset[t - 1] = offset[e]
            join_cost[t] = cost[e]
            kinds.append("on" if on[e] else "join")
        rel = np.empty((total, NUM_JOINTS, 2), np.float32)
        travel_step = np.zeros((total, 2), np.float32)
        contacts = np.zeros((total, 2), bool)
        body_style = self.body_style(self.move_style[move_of])
        lengths = self.bank.skeleton[body_style]
        used: dict[str, float] = {}
        previous = None
        if init_pose is not None:
            p0 = np.asarray(init_pose, np.float32).reshape(NUM_JOINTS, 2)
            previous = np.stack([p0, p0])
        for t, ((a, b), knots_song) in enumerate(zip(spans, step_knots)):
            m, flip = int(move_of[t]), bool(flip_of[t])
            piece, moved, feet, source, clip = self._piece(m, flip, int(exit_offset[t]), knots_song, a, b, body_style)
            if previous is not None:
                halflife = config.halflife if t > 0 else 0.25
                if t == 0 or kinds[t - 1] != "on":
                    piece = body.inertialize(previous, piece, lengths, halflife)
            rel[a:b] = piece
            travel_step[a:b] = moved
            contacts[a:b] = feet
            if b - a >= 2:
                previous = rel[b - 2 : b]
            elif b - a == 1:
                previous = rel[max(0, b - 2) : b] if b >= 2 else np.stack([rel[b - 1], rel[b - 1]])
            source_id = self.bank.sources[clip]["clip"]
            used[source_id] = used.get(source_id, 0.0) + float(abs(source[-1] - source[0]) + 1 / FPS)
        if spans:
            rel[: spans[0][0]] = rel[spans[0][0]]
            rel[spans[-1][1] :] = rel[spans[-1][1] - 1]
        amplitude, hold = self._amplitude(level, spans, total) if has_audio else (np.ones(total), np.zeros(total))
        rel = self._scaled(rel, amplitude, hold, lengths)
        world = rel + self._travel(travel_step, amplitude * (1 - hold))[:, None, :]  # a held dancer stays where it stands
        world = body.lock_feet(world, contacts & (amplitude[:, None] > 0.2) & (hold[:, None] < 0.5), lengths=lengths)
        out[:] = world
        joins = [int(spans[t][0]) for t in range(1, len(spans)) if kinds[t - 1] != "on"]
        terms = {s["clip"]: s.get("terms", "") for s in self.bank.sources}
        plan = {
            "joins": joins,
            "cuts": int(sum(k == "cut" for k in kinds)),
            "sources": [{"clip": c, "seconds": round(v, 1), "terms": terms.get(c, "")} for c, v in sorted(used.items(), key=lambda x: -x[1])],
        }
        detail = {"moves": move_of, "mirrored": flip_of, "starts": np.array([a for a, _ in spans]), "kinds": kinds,
                  "contacts": contacts, "amplitude": amplitude, "hold": hold, "body_style": body_style, "join_cost": join_cost}
        return out, plan, detail

    def _piece(self, move: int, flip: bool, exit_offset: int, knots_song: np.ndarray, a: int, b: int, body_style: int):
        """One step's move, time-warped so that its beats land on ``knots_song`` (s), for frames [a, b) of the
        dance: (poses (L, 21, 2) danced by ``body_style``'s body, travel per frame (L, 2), foot contacts (L, 2),
        source times (s), clip). ``exit_offset``: frames the move's exit moves to meet the next move's entry."""
        clip = int(self.move_clip[move])
        first = int(self.move_first[move]) - self.beat_offset[clip]
        knots = self.clip_beats[clip][first : first + int(self.move_length[move]) + 1].copy()
        knots[-1] += exit_offset / FPS
        times = np.arange(a, b) / FPS
        source = self.warp(knots, knots_song, times)
        source_prev = self.warp(knots, knots_song, np.maximum(times - 1 / FPS, knots_song[0]))
        piece = self._poses_at(clip, source)
        if self.bank.style_of[clip] != body_style:  # another style's move, danced by this dance's body
            piece = body.retarget(piece, self.bank.skeleton[body_style], reference=self.bank.skeleton[self.bank.style_of[clip]])
        travel = self.bank.travel[clip]
        moved = body.frames_at(travel, source, np.float32) - body.frames_at(travel, source_prev, np.float32)
        feet = self.bank.contacts[clip][np.clip(np.round(source * FPS).astype(int), 0, len(self.bank.contacts[clip]) - 1)]
        if flip:
            piece, moved, feet = self._mirror(piece), moved * np.array([-1.0, 1.0], np.float32), feet[:, ::-1]
        return piece, moved, feet, source, clip

    def _amplitude(self, level: np.ndarray, spans, total: int) -> tuple[np.ndarray, np.ndarray]:
        """Per frame: the amplitude (1 for the song's loud steps, down to ``quiet_scale`` ``quiet_db`` under
        them) and the hold weight (1 in a break: a step ``hold_db`` under them), both eased over half a second."""
        c = self.config
        per_step = c.quiet_scale + (1 - c.quiet_scale) * np.clip(1 + level / c.quiet_db, 0, 1)
        a, h = np.ones(total), np.zeros(total)
        for (lo, hi), v, held in zip(spans, per_step, level < -c.hold_db):
            a[lo:hi] = v
            h[lo:hi] = float(held)
        return np.clip(_smooth(a, FPS // 2), c.quiet_scale * 0.5, 1.0), np.clip(_smooth(h, FPS // 2), 0.0, 1.0)

    def _scaled(self, rel: np.ndarray, amplitude: np.ndarray, hold: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """The dance with its motion around its 1-s average pose scaled by ``amplitude`` (T,), and held where
        ``hold`` (T,) is 1: on the pose where the hold begins, with ``hold_motion`` of the motion left around it
        (a held dancer still breathes and sways; a picture that stops dead reads as a frozen video), in bone
        angles: bones keep their length."""
        if np.all(amplitude >= 0.999) and not hold.any():
            return rel
        root, angles, ratios = body.to_angles(rel, lengths)
        a = amplitude[:, None]
        parts = []
        for x in (root, angles, ratios):
            mean = np.stack([_smooth(x[:, j], FPS) for j in range(x.shape[1])], 1)
            y = mean + a * (x - mean)
            if hold.any():  # each hold freezes on its first pose
                start = np.flatnonzero(np.diff(np.concatenate([[0], (hold > 0).astype(np.int8)])) == 1)
                anchor = np.zeros(len(y), np.int64)
                anchor[start] = start
                anchor = np.maximum.accumulate(anchor)
                y = y + (1 - self.config.hold_motion) * hold[:, None] * (y[anchor] - y)
            parts.append(y)
        return body.pose_from_angles(parts[0], parts[1], parts[2], lengths)

    def _travel(self, steps: np.ndarray, amplitude: np.ndarray, start: float = 0.0, first: int = 0) -> np.ndarray:
        """The dancer's path across the floor (T, 2): the moves' own travel, scaled with the amplitude, kept
        within ``stage`` torso lengths of the centre (a soft wall: the overshoot is walked back). ``start``:
        the position before frame ``first`` (the frames before it are left at 0; a live dance's window)."""
        x = np.zeros(len(steps))
        dx = _smooth(steps[:, 0].astype(np.float64), int(0.4 * FPS)) * amplitude  # no jolt where two moves' travel meet
        position = float(start)
        for t in range(first, len(steps)):
            position += float(dx[t])
            over = abs(position) - self.config.stage
            if over > 0:  # walked back over ~0.3 s (the planted feet hold: the legs take it)
                position -= np.sign(position) * min(over, 0.1 * over + 0.01)
            x[t] = position
        return np.stack([x, np.zeros(len(x))], 1).astype(np.float32)
