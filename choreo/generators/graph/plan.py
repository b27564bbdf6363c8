"""Where the dancer can go next, and the whole song's choice of moves.

**Transitions** (:func:`find_transitions`, when the graph is built; after Kovar, Gleicher & Pighin,
"Motion Graphs", SIGGRAPH 2002). Every beat of the bank is a possible cut point. The pose and velocity
there (x centred on the hips) are compared with those at every other beat, plain and mirrored; the
exit may move up to ``cut_frames`` frames from its beat to where the two match best. Each beat keeps
its ``k`` best entries below the compatibility threshold, so a move only ever hands over to a move that
starts in a pose and with a velocity the dancer is already close to.

**The plan** (:func:`sample_path`). A dance is a path through that graph, one move every two song beats.
Its probability is the product of a per-step score (the style, the music's energy, the tempo) and a
per-join score (how well the two moves match): a chain whose every path is a whole-song dance. The path
is drawn by forward filtering, backward sampling (an exact sample of that chain, with the dance's seed),
so every step is chosen knowing the whole song, not beat by beat. Repeated sections of the song
(:func:`repeated_sections`) are danced to the same moves (or their mirror image): a second pass holds
the earlier section's moves at the later one.
"""

from __future__ import annotations

import numpy as np

from ...constants import FPS
from ...skeleton import mirror
from ...skeleton.layout import JOINT_INDEX
from .body import frames_at

_HIP = JOINT_INDEX["MidHip"]


def descriptors(poses: np.ndarray, times: np.ndarray, velocity_weight: float) -> np.ndarray:
    """(N, 84) pose (x centred on the hips) and velocity (torso/s times ``velocity_weight`` / 10) at times (s)
    of one clip's poses (T, 21, 2)."""
    pose = frames_at(poses, times)
    velocity = (frames_at(poses, times + 1 / FPS) - frames_at(poses, times - 1 / FPS)) * (FPS / 2)
    pose = pose.copy()
    pose[..., 0] -= pose[:, _HIP : _HIP + 1, 0]
    return np.concatenate([pose.reshape(len(times), -1), velocity_weight / 10 * velocity.reshape(len(times), -1)], 1).astype(np.float32)


def mirrored_descriptors(d: np.ndarray) -> np.ndarray:
    """The descriptors of the mirrored poses (x negated, left and right swapped)."""
    n = len(d)
    pose, velocity = d[:, :42].reshape(n, 21, 2), d[:, 42:].reshape(n, 21, 2)
    return np.concatenate([mirror(pose, 0.0).reshape(n, -1), mirror(velocity, 0.0).reshape(n, -1)], 1)


