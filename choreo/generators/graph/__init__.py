"""The motion-graph family: one dancer dancing real coach moves, chosen by the style embedding, planned
over the whole song and timed to its beats.

After ChoreoMaster (Chen et al., SIGGRAPH 2021) and motion graphs (Kovar et al., SIGGRAPH 2002), with
the paper's style knowledge as the selector:

1. **The bank** (:mod:`.build`): the train split of every clip, cleaned (glitches repaired, still
   intros, outros and calibration poses left out, near-duplicates kept once), every clip retargeted to
   its style's one body, with the dancer's travel across the floor and its foot contacts.
2. **Moves and transitions** (:mod:`.plan`): the clips are cut at their beats into moves of 1, 2 and
   4 beats, plain and mirrored. When the graph is built, every beat finds the beats it can hand over
   to: similar pose and velocity, with the cut free to move a few frames.
3. **The plan**: a whole-song sample of the chain of moves whose step score is the style (how near the
   move's window embedding is to the requested style embedding, times ``style_strength``), the music's
   energy against the move's, the tempo, and whose join score is the transition's cost. Repeated
   sections of the song get the same moves.
4. **The dance**: each move is time-warped so that its beats land on the song's beats, joined by
   inertialisation in bone-angle space (:mod:`.body`: no straight-line morphs, bone lengths kept),
   made smaller or held in quiet passages, carried across the floor by its own travel (kept inside a
   stage), and its planted feet pinned by two-bone IK.

Nothing is learnt beyond the style encoder: the model is the bank and its transitions, in float16.
"""


from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import torch

from ...audio import MFCC, ONSET, RMS
from ...conditioning import regular_beats
from ...constants import FPS, NUM_JOINTS
from ...errors import ModelError
from ...skeleton import mirror
from ...style_encoder import StyleEncoder
from ..bank import BankFamily, ClipBank
from ..base import UsesStyleEncoder, check_length, check_strength, checked_embedding, register_family
from . import body, plan


@dataclass(frozen=True)
class GraphConfig:
    """How the bank is built and the dance is planned (see the module docstring)."""

    move_beats: tuple[int, ...] = (1, 2, 4)  # lengths of the moves cut from each clip, in its beats
    step_beats: int = 2  # song beats danced per move
    bank_hop: int = 15  # frames between the bank's style windows
    max_style_seconds: float = 0.0  # distinct train-split seconds kept per style (0: all of it, deduplicated)
    duplicate_threshold: float = 0.06  # beats nearer than this (mean joint difference, torso) to kept ones are dropped
    min_move_speed: float = 0.25  # moves slower than this mean joint speed (torso/s) are dropped
    style_weight: float = 6.0  # score per unit of style distance (over its median), times style_strength
    style_group_weight: float = 6.0  # ...plus per unit of the distance of the move's whole style (its centroid)
    own_clips_weight: float = 8.0  # a named style's own moves: score taken from every other style's move
    transition_weight: float = 3.0  # join score per unit of transition cost (over the median kept cost)
    transition_threshold: float = 0.18  # transitions only below this RMS pose/velocity difference (torso)
    transitions_per_beat: int = 24  # entries kept per beat when the graph is built
    cut_frames: int = 3  # an exit may move this many frames from its beat
    energy_weight: float = 2.0  # score per unit of |music energy rank - move energy rank|
    successor_penalty: float = 1.0  # score taken from the join that simply plays the source clip on
    tempo_range: tuple[float, float] = (0.7, 1.45)  # accepted move duration / song step duration
    tempo_weight: float = 0.0  # score per unit of (log playback speed / log of the range's top)^2: moves near their own speed
    snap_fraction: float = 0.3  # a cut point moves to the dancer's nearest slow-down within this share of a beat
    velocity_weight: float = 1.5  # weight of the velocity (torso/s / 10) next to the pose in a transition's cost
    accent_weight: float = 1.0  # score per unit of the share of a move's beats that are its dancer's slow-downs
    default_bpm: float = 110.0  # beat grid for music without beats
    states: int = 900  # moves considered per dance (the best for the style; plain and mirrored)
    min_own_moves: int = 30  # a named style with fewer moves than this borrows the nearest other styles' moves
    halflife: float = 0.2  # s: how fast a join's offset decays (inertialisation)
    stage: float = 1.2  # torso lengths each side of centre the dancer's hips may travel
    quiet_db: float = 18.0  # a step this many dB under the song's loud steps is danced smallest
    hold_db: float = 30.0  # ...and one this far under, or silent, is a hold (a freeze)
    quiet_scale: float = 0.35  # the amplitude of the quietest dancing (1 = the move as recorded)
    structure: bool = True  # repeated sections of the song get the same moves
    mirror: bool = True  # moves may also be danced mirrored (left and right swapped)
    normalize_joins: bool = True  # each move's hand-overs are a probability (sum 1): easy "hub" moves do not take over

    @classmethod
    def tiny(cls) -> "GraphConfig":
        return cls(max_style_seconds=30.0, states=300)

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




