"""The motion-graph family: real coach moves, chosen by the style embedding, re-timed to the song's beats.

After ChoreoMaster (Chen et al., SIGGRAPH 2021), with the paper's style knowledge as the selector:

1. **Moves.** Every clip of the bank (``bank.ClipBank``: train-split motion, its beat grid, the style
   encoder's embedding of each window) is cut at its beats into moves of 1, 2 and 4 beats, and each
   move also exists mirrored. Moves whose body barely moves are dropped, so no dance stands still.
2. **Choice.** The song's beat grid is walked two beats at a time. For each step, every move gets a
   score: how near the style embedding of its window is to the requested style embedding (scaled by
   ``style_strength``: 0 ignores the style, > 1 is more of it), how well its first pose continues the
   last pose danced, how well its energy matches the music's loudness at that point, a penalty for
   simply playing on the source clip, and one for a tempo far from the song's. The move is sampled
   from the softmax of the scores with the dance's seed: the same seed gives the same dance, and a
   new seed or a new Gaussian sample of the style gives a new one.
3. **Timing.** The move is time-warped, piecewise linearly, so that each of its beats lands on a beat
   of the song, and joined to the previous move with an offset blend (no jump). Clips without music
   have a beat grid from their own movement (``bank.motion_beat_grid``), so they dance to the song
   like the others.

Nothing is learnt beyond the style encoder: the model is the bank, stored in float16.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..audio import ONSET, RMS
from ..conditioning import regular_beats
from ..constants import FPS, NUM_JOINTS
from ..errors import ModelError
from ..skeleton import mirror
from ..style_encoder import StyleEncoder
from .bank import BankFamily, ClipBank
from .base import UsesStyleEncoder, check_length, check_strength, checked_embedding, register_family
from .baseline import blend_join


@dataclass(frozen=True)
class GraphConfig:
    """How moves are cut and chosen (see the module docstring)."""

    move_beats: tuple[int, ...] = (1, 2, 4)  # lengths of the moves cut from each clip, in its beats
    step_beats: int = 2  # song beats danced per choice
    bank_hop: int = 15  # frames between the bank's style windows
    max_style_seconds: float = 180.0  # train-split seconds kept per style (bounds the shipped size)
    min_move_speed: float = 0.25  # moves slower than this mean joint speed (torso/s) are dropped
    style_weight: float = 6.0  # score per unit of style distance (over its median), times style_strength
    style_group_weight: float = 6.0  # ...plus per unit of the distance of the move's whole style (its centroid)
    own_clips_weight: float = 8.0  # a style fitted from clips the bank lacks: score taken from every other move
    transition_weight: float = 4.0  # score per unit of pose distance at the join (over its median)
    energy_weight: float = 1.5  # score per unit of |music energy rank - move energy rank|
    successor_penalty: float = 1.5  # score taken from the move that simply continues the source clip
    tempo_range: tuple[float, float] = (0.7, 1.45)  # accepted move duration / song step duration
    blend_frames: int = 16  # frames over which a join's offset fades out (shorter: a speed bump after each beat)
    snap_fraction: float = 0.3  # a cut point moves to the dancer's nearest slow-down within this share of a beat
    velocity_weight: float = 0.5  # weight of the velocity mismatch at a join, next to the pose mismatch
    accent_weight: float = 1.0  # score per unit of the share of a move's beats that are its dancer's slow-downs
    default_bpm: float = 110.0  # beat grid for music without beats

    @classmethod
    def tiny(cls) -> "GraphConfig":
        return cls(max_style_seconds=30.0)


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


def snap_to_motion_beats(beats: np.ndarray, poses: np.ndarray, fraction: float, return_snapped: bool = False):
    """Move each beat (s) of a clip to its dancer's nearest motion beat (a slow-down, the moment the eye
    reads as the dancer's beat) within ``fraction`` of the local beat period; others stay. poses (T, 21, 2).

    Cutting moves there and warping those points onto the song's beats puts the dance's accents on the
    music's beats even where the source's own sync is loose (the Dance-with-Melody offsets)."""
    from ..metrics import motion_beats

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


@register_family
class GraphGenerator(UsesStyleEncoder, BankFamily):
    config_class = GraphConfig
    family = "graph"
    uses_harmony = False  # it dances to the beats, loudness and onsets (RMS, ONSET, beat_times)

    def __init__(self, config: GraphConfig, encoder: StyleEncoder, bank: ClipBank):
        self.config, self.style_encoder, self.bank = config, encoder, bank
        self.extra: dict = {}
        self.own_style: int | None = None  # set by with_style: the bank style of the user's own clips
        self._index_moves()

    @classmethod
    def build(cls, data, encoder: StyleEncoder, config: GraphConfig | None = None) -> "GraphGenerator":
        config = config or GraphConfig()
        bank = ClipBank.from_data(data, encoder, hop=config.bank_hop, max_style_frames=int(config.max_style_seconds * FPS))
        return cls(config, encoder, bank)

    # ------------------------------------------------------------------------------------ moves
    def _index_moves(self) -> None:
        """Cut every clip at its beats into moves; keep their times, style embedding, energy, end poses."""
        bank, config = self.bank, self.config
        clip_of, start_s, end_s, embedding, speed, knots, accents = [], [], [], [], [], [], []
        for k in range(bank.n_clips):
            poses = bank.clip(k)
            beats, accented = snap_to_motion_beats(np.asarray(bank.beats[k], float), poses, config.snap_fraction, return_snapped=True)
            inside = (beats >= 0) & (beats * FPS <= len(poses) - 2)
            beats, accented = beats[inside], accented[inside]
            windows = bank.window_embeddings[k]
            step_speed = np.linalg.norm(np.diff(poses, axis=0), axis=-1).mean(-1)  # (T-1,) per frame step
            cumulative = np.concatenate([[0.0], np.cumsum(step_speed)])  # mean speed of a span in O(1)
            for length in config.move_beats:
                for i in range(len(beats) - length):
                    a, b = beats[i], beats[i + length]
                    lo, hi = int(a * FPS), int(np.ceil(b * FPS)) + 1  # frames [lo, hi), hi - lo - 1 steps
                    hi = min(hi, len(poses))
                    if hi - lo < 3:
                        continue
                    mean_speed = float((cumulative[hi - 1] - cumulative[lo]) / (hi - 1 - lo) * FPS)
                    if mean_speed < config.min_move_speed:
                        continue
                    centre = 0.5 * (a + b) * FPS
                    j = int(np.clip(round((centre - bank.window / 2) / bank.hop), 0, len(windows) - 1))
                    clip_of.append(k)
                    start_s.append(a)
                    end_s.append(b)
                    embedding.append(windows[j])
                    speed.append(mean_speed)
                    knots.append(beats[i : i + length + 1])
                    accents.append(float(accented[i : i + length + 1].mean()))
        if not clip_of:
            raise ModelError("the motion bank has no move: every clip is too still or has fewer than 2 beats")
        self.move_clip = np.asarray(clip_of, np.int64)
        self.move_start = np.asarray(start_s, np.float64)
        self.move_end = np.asarray(end_s, np.float64)
        self.move_embedding = np.asarray(embedding, np.float32)
        self.move_style = bank.style_of[self.move_clip]
        self.style_centroids = bank.style_centroids()  # (S, D): computed once, not per dance
        self.move_knots = knots  # each move's own (snapped) beats, s: every one lands on a song beat
        self.move_accent = np.asarray(accents)  # share of those beats that are a slow-down of the dancer
        # energy rank of each move within its style: loud music asks for the style's livelier moves
        self.move_energy = np.zeros(len(speed))
        speed = np.asarray(speed)
        for s in np.unique(self.move_style):
            members = self.move_style == s
            self.move_energy[members] = _energy_ranks(speed[members])
        # first and last pose of every move, plain and mirrored (the mirrored move is move index + M)
        first = self._poses_of_moves(self.move_start)
        first_velocity = self._poses_of_moves(self.move_start + 1.0 / FPS) - first
        self.first_pose = np.concatenate([first, self._mirror(first)]).reshape(-1, NUM_JOINTS * 2)
        self.first_velocity = np.concatenate([first_velocity, self._mirror(first_velocity)]).reshape(-1, NUM_JOINTS * 2)
        # the move that starts where each move ends in the same clip ("just playing the clip on")
        key = {(int(k), round(float(t), 4)): i for i, (k, t) in enumerate(zip(self.move_clip, self.move_start))}
        self.move_successor = np.array([key.get((int(k), round(float(t), 4)), -1) for k, t in zip(self.move_clip, self.move_end)])

    @staticmethod
    def _mirror(poses: np.ndarray) -> np.ndarray:
        """(N, 21, 2) poses or velocities -> their mirror image (x negated, left and right swapped)."""
        return mirror(poses, axis=0.0)

    def _poses_of_moves(self, seconds: np.ndarray) -> np.ndarray:
        """The pose (M, 21, 2) of every move's clip at one time each (s), one lookup per clip."""
        out = np.empty((self.n_moves, NUM_JOINTS, 2), np.float32)
        for clip in np.unique(self.move_clip):
            members = self.move_clip == clip
            out[members] = self._poses_at(int(clip), seconds[members])
        return out

    def _poses_at(self, clip: int, seconds: np.ndarray) -> np.ndarray:
        """Linearly interpolated poses (N, 21, 2) of a bank clip at times (s)."""
        poses = self.bank.clip(clip)
        position = np.clip(np.asarray(seconds) * FPS, 0, len(poses) - 1)
        low = np.floor(position).astype(np.int64)
        high = np.minimum(low + 1, len(poses) - 1)
        weight = (position - low)[:, None, None].astype(np.float32)
        return poses[low] * (1 - weight) + poses[high] * weight

    def warp(self, move: int, song_beats: np.ndarray, song_times: np.ndarray) -> np.ndarray:
        """Song times (s) inside one step -> source times of ``move``: piecewise linear through the beats,
        so that each of the move's beats (its dancer's slow-downs) lands on a song beat. A move of L beats
        on a step of S song beats pairs every (L / n)-th move beat with every (S / n)-th song beat,
        n = min(L, S) (a 4-beat move on 2 song beats: double time; a 1-beat move: half time)."""
        source_beats = self.move_knots[move]
        length, steps = len(source_beats) - 1, len(song_beats) - 1
        n = max(1, min(length, steps))
        if length % n or steps % n:  # no common subdivision: only the ends line up
            source_beats, song_beats = source_beats[[0, -1]], song_beats[[0, -1]]
        else:
            source_beats, song_beats = source_beats[:: length // n], song_beats[:: steps // n]
        return np.interp(song_times, song_beats, source_beats)

    @property
    def n_moves(self) -> int:
        return len(self.move_clip)

    def with_style(self, style) -> "GraphGenerator":
        """This graph, plus the moves of a style it has never seen: a :class:`choreo.styles.Style` fitted
        from the user's own coach clips brings them (the style file names their paths and sha256s).
        Those moves are then preferred (``own_clips_weight``): the user's clips are the style's vocabulary,
        which the style embedding draws on, re-combined and re-timed to the song.
        A style the bank already has, or one whose clips are gone or changed, returns ``self``."""
        from ..io_utils import clip_hash
        from ..motion_io import read_motion
        from ..skeleton import normalize

        if style.name in self.bank.styles:
            return self
        key = (style.name, tuple(c.get("sha256", "") for c in style.clips))
        cache = self.__dict__.setdefault("_extended", {})
        if key in cache:
            return cache[key]
        clips = []
        for clip in style.clips:
            path = clip.get("path")
            if not path or not Path(path).exists() or clip_hash(path) != clip.get("sha256"):
                continue  # a clip that moved or changed since the fit: its moves are not used
            motion = read_motion(path)
            clips.append((clip["name"], normalize(motion.poses)[0], motion.beat_times))
        if not clips:
            return self
        extended = GraphGenerator(self.config, self.style_encoder, self.bank.with_clips(style.name, clips, self.style_encoder))
        extended.extra = dict(self.extra, extended_with=style.name)
        extended.own_style = extended.bank.styles.index(style.name)
        cache[key] = extended
        return extended

    # ------------------------------------------------------------------------------------ interface
    def sample_init_pose(self, rng=None, style_embedding: np.ndarray | None = None) -> np.ndarray:
        """The first pose of a random move (21, 2); of a move of the style, with ``style_embedding``."""
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        if style_embedding is None:
            return self.first_pose[int(rng.integers(self.n_moves))].reshape(NUM_JOINTS, 2).copy()
        score = self.style_scores(checked_embedding(style_embedding, self.style_encoder.embedding_dim), 1.0)
        probability = np.exp(score - score.max())
        return self.first_pose[int(rng.choice(self.n_moves, p=probability / probability.sum()))].reshape(NUM_JOINTS, 2).copy()

    def style_scores(self, style_embedding: np.ndarray, style_strength: float) -> np.ndarray:
        """Score of every move (M,) for the style, times ``style_strength``: minus the distance of the move's
        window embedding to the style embedding, and minus that of the move's whole bank style (its
        centroid; 0 for the nearest), each over its median. The second term lets a style fitted from a
        user's few clips draw on those clips, not on the many moves of other styles that lie near them."""
        config = self.config
        distance = ((self.move_embedding - style_embedding) ** 2).sum(-1)
        centroids = self.style_centroids
        group = ((centroids - style_embedding) ** 2).sum(-1)
        group = (group - group.min()) / max(float(np.median(group)), 1e-9)
        score = config.style_weight * distance / max(float(np.median(distance)), 1e-9) + config.style_group_weight * group[self.move_style]
        if self.own_style is not None:
            score = score + config.own_clips_weight * (self.move_style != self.own_style)
        return -style_strength * score

    def generate(self, music, style_embedding, *, seed=None, init_pose=None, progress=None, style_strength=1.0) -> np.ndarray:
        """A dance for the whole song (see the module docstring): poses (T, 21, 2) model space."""
        total = check_length(music)
        config = self.config
        embedding = checked_embedding(style_embedding, self.style_encoder.embedding_dim)
        strength = check_strength(style_strength)
        rng = np.random.default_rng(seed)
        out = np.empty((total, NUM_JOINTS, 2), np.float32)
        if total == 0:
            return out
        grid = song_beat_grid(music.beat_times, total, config.default_bpm)
        style_score = np.tile(self.style_scores(embedding, strength), 2)  # plain and mirrored moves
        duration = np.tile(self.move_end - self.move_start, 2)
        energy = np.tile(self.move_energy, 2)
        accent = config.accent_weight * np.tile(self.move_accent, 2)
        successor = np.tile(self.move_successor, 2)
        moves = self.n_moves
        features = np.asarray(music.features, np.float32)
        loudness = features[:, RMS] + features[:, ONSET] / (np.abs(features[:, ONSET]).max() + 1e-6)
        step_starts, step_ends = grid[:: config.step_beats], grid[config.step_beats :: config.step_beats]
        step_starts = step_starts[: len(step_ends)]
        inside = (step_ends * FPS > 0) & (step_starts * FPS < total)
        step_knots = [grid[i * config.step_beats : i * config.step_beats + config.step_beats + 1] for i in np.flatnonzero(inside)]
        step_starts, step_ends = step_starts[inside], step_ends[inside]
        spans = [(max(0, int(round(a * FPS))), min(total, int(round(b * FPS)))) for a, b in zip(step_starts, step_ends)]
        music_energy = _energy_ranks(np.array([loudness[a:b].mean() if b > a else 0.0 for a, b in spans]))
        has_audio = bool(np.abs(features).sum() > 0)
        previous_pose = None if init_pose is None else np.asarray(init_pose, np.float32).reshape(NUM_JOINTS, 2)
        previous_move = -1
        previous_velocity = None
        transition_scale = None
        for step, ((a, b), t0, t1) in enumerate(zip(spans, step_starts, step_ends)):
            if b <= a:
                continue
            score = style_score + accent
            ratio = duration / max(t1 - t0, 1e-6)
            low, high = config.tempo_range
            score += np.where((ratio >= low) & (ratio <= high), 0.0, -4.0 - 4.0 * np.abs(np.log(ratio)))
            if has_audio:
                score -= config.energy_weight * np.abs(energy - music_energy[step])
            if previous_pose is not None:
                cost = np.abs(self.first_pose - previous_pose.reshape(1, -1)).mean(-1)
                if previous_velocity is not None:
                    cost += config.velocity_weight * FPS / 10 * np.abs(self.first_velocity - previous_velocity.reshape(1, -1)).mean(-1)
                if transition_scale is None:
                    transition_scale = max(float(np.median(cost)), 1e-6)
                score -= config.transition_weight * cost / transition_scale
            if previous_move >= 0:
                natural = successor[previous_move]
                if natural >= 0:
                    score[natural + (moves if previous_move >= moves else 0)] -= config.successor_penalty
            probability = np.exp(score - score.max())
            choice = int(rng.choice(len(score), p=probability / probability.sum()))
            move, mirrored = choice % moves, choice >= moves
            song_times = np.arange(a, b) / FPS
            source = self.warp(move, step_knots[step], song_times)
            piece = self._poses_at(int(self.move_clip[move]), source)
            if mirrored:
                piece = self._mirror(piece)
            if previous_pose is not None:
                piece = blend_join(previous_pose, piece, config.blend_frames, previous_velocity)
            out[a:b] = piece
            previous_pose = out[b - 1]
            previous_velocity = out[b - 1] - out[b - 2] if b - a >= 2 else None
            previous_move = choice
            if progress is not None and step % 32 == 0:
                progress(b, total)
        if progress is not None:
            progress(total, total)
        return out