def find_transitions(clips: list[np.ndarray], beats: list[np.ndarray], velocity_weight: float, k: int, threshold: float,
                     cut_frames: int, groups: np.ndarray | None = None, floor: int = 3,
                     chunk: int = 192) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every beat's best entries: (entry (E, k) int32 = 2 * beat + mirrored, -1 for none; cost (E, k) float32,
    the RMS pose/velocity difference; offset (E, k) int8, frames the exit moves from its beat).

    Beats are numbered clip after clip. An entry in the same clip within one beat of the exit (other than
    the exit itself: simply playing on) is left out, so the graph does not stutter. ``groups`` (a style
    per clip): two thirds of the ``k`` entries are the best of the exit's own style, the rest the best of
    the others, so every style keeps a graph of its own and styles still meet; and each beat keeps its
    ``floor`` nearest entries of its own style even above the threshold, so that a style of a few seconds
    (idol: 17 s) is never a dead end that only other styles' moves lead out of."""
    offsets = np.arange(-cut_frames, cut_frames + 1)
    clip_of = np.concatenate([np.full(len(b), i) for i, b in enumerate(beats)])
    index_in_clip = np.concatenate([np.arange(len(b)) for b in beats])
    entries = np.concatenate([descriptors(c, np.asarray(b, float), velocity_weight) for c, b in zip(clips, beats)])
    entries = np.concatenate([entries, mirrored_descriptors(entries)])  # (2E, F): plain, then mirrored
    n_beats = len(clip_of)
    exits = np.concatenate([
        descriptors(c, (np.asarray(b, float)[:, None] + offsets[None] / FPS).reshape(-1), velocity_weight)
        for c, b in zip(clips, beats)
    ]).reshape(n_beats, len(offsets), -1)
    dim = entries.shape[1]
    entry_sq = (entries.astype(np.float64) ** 2).sum(1)
    out_entry = np.full((n_beats, k), -1, np.int32)
    out_cost = np.full((n_beats, k), np.inf, np.float32)
    out_offset = np.zeros((n_beats, k), np.int8)
    entry_clip = np.concatenate([clip_of, clip_of])
    entry_index = np.concatenate([index_in_clip, index_in_clip])
    entry_plain = np.concatenate([np.ones(n_beats, bool), np.zeros(n_beats, bool)])
    for lo in range(0, n_beats, chunk):
        hi = min(n_beats, lo + chunk)
        x = exits[lo:hi].reshape(-1, dim).astype(np.float64)
        d2 = (x**2).sum(1)[:, None] + entry_sq[None] - 2 * x @ entries.T.astype(np.float64)
        d2 = np.maximum(d2, 0).reshape(hi - lo, len(offsets), -1)
        best = d2.argmin(1)  # (n, 2E)
        cost = np.sqrt(np.take_along_axis(d2, best[:, None], 1)[:, 0] / dim).astype(np.float32)
        rows = np.arange(lo, hi)
        near = (entry_clip[None] == clip_of[rows][:, None]) & (np.abs(entry_index[None] - index_in_clip[rows][:, None]) <= 1)
        cost[near] = np.inf
        cost[np.arange(hi - lo), rows] = 0.0  # playing on: the exit beat itself, plain
        best[np.arange(hi - lo), rows] = cut_frames
        if groups is None:
            cost[cost > threshold] = np.inf
            top = _smallest(cost, k)
        else:
            group = np.asarray(groups)[np.concatenate([clip_of, clip_of])]
            same = group[None] == np.asarray(groups)[clip_of[rows]][:, None]
            k_same = max(1, (2 * k) // 3)
            own = np.where(same, cost, np.inf)
            nearest = np.sort(own, axis=1)[:, min(floor, own.shape[1]) - 1 : min(floor, own.shape[1])]  # the floor-th nearest of the style
            keep = (cost <= threshold) | (same & (cost <= nearest))  # a small style never runs out of its own moves
            cost[~keep] = np.inf
            top = np.concatenate([_smallest(np.where(same, cost, np.inf), k_same), _smallest(np.where(same, np.inf, cost), k - k_same)], 1)
        top_cost = np.take_along_axis(cost, top, 1)
        order = np.argsort(top_cost, 1)
        top, top_cost = np.take_along_axis(top, order, 1), np.take_along_axis(top_cost, order, 1)
        width = top.shape[1]
        beat = np.where(top < n_beats, top, top - n_beats)
        valid = np.isfinite(top_cost)
        out_entry[lo:hi, :width] = np.where(valid, 2 * beat + (~entry_plain[top]).astype(np.int32), -1)
        out_cost[lo:hi, :width] = np.where(valid, top_cost, np.inf)
        out_offset[lo:hi, :width] = np.where(valid, offsets[np.take_along_axis(best, top, 1)], 0)
    return out_entry, out_cost, out_offset


def _smallest(cost: np.ndarray, k: int) -> np.ndarray:
    """Column indices of the ``k`` smallest values of each row (any order)."""
    if cost.shape[1] <= k:
        return np.tile(np.arange(cost.shape[1]), (len(cost), 1))
    return np.argpartition(cost, k - 1, axis=1)[:, :k]


def _logsumexp_by(values: np.ndarray, groups_start: np.ndarray) -> np.ndarray:
    """Log-sum-exp of consecutive groups of ``values`` starting at ``groups_start`` (non-empty groups)."""
    return np.logaddexp.reduceat(values, groups_start) if len(values) else np.zeros(0)


def sample_path(unary: np.ndarray, src: np.ndarray, dst: np.ndarray, weight: np.ndarray, rng: np.random.Generator,
                fixed: dict[int, np.ndarray] | None = None, variety: "Variety | None" = None) -> tuple[np.ndarray, np.ndarray]:
    """A path of states through T steps: (states (T,), hard (T,) bool) drawn from the chain whose log score is
    ``sum_t unary[t, s_t] + sum_t weight[edge s_{t-1} -> s_t]`` (edges ``src -> dst``, sorted by dst).

    Forward filtering, backward sampling. Where no edge leads on (every path died), the step restarts from
    its unary scores and is marked ``hard`` (a join without a transition). ``fixed``: step -> the states
    allowed there (every other state gets -inf). ``variety``: while sampling backwards, a state whose move
    the steps already drawn after it dance often (:class:`Variety`) is less likely: short loops of two or
    three moves (a clip's few beats played on and joined back to their start) are broken up."""
    steps, n = unary.shape
    fixed = fixed or {}
    alpha = np.empty((steps, n))
    hard = np.zeros(steps, bool)
    order_ok = len(dst) == 0 or np.all(np.diff(dst) >= 0)
    if not order_ok:
        raise ValueError("edges must be sorted by dst")
    targets, starts = np.unique(dst, return_index=True)
    for t in range(steps):
        u = unary[t].copy()
        if t in fixed:
            mask = np.full(n, -np.inf)
            mask[fixed[t]] = 0.0
            u = u + mask
        if t == 0:
            alpha[t] = u
        else:
            incoming = np.full(n, -np.inf)
            if len(src):
                incoming[targets] = _logsumexp_by(alpha[t - 1][src] + weight, starts)
            a = u + incoming
            if not np.isfinite(a).any():
                hard[t] = True
                a = u
            alpha[t] = a
        finite = np.isfinite(alpha[t])
        if finite.any():
            alpha[t] -= alpha[t][finite].max()
    states = np.zeros(steps, np.int64)
    states[-1] = _draw(alpha[-1], rng)
    for t in range(steps - 1, 0, -1):
        if hard[t]:
            states[t - 1] = _draw(alpha[t - 1], rng)
            continue
        s = states[t]
        lo = np.searchsorted(dst, s, "left")
        hi = np.searchsorted(dst, s, "right")
        logits = alpha[t - 1][src[lo:hi]] + weight[lo:hi]
        if variety is not None and hi > lo:
            logits = logits - variety.penalty(src[lo:hi], states[t : t + variety.window])
        states[t - 1] = src[lo:hi][_draw(logits, rng)] if hi > lo and np.isfinite(logits).any() else _draw(alpha[t - 1], rng)
    return states, hard


class Variety:
    """How a plan keeps from looping: a state whose material (``move_of[state]``: a move's first beat in the
    bank, plain and mirrored alike) already appears ``allowed`` times among ``window`` neighbouring steps
    scores ``penalty`` less for every further time. A dancer repeats a move, or a pair of moves, once or
    twice; not for a whole song."""

    def __init__(self, move_of: np.ndarray, window: int = 8, allowed: int = 2, penalty: float = 3.0):
        self.move_of, self.window, self.allowed, self.penalty_per = np.asarray(move_of), int(window), int(allowed), float(penalty)

    def penalty(self, states: np.ndarray, neighbours: np.ndarray) -> np.ndarray:
        """The score taken from each of ``states`` next to the steps ``neighbours`` (their states)."""
        return self.penalty_by_moves(states, self.move_of[np.asarray(neighbours, np.int64)])

    def penalty_by_moves(self, states: np.ndarray, danced: np.ndarray) -> np.ndarray:
        """The same, next to steps that danced the material ``danced`` (a live dance's last steps)."""
        if not len(danced):
            return np.zeros(len(states))
        moves, counts = np.unique(np.asarray(danced), return_counts=True)
        over = np.zeros(len(states))
        position = np.searchsorted(moves, self.move_of[states])
        found = (position < len(moves)) & (moves[np.minimum(position, len(moves) - 1)] == self.move_of[states])
        over[found] = np.maximum(counts[position[found]] + 1 - self.allowed, 0)
        return self.penalty_per * over


def _draw(logits: np.ndarray, rng: np.random.Generator) -> int:
    finite = np.isfinite(logits)
    if not finite.any():
        return int(rng.integers(len(logits)))
    p = np.where(finite, np.exp(logits - logits[finite].max()), 0.0)
    return int(rng.choice(len(p), p=p / p.sum()))


def repeated_sections(step_features: np.ndarray, min_steps: int = 4, threshold: float = 0.9, min_lag: int = 8,
                      window: int = 24, per_window: int = 2) -> dict[int, int]:
    """Later step -> the earlier step it repeats, for runs of at least ``min_steps`` steps whose music
    (per-step feature vectors (S, F)) matches an earlier run at least ``min_lag`` steps before with a
    cosine similarity above ``threshold`` all along (after removing the song's mean). A choreographer's
    chorus: the same section of music, the same moves, however often it comes back. The longest runs are
    taken first; a copy names the step first danced (a copy of a copy, the original), and a step first
    danced is never a copy. No step's moves are danced more than ``per_window`` times within ``window``
    steps: music built of one loop (every bar alike) is danced as a phrase and its repeat, then anew,
    never as one phrase looped for the whole song. Steps whose music does not differ from the song's mean
    (a steady click) match nothing."""
    s = len(step_features)
    if s < min_lag + min_steps:
        return {}
    x = np.asarray(step_features, np.float64)
    x = x - x.mean(0)
    norm = np.linalg.norm(x, axis=1)
    informative = norm > 1e-3 * max(float(np.median(np.linalg.norm(step_features, axis=1))), 1e-9)
    x = x / np.maximum(norm, 1e-12)[:, None]
    similar = ((x @ x.T) > threshold) & informative[:, None] & informative[None, :]
    runs = []
    for lag in range(min_lag, s):
        diagonal = np.diagonal(similar, offset=-lag)  # similar[i + lag, i]
        edges = np.flatnonzero(np.diff(np.concatenate([[0], diagonal.astype(np.int8), [0]])))
        runs += [(b - a, lag, a) for a, b in zip(edges[::2], edges[1::2]) if b - a >= min_steps]
    copy: dict[int, int] = {}
    danced: dict[int, list[int]] = {}  # original step -> the steps that dance its moves (itself included)
    for length, lag, a in sorted(runs, key=lambda r: (-r[0], r[1], r[2])):
        steps = range(a, a + length)
        if any(i + lag in copy or i + lag in danced for i in steps):
            continue
        allowed = []
        for i in steps:
            root = copy.get(i, i)
            near = sum(abs(k - (i + lag)) <= window for k in danced.get(root, [root]))
            allowed.append(near < per_window and i + lag not in copy)
            if allowed[-1]:  # taken at once: a run longer than its lag overlaps itself
                copy[i + lag] = root
                danced.setdefault(root, [root]).append(i + lag)
        # only whole runs of at least min_steps stay copies: a lone step copied is no repeated section
        edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(allowed, np.int8), [0]])))
        for b0, b1 in zip(edges[::2], edges[1::2]):
            if b1 - b0 < min_steps:
                for i in range(a + b0, a + b1):
                    root = copy.pop(i + lag)
                    danced[root].remove(i + lag)
    return copy