def _energy_ranks(values: np.ndarray) -> np.ndarray:
    """Ranks in [0, 1] (0 = quietest)."""
    if len(values) < 2:
        return np.full(len(values), 0.5)
    return np.argsort(np.argsort(values)) / (len(values) - 1)


def _smooth(x: np.ndarray, frames: int) -> np.ndarray:
    """A centred moving average over ``frames`` (odd-ised), edges held."""
    k = max(1, frames | 1)
    padded = np.concatenate([np.full(k // 2, x[0]), x, np.full(k // 2, x[-1])])
    return np.convolve(padded, np.ones(k) / k, mode="valid")


@register_family
class GraphGenerator(UsesStyleEncoder, BankFamily):
    config_class = GraphConfig
    family = "graph"
    uses_harmony = False  # it dances to the beats, loudness, onsets and timbre (RMS, ONSET, MFCC, beat_times)
    plans_structure = True  # generate(..., structure=False) turns off the repeated sections

    def __init__(self, config: GraphConfig, encoder: StyleEncoder, bank: ClipBank, transitions: dict | None = None,
                 cut_points: list | None = None):
        self.config, self.style_encoder, self.bank = config, encoder, bank
        self.extra: dict = {}
        self.own_style: int | None = None  # set by with_style: the style whose own moves lead
        self.last_plan: dict = {}
        if bank.skeleton is None or np.ndim(bank.skeleton) == 1:
            from .build import shared_skeleton

            one = shared_skeleton([bank.clip(k) for k in range(bank.n_clips)]) if bank.skeleton is None else bank.skeleton
            bank.skeleton = np.tile(np.asarray(one, np.float64), (len(bank.styles), 1))
        if bank.travel is None:
            bank.travel = [np.zeros((len(bank.clip(k)), 2), np.float32) for k in range(bank.n_clips)]
        if bank.contacts is None:
            bank.contacts = [body.foot_contacts(bank.clip(k)) for k in range(bank.n_clips)]
        if bank.sources is None:
            bank.sources = [{"clip": n, "start_s": 0.0, "terms": ""} for n in bank.names]
        self.cut_points = cut_points if cut_points is not None else self._cut_points()
        self._index_moves()
        self.transitions = transitions if transitions is not None else self._find_transitions()

    @classmethod
    def build(cls, data, encoder: StyleEncoder, config: GraphConfig | None = None, report: dict | None = None,
              terms: dict | None = None) -> "GraphGenerator":
        """The graph of a :class:`choreo.data.TrainingData` (see :func:`.build.bank_from_data`); ``terms``: clip id
        -> licence line (default: the data folder's manifest)."""
        from .build import bank_from_data

        config = config or GraphConfig()
        bank = bank_from_data(data, encoder, int(config.max_style_seconds * FPS) if config.max_style_seconds else None,
                              config.duplicate_threshold, report=report, terms=terms)
        return cls(config, encoder, bank)

    # ------------------------------------------------------------------------------------ files
    def payload(self, extra: dict | None = None) -> dict:
        out = super().payload(extra)
        t = self.transitions
        out["transitions"] = {"entry": torch.from_numpy(t["entry"]), "cost": torch.from_numpy(t["cost"].astype(np.float16)),
                              "offset": torch.from_numpy(t["offset"])}
        out["cut_points"] = [{"beats": torch.from_numpy(np.asarray(b, np.float64)), "accented": torch.from_numpy(np.asarray(a, bool))}
                             for b, a in self.cut_points]
        return out

    @classmethod
    def from_payload(cls, payload: dict, source: str):
        config, encoder, bank = cls.parts_from_payload(payload, source)
        stored = payload.get("transitions")
        transitions = None
        if isinstance(stored, dict) and {"entry", "cost", "offset"} <= set(stored):
            transitions = {"entry": stored["entry"].numpy().astype(np.int32), "cost": stored["cost"].float().numpy(),
                           "offset": stored["offset"].numpy().astype(np.int8)}
        cut_points = None
        stored = payload.get("cut_points")
        if isinstance(stored, list) and len(stored) == bank.n_clips:
            cut_points = [(c["beats"].numpy(), c["accented"].numpy().astype(bool)) for c in stored]
        return cls(config, encoder, bank, transitions, cut_points)

    # ------------------------------------------------------------------------------------ moves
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

    # ------------------------------------------------------------------------------------ user styles
    def with_style(self, style) -> "GraphGenerator":
        """This graph for ``style``. A style of the bank: the same graph, its own moves leading (a sampled
        style embedding that lands nearer another style's moves still dances this style). A style fitted
        from the user's own clips: the graph plus those clips' moves, which then lead; the style file
        carries them (``style.moves``), so a moved or deleted video changes nothing. A style with no
        moves of its own (a --mix) returns ``self``."""
        if style.name in self.bank.styles:
            index = self.bank.styles.index(style.name)
            key = ("bank", index)
        else:
            moves = getattr(style, "moves", None) or []
            if not moves:
                return self
            key = (style.name, tuple(m["sha256"] for m in moves))
        cache = self.__dict__.setdefault("_extended", {})
        if key in cache:
            return cache[key]
        if key[0] == "bank":  # the same graph (shared arrays), its own moves leading
            view = copy.copy(self)
            del view.__dict__["_extended"]
            view.own_style, view.last_plan = key[1], {}
            cache[key] = view
            return view
        extended = self.with_clips(style.name, [(m["name"], m["poses"], m.get("travel"), m.get("beats")) for m in moves])
        cache[key] = extended
        return extended

    def with_clips(self, style: str, clips: list) -> "GraphGenerator":
        """A new graph with more clips of one (new) style: [(name, poses (T, 21, 2) model space, travel (T, 2) or
        None, beat times (s) or None)], each cleaned and retargeted to one body: the user's own proportions
        (the median of the clips' own bone lengths), not the bank's."""
        from ..bank import _half
        from .build import prepare_clip, shared_skeleton

        bank = self.bank
        styles = list(bank.styles) + ([style] if style not in bank.styles else [])
        index = styles.index(style)
        own_body = shared_skeleton([np.asarray(c[1], np.float32) for c in clips if len(c[1]) > bank.window])
        bodies = np.concatenate([bank.skeleton, own_body[None]]) if index == len(bank.skeleton) else bank.skeleton.copy()
        bodies[index] = own_body
        parts = {k: list(getattr(bank, k)) for k in ("names", "beats", "window_embeddings", "travel", "contacts", "sources")}
        poses, starts, style_of = [bank.poses], list(bank.starts), list(bank.style_of)
        for name, clip, travel, beat_times in clips:
            clip = np.asarray(clip, np.float32)
            if len(clip) < bank.window + 1 or not np.isfinite(clip).all():
                continue
            retargeted, travel, contacts, grid, _, usable = prepare_clip(clip, travel, beat_times, own_body)
            lo = int(np.argmax(usable)) if usable.any() else 0
            hi = len(usable) - int(np.argmax(usable[::-1])) if usable.any() else len(usable)
            if hi - lo < bank.window + 1:
                lo, hi = 0, len(clip)
            segment = _half(retargeted[lo:hi])
            grid = grid[(grid * FPS >= lo) & (grid * FPS <= hi - 1)] - lo / FPS
            wins = np.stack([segment[s : s + bank.window] for s in range(0, len(segment) - bank.window + 1, bank.hop)])
            poses.append(segment)
            starts.append(starts[-1] + len(segment))
            style_of.append(index)
            parts["names"].append(name)
            parts["beats"].append(np.asarray(grid, np.float64))
            parts["window_embeddings"].append(_half(self.style_encoder.embed(wins)))
            parts["travel"].append(_half(travel[lo:hi] - travel[lo]))
            parts["contacts"].append(contacts[lo:hi])
            parts["sources"].append({"clip": name, "start_s": round(lo / FPS, 3), "terms": "the user's own clip"})
        if len(poses) == 1:
            return self
        new_bank = ClipBank(np.concatenate(poses), np.asarray(starts, np.int64), np.asarray(style_of, np.int64), styles,
                            parts["names"], parts["beats"], parts["window_embeddings"], bank.window, bank.hop,
                            travel=parts["travel"], contacts=parts["contacts"], sources=parts["sources"], skeleton=bodies)
        extended = GraphGenerator(self.config, self.style_encoder, new_bank)
        extended.extra = dict(self.extra, extended_with=style)
        extended.own_style = index
        return extended

    def body_style(self, styles_danced: np.ndarray) -> int:
        """The style whose body dances: the named style's (:meth:`with_style`), else the style of most of the
        moves danced (``styles_danced``: the style of each step's move)."""
        if self.own_style is not None:
            return int(self.own_style)
        return int(np.bincount(np.asarray(styles_danced, np.int64), minlength=len(self.bank.styles)).argmax())

    def own_seconds(self) -> float:
        """Seconds of distinct material of the leading style (the user's clips, or the named bank style)."""
        if self.own_style is None:
            return float(len(self.bank.poses) / FPS)
        return float(sum(len(self.bank.clip(k)) for k in range(self.bank.n_clips) if self.bank.style_of[k] == self.own_style) / FPS)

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
        centroid; 0 for the nearest), each over its median; and, for a named style (:meth:`with_style`),
        minus ``own_clips_weight`` for every move of another style."""
        config = self.config
        distance = ((self.move_embedding - style_embedding) ** 2).sum(-1)
        group = ((self.style_centroids - style_embedding) ** 2).sum(-1)
        group = (group - group.min()) / max(float(np.median(group)), 1e-9)
        score = config.style_weight * distance / max(float(np.median(distance)), 1e-9) + config.style_group_weight * group[self.move_style]
        if self.own_style is not None:
            score = score + config.own_clips_weight * (self.move_style != self.own_style)
        return -style_strength * score

    # ------------------------------------------------------------------------------------ planning
    def _candidates(self, style_score: np.ndarray, strength: float, rng: np.random.Generator) -> np.ndarray:
        """The moves a dance may use: the ``states`` best for the style; for a named style (:meth:`with_style`)
        only its own moves (the best ``states`` of them), unless it has fewer than ``min_own_moves``: then
        the nearest other moves fill in. So a sampled style embedding that lands nearer another style's
        moves still dances this style. ``style_strength`` 0: any moves, drawn with the seed."""
        n = min(self.config.states, self.n_moves)
        if strength == 0:
            return np.sort(rng.choice(self.n_moves, n, replace=False))
        order = np.argsort(-style_score, kind="stable")
        if self.own_style is not None:
            own = order[self.move_style[order] == self.own_style]
            if len(own) >= self.config.min_own_moves:
                return np.sort(own[:n])
        return np.sort(order[:n])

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

    def generate(self, music, style_embedding, *, seed=None, init_pose=None, progress=None, style_strength=1.0, structure=None) -> np.ndarray:
        """A dance for the whole song (see the module docstring): poses (T, 21, 2), model space plus the travel."""
        total = check_length(music)
        config = self.config
        embedding = checked_embedding(style_embedding, self.style_encoder.embedding_dim)
        strength = check_strength(style_strength)
        structure = config.structure if structure is None else bool(structure)
        rng = np.random.default_rng(seed)
        out = np.empty((total, NUM_JOINTS, 2), np.float32)
        self.last_plan = {}
        if total == 0:
            return out
        grid = song_beat_grid(music.beat_times, total, config.default_bpm)
        step = config.step_beats
        step_starts, step_ends = grid[::step], grid[step::step]
        step_starts = step_starts[: len(step_ends)]
        inside = (step_ends * FPS > 0) & (step_starts * FPS < total)
        step_knots = [grid[i * step : i * step + step + 1] for i in np.flatnonzero(inside)]
        step_starts, step_ends = step_starts[inside], step_ends[inside]
        spans = [(max(0, int(round(a * FPS))), min(total, int(round(b * FPS)))) for a, b in zip(step_starts, step_ends)]
        keep = [i for i, (a, b) in enumerate(spans) if b > a]
        spans, step_knots = [spans[i] for i in keep], [step_knots[i] for i in keep]
        step_starts, step_ends = step_starts[keep], step_ends[keep]
        has_audio = bool(np.abs(np.asarray(music.features)).sum() > 0)
        energy_rank, level, timbre = self._music(music, spans)

        style_score = self.style_scores(embedding, strength)
        moves = self._candidates(style_score, strength, rng)
        n = len(moves)
        src, dst, cost, offset, on = self._edges(moves)
        scale = max(float(np.median(cost[~on])) if (~on).any() else 0.05, 1e-3)
        weight = -config.transition_weight * cost / scale - config.successor_penalty * on
        if config.normalize_joins:  # p(next move | this move): a move with many easy hand-overs is no hub
            by_src = np.argsort(src, kind="stable")
            sources, first = np.unique(src[by_src], return_index=True)
            out_mass = np.zeros(2 * n)
            out_mass[sources] = np.logaddexp.reduceat(weight[by_src], first)
            weight = weight - out_mass[src]
        # step scores of every state (plain and mirrored share them)
        duration = self.move_end[moves] - self.move_start[moves]
        base = style_score[moves] + config.accent_weight * self.move_accent[moves]
        unary = np.empty((len(spans), 2 * n))
        low, high = config.tempo_range
        for t, (t0, t1) in enumerate(zip(step_starts, step_ends)):
            ratio = duration / max(t1 - t0, 1e-6)
            u = base + np.where((ratio >= low) & (ratio <= high), 0.0, -4.0 - 4.0 * np.abs(np.log(ratio)))
            u = u - config.tempo_weight * (np.log(ratio) / np.log(high)) ** 2
            if has_audio:
                u = u - config.energy_weight * np.abs(self.move_energy[moves] - energy_rank[t])
            unary[t] = np.concatenate([u, u if config.mirror else np.full(n, -np.inf)])
        path, hard = plan.sample_path(unary, src, dst, weight, rng)
        repeats = plan.repeated_sections(timbre) if structure and has_audio else {}
        if repeats:
            fixed = {}
            for later, earlier in repeats.items():  # the earlier section as first drawn; the later one the same, or mirrored
                s = path[earlier]
                fixed[earlier] = np.array([s])
                fixed[later] = np.array([s, (s + n) % (2 * n)])
            path, hard = plan.sample_path(unary, src, dst, weight, rng, fixed)
        if progress is not None:
            progress(total // 2, total)
        # ---- the dance: pieces, joins, dynamics, travel, feet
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
            clip = int(self.move_clip[m])
            first = int(self.move_first[m]) - self.beat_offset[clip]
            knots = self.clip_beats[clip][first : first + int(self.move_length[m]) + 1].copy()
            knots[-1] += exit_offset[t] / FPS
            times = np.arange(a, b) / FPS
            source = self.warp(knots, knots_song, times)
            source_prev = self.warp(knots, knots_song, np.maximum(times - 1 / FPS, knots_song[0]))
            piece = self._poses_at(clip, source)
            if self.bank.style_of[clip] != body_style:  # another style's move, danced by this dance's body
                piece = body.retarget(piece, lengths, reference=self.bank.skeleton[self.bank.style_of[clip]])
            travel = self.bank.travel[clip]
            moved = body.frames_at(travel, source, np.float32) - body.frames_at(travel, source_prev, np.float32)
            feet = self.bank.contacts[clip][np.clip(np.round(source * FPS).astype(int), 0, len(self.bank.contacts[clip]) - 1)]
            if flip:
                piece, moved, feet = self._mirror(piece), moved * np.array([-1.0, 1.0], np.float32), feet[:, ::-1]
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
        world = rel + self._travel(travel_step, amplitude)[:, None, :]
        world = body.lock_feet(world, contacts & (amplitude[:, None] > 0.2) & (hold[:, None] < 0.5), lengths=lengths)
        out[:] = world
        joins = [int(spans[t][0]) for t in range(1, len(spans)) if kinds[t - 1] != "on"]
        terms = {s["clip"]: s.get("terms", "") for s in self.bank.sources}
        self.last_plan = {
            "structure": structure,
            "style_seconds": round(self.own_seconds(), 1),
            "joins": joins,
            "cuts": int(sum(k == "cut" for k in kinds)),
            "repeated_steps": len(repeats),
            "sources": [{"clip": c, "seconds": round(v, 1), "terms": terms.get(c, "")} for c, v in sorted(used.items(), key=lambda x: -x[1])],
        }
        self.last_detail = {"moves": move_of, "mirrored": flip_of, "starts": np.array([a for a, _ in spans]), "kinds": kinds,
                            "contacts": contacts, "amplitude": amplitude, "hold": hold, "repeats": repeats, "body_style": body_style,
                            "join_cost": join_cost}
        if progress is not None:
            progress(total, total)
        return out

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
        """The dance with its motion around its 1-s average pose scaled by ``amplitude`` (T,), and frozen where
        ``hold`` (T,) is 1 (on the pose where the hold begins), in bone angles: bones keep their length."""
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
                y = y + hold[:, None] * (y[anchor] - y)
            parts.append(y)
        return body.pose_from_angles(parts[0], parts[1], parts[2], lengths)

    def _travel(self, steps: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
        """The dancer's path across the floor (T, 2): the moves' own travel, scaled with the amplitude, kept
        within ``stage`` torso lengths of the centre (a soft wall: the overshoot is walked back)."""
        x = np.zeros(len(steps))
        dx = _smooth(steps[:, 0].astype(np.float64), int(0.4 * FPS)) * amplitude  # no jolt where two moves' travel meet
        position = 0.0
        for t in range(len(steps)):
            position += float(dx[t])
            over = abs(position) - self.config.stage
            if over > 0:  # walked back over ~0.3 s (the planted feet hold: the legs take it)
                position -= np.sign(position) * min(over, 0.1 * over + 0.01)
            x[t] = position
        return np.stack([x, np.zeros(len(x))], 1).astype(np.float32)
