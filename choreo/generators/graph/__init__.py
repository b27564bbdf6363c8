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

import numpy as np

import torch

from ...constants import FPS, NUM_JOINTS
from ...style_encoder import StyleEncoder
from ..bank import BankFamily, ClipBank
from ..base import UsesStyleEncoder, check_length, check_strength, checked_embedding, register_family
from . import body, plan
from .dance import Dance, song_beat_grid
from .moves import Moves, snap_to_motion_beats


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
    repeat_penalty: float = 1.5  # score taken from a move handing over to itself or its mirror (a loop of one move)
    loop_window: int = 8  # steps: a move danced more than loop_allowed times within this many steps (a loop) ...
    loop_allowed: int = 2
    loop_penalty: float = 3.0  # ... scores this much less for every further time (0: off)
    tempo_range: tuple[float, float] = (0.7, 1.45)  # accepted move duration / song step duration
    snap_fraction: float = 0.3  # a cut point moves to the dancer's nearest slow-down within this share of a beat
    velocity_weight: float = 1.5  # weight of the velocity (torso/s / 10) next to the pose in a transition's cost
    accent_weight: float = 1.0  # score per unit of the share of a move's beats that are its dancer's slow-downs
    default_bpm: float = 110.0  # beat grid for music without beats
    states: int = 900  # moves considered per dance (the best for the style; plain and mirrored)
    min_own_moves: int = 30  # a named style with fewer moves than this borrows the nearest other styles' moves
    halflife: float = 0.2  # s: how fast a join's offset decays (inertialisation)
    stage: float = 1.2  # torso lengths each side of centre the dancer's hips may travel
    quiet_db: float = 15.0  # a step this many dB under the song's loud steps is danced smallest
    hold_db: float = 30.0  # ...and one this far under, or silent, is a hold (a freeze)
    hold_motion: float = 0.2  # a hold keeps this share of the quietened motion: the dancer breathes, the picture never stops
    quiet_scale: float = 0.35  # the amplitude of the quietest dancing (1 = the move as recorded)
    structure: bool = True  # repeated sections of the song get the same moves
    mirror: bool = True  # moves may also be danced mirrored (left and right swapped)
    normalize_joins: bool = True  # each move's hand-overs are a probability (sum 1): easy "hub" moves do not take over

    @classmethod
    def tiny(cls) -> "GraphConfig":
        return cls(max_style_seconds=30.0, states=300)

__all__ = ["GraphConfig", "GraphGenerator", "snap_to_motion_beats", "song_beat_grid"]


@register_family
class GraphGenerator(Moves, Dance, UsesStyleEncoder, BankFamily):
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

    # ------------------------------------------------------------------------------------ scores
    def join_weights(self, src: np.ndarray, dst: np.ndarray, cost: np.ndarray, on: np.ndarray, n: int) -> np.ndarray:
        """The log-weight of every edge (:meth:`_edges`) among ``n`` candidate moves: its transition cost
        (over the median kept cost), less for simply playing the clip on and for a move handing over to
        itself (one move looped reads as a GIF, not a dancer); normalised per source state
        (p(next move | this move)) so that a move with many easy hand-overs is no hub."""
        config = self.config
        scale = max(float(np.median(cost[~on])) if (~on).any() else 0.05, 1e-3)
        weight = -config.transition_weight * cost / scale - config.successor_penalty * on - config.repeat_penalty * (src % n == dst % n)
        if config.normalize_joins:
            by_src = np.argsort(src, kind="stable")
            sources, first = np.unique(src[by_src], return_index=True)
            out_mass = np.zeros(2 * n)
            out_mass[sources] = np.logaddexp.reduceat(weight[by_src], first)
            weight = weight - out_mass[src]
        return weight

    def variety(self, moves: np.ndarray) -> "plan.Variety | None":
        """How a plan over the candidate ``moves`` keeps from looping (None: ``loop_penalty`` 0). Moves count
        as the same material when they look alike (:meth:`material`), plain or mirrored."""
        c = self.config
        if c.loop_penalty <= 0:
            return None
        label = moves[self.material(moves)]  # a move's material: the first candidate of its kind
        return plan.Variety(np.concatenate([label, label]), c.loop_window, c.loop_allowed, c.loop_penalty)

    def step_scores(self, moves: np.ndarray, base: np.ndarray, seconds: float, energy: float | None) -> np.ndarray:
        """The score of every state (the candidate ``moves``, then their mirrors) for a step of ``seconds``:
        ``base`` (style and accents), minus the tempo penalty of a move far from the step's length and, when
        the music's ``energy`` rank is given, its distance from the move's."""
        config = self.config
        ratio = (self.move_end[moves] - self.move_start[moves]) / max(seconds, 1e-6)
        low, high = config.tempo_range
        u = base + np.where((ratio >= low) & (ratio <= high), 0.0, -4.0 - 4.0 * np.abs(np.log(ratio)))
        if energy is not None:
            u = u - config.energy_weight * np.abs(self.move_energy[moves] - energy)
        return np.concatenate([u, u if config.mirror else np.full(len(moves), -np.inf)])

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

    def generate(self, music, style_embedding, *, seed=None, init_pose=None, progress=None, style_strength=1.0, structure=None) -> np.ndarray:
        """A dance for the whole song (see the module docstring): poses (T, 21, 2), model space plus the travel."""
        total = check_length(music)
        config = self.config
        embedding = checked_embedding(style_embedding, self.style_encoder.embedding_dim)
        strength = check_strength(style_strength)
        structure = config.structure if structure is None else bool(structure)
        rng = np.random.default_rng(seed)
        self.last_plan = {}
        if total == 0:
            return np.empty((0, NUM_JOINTS, 2), np.float32)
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
        weight = self.join_weights(src, dst, cost, on, n)
        base = style_score[moves] + config.accent_weight * self.move_accent[moves]
        unary = np.stack([self.step_scores(moves, base, t1 - t0, energy_rank[t] if has_audio else None)
                          for t, (t0, t1) in enumerate(zip(step_starts, step_ends))]) if len(spans) else np.empty((0, 2 * n))
        variety = self.variety(moves)
        path, hard = plan.sample_path(unary, src, dst, weight, rng, variety=variety)
        repeats = plan.repeated_sections(timbre) if structure and has_audio else {}
        if repeats:
            fixed = {}
            for later, earlier in repeats.items():  # the earlier section as first drawn; the later one the same, or mirrored
                s = path[earlier]
                fixed[earlier] = np.array([s])
                fixed[later] = np.array([s, (s + n) % (2 * n)])
            path, hard = plan.sample_path(unary, src, dst, weight, rng, fixed, variety=variety)
        if progress is not None:
            progress(total // 2, total)
        out, made, detail = self._dance(spans, step_knots, moves, path, hard, (src, dst, cost, offset, on), init_pose, level,
                                        has_audio, total)
        self.last_plan = {"structure": structure, "style_seconds": round(self.own_seconds(), 1), "joins": made["joins"],
                          "cuts": made["cuts"], "repeated_steps": len(repeats), "sources": made["sources"]}
        self.last_detail = dict(detail, repeats=repeats)
        if progress is not None:
            progress(total, total)
        return out
