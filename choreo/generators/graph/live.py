"""The motion graph, danced live: one move at a time, chosen from the music heard so far.

The same bank, scores and joins as the whole-song plan (:meth:`GraphGenerator.generate`), with a causal
planner (``choreo live``):

- **When.** A step (one move, two song beats) is chosen ``LOOKAHEAD`` frames before it starts, from the
  beats the rhythm tracker predicts, the loudness of the last second and the style. So the move starts on
  its beat, and every pose is finished (scaled, carried across the floor, its feet pinned) knowing that
  much of its future: the windows of the offline finish fit inside it.
- **Which.** The next state is drawn from the chain of the whole-song plan, over a short horizon
  (``horizon`` steps of the same music, forward filtering, backward sampling, the current state fixed):
  a step that leads into a dead end is unlikely, as offline, without knowing the song's future.
- **No beat.** While the tracker is not locked (the song's first seconds, a break, a tempo change), the
  dancer grooves on at the last tempo, smaller and on its calm moves; in near-silence it holds.
- Style, style strength and mix may change between any two steps (:meth:`LivePlanner.set_style`): the body
  stays the one the dance began with.
"""

from __future__ import annotations

import numpy as np

from ...constants import FPS, NUM_JOINTS
from . import body, plan
from .dance import _smooth

LOOKAHEAD = 10  # frames: a step is chosen this long before it starts
HISTORY = 45  # frames of the dance so far that the finish of the next poses sees
GROOVE = 0.6  # amplitude while the beat is lost (a groove, not the full move)


class LivePlanner:
    """A dance planned step by step (see the module docstring). ``graph``: a GraphGenerator (or the view
    :meth:`~GraphGenerator.with_style` returns), ``embedding``: the style embedding."""

    def __init__(self, graph, embedding: np.ndarray, *, strength: float = 1.0, seed=None, horizon: int = 12,
                 init_pose: np.ndarray | None = None):
        self.rng = np.random.default_rng(seed)
        self.horizon = max(2, int(horizon))
        self.state: int | None = None  # the current step's state among the candidates (move or mirror)
        self.move: int | None = None  # ... and its move, in the graph's numbering
        self.graph = None
        self.set_style(graph, embedding, strength)
        self.body_style = graph.body_style(graph.move_style[self.moves])
        self.lengths = graph.bank.skeleton[self.body_style]
        p0 = init_pose if init_pose is not None else graph.sample_init_pose(self.rng, embedding)
        p0 = np.asarray(p0, np.float32).reshape(NUM_JOINTS, 2)
        self.base = 0  # frame index of the buffers' first row
        self.end = 0  # frames planned so far: [0, end)
        self.rel = np.stack([p0, p0])[:0]  # raw poses (N, 21, 2), before the finish
        self.steps = np.zeros((0, 2), np.float32)  # the moves' own travel per frame
        self.feet = np.zeros((0, 2), bool)
        self.amplitude = np.zeros(0)  # per frame, per step (unsmoothed)
        self.position = np.zeros(0)  # the hips' travel (x) as danced
        self.out = np.zeros((0, NUM_JOINTS, 2), np.float32)  # finished poses
        self._previous = np.stack([p0, p0])
        self.current: dict | None = None  # the last step planned, as made
        self._held_last = False  # the last step was a hold
        self.joins: list[int] = []
        self.cuts = 0
        self.used: dict[str, float] = {}
        self.step_log: list[dict] = []

    # ------------------------------------------------------------------------------------ style
    def set_style(self, graph, embedding: np.ndarray, strength: float = 1.0) -> None:
        """Dance ``embedding`` with ``graph``'s moves from the next step on."""
        config = graph.config
        same_bank = self.graph is not None and graph.bank is self.graph.bank
        style_score = graph.style_scores(np.asarray(embedding, np.float32), float(strength))
        moves = graph._candidates(style_score, float(strength), self.rng)
        src, dst, cost, offset, on = graph._edges(moves)
        weight = graph.join_weights(src, dst, cost, on, len(moves))
        if self.state is not None:  # the current move among the new candidates, or a cut at the next step
            flip = self.state >= len(self.moves)
            where = np.flatnonzero(moves == self.move) if same_bank else []
            self.state = int(where[0]) + len(moves) * flip if len(where) else None
        self.graph, self.moves = graph, moves
        self.edges = (src, dst, weight, on, offset)
        self.base_score = style_score[moves] + config.accent_weight * graph.move_accent[moves]
        self.variety = graph.variety(moves)
        self._material = {} if self.variety is None else dict(zip(moves.tolist(), self.variety.move_of[: len(moves)].tolist()))

    # ------------------------------------------------------------------------------------ planning
    def due(self, frame: int) -> bool:
        """Whether the next step must be chosen before frame ``frame``'s pose can be given."""
        return frame + LOOKAHEAD >= self.end

    def decide(self, frame: int, knots: np.ndarray, level: float, energy: float, locked: bool) -> None:
        """Choose and make the next step, at frame ``frame`` (the current one), for the song beats ``knots``
        (s; the first is where the step starts, ``self.end``), ``level`` dB under the loud music heard so far
        and the music's ``energy`` rank (0 quietest, 1 loudest) over the last second."""
        graph, config = self.graph, self.graph.config
        knots = np.asarray(knots, np.float64)
        a = self.end
        b = max(a + 1, int(round(knots[-1] * FPS)))
        n = len(self.moves)
        u = graph.step_scores(self.moves, self.base_score, knots[-1] - knots[0], energy if locked else min(energy, 0.25))
        history = np.zeros(len(u))
        if self.variety is not None:  # the moves of the last steps danced, as offline: no loop of two or three moves
            recent = [s["move"] for s in self.step_log[-self.variety.window:] if s["kind"] != "hold"]
            danced = np.array([self._material.get(m, -1 - m) for m in recent], np.int64)  # a move of another style's set: its own
            history = self.variety.penalty_by_moves(np.arange(len(u)), danced)
        if level < -config.hold_db:  # near-silence: a hold, eased to a stop from the way the dancer was moving
            self._hold(a, b)
            piece, moved, feet = self._held(a, b)
            kind, per_step, move = "hold", 1.0, self.move
        else:
            piece, moved, feet, kind, move = self._next_move(frame, u, history, knots, a, b)
            per_step = config.quiet_scale + (1 - config.quiet_scale) * np.clip(1 + level / config.quiet_db, 0, 1)
            if not locked:
                per_step = min(per_step, GROOVE)
        self._previous = piece[-2:] if len(piece) >= 2 else np.stack([piece[-1], piece[-1]])
        self.rel = np.concatenate([self.rel, piece])
        self.steps = np.concatenate([self.steps, moved])
        self.feet = np.concatenate([self.feet, feet])
        self.amplitude = np.concatenate([self.amplitude, np.full(b - a, per_step)])
        self.position = np.concatenate([self.position, np.zeros(b - a)])
        self.out = np.concatenate([self.out, np.zeros((b - a, NUM_JOINTS, 2), np.float32)])
        self.end = b
        self.step_log.append({"frame": a, "move": move, "mirrored": bool(self.state is not None and self.state >= n), "kind": kind,
                              "amplitude": round(float(per_step), 3)})
        self._finish(min(frame, a))

    def _next_move(self, frame: int, u: np.ndarray, history: np.ndarray, knots: np.ndarray, a: int, b: int):
        """The next state, drawn from the chain over the horizon (the current state fixed), and its move made
        for frames [a, b): (piece, travel, feet, kind, move). ``history``: the score each state loses next to
        the steps already danced; only the next step is danced next to them (the horizon's later steps are
        re-planned at every step)."""
        graph, config = self.graph, self.graph.config
        n = len(self.moves)
        src, dst, weight, on, offsets = self.edges
        kind, exit_offset = "cut", 0
        if self.state is None:
            state = plan._draw(u - history, self.rng)
        else:
            unary = np.tile(u, (self.horizon, 1))
            unary[1] -= history
            path, hard = plan.sample_path(unary, src, dst, weight, self.rng, fixed={0: np.array([self.state])}, variety=self.variety)
            state = int(path[1])
            if not hard[1]:
                lo, hi = np.searchsorted(dst, state, "left"), np.searchsorted(dst, state, "right")
                match = np.flatnonzero(src[lo:hi] == self.state)
                if len(match):
                    kind = "on" if on[lo + match[0]] and not self._held_last else "join"
                    exit_offset = int(offsets[lo + match[0]]) if not self._held_last else 0
        if exit_offset and self.current is not None:
            self._move_exit(frame, exit_offset)
        move, flip = int(self.moves[state % n]), state >= n
        piece, moved, feet, source, clip = graph._piece(move, flip, 0, knots, a, b, self.body_style)
        self.current = {"move": move, "flip": flip, "knots": knots, "a": a, "b": b, "kind": kind, "previous": self._previous,
                        "halflife": config.halflife if a > 0 else 0.25}
        if kind != "on":
            piece = body.inertialize(self._previous, piece, self.lengths, self.current["halflife"])
            if a > 0:
                self.joins.append(a)
            self.cuts += kind == "cut"
        self.state, self.move, self._held_last = state, move, False
        source_id = graph.bank.sources[clip]["clip"]
        self.used[source_id] = self.used.get(source_id, 0.0) + float(abs(source[-1] - source[0]) + 1 / FPS)
        return piece, moved, feet, kind, move

    def _hold(self, a: int, b: int) -> None:
        """Book-keeping of a hold: the next move is joined to the held pose (never played on), with no exit offset."""
        self.current = None
        self._held_last = True

    def _held(self, a: int, b: int):
        """Frames [a, b) of a hold: the last pose, reached by the spring of the joins (the dancer decelerates
        into it instead of stopping dead), standing on both feet, going nowhere."""
        still = np.repeat(self._previous[-1:], b - a, axis=0)
        piece = body.inertialize(self._previous, still, self.lengths, self.graph.config.halflife)
        return piece, np.zeros((b - a, 2), np.float32), np.ones((b - a, 2), bool)

    def _move_exit(self, frame: int, exit_offset: int) -> None:
        """The last step planned, remade from frame ``frame`` on with its exit moved ``exit_offset`` frames in
        its clip: where the next move's entry matches it best (as the whole-song plan does)."""
        c = self.current
        piece, moved, feet, _, _ = self.graph._piece(c["move"], c["flip"], exit_offset, c["knots"], c["a"], c["b"], self.body_style)
        if c["kind"] != "on":
            piece = body.inertialize(c["previous"], piece, self.lengths, c["halflife"])
        lo = max(frame, c["a"])
        i, j = lo - self.base, c["b"] - self.base
        if j <= i:
            return
        # eased in from the current frame: the frames already given stay, and the move does not jump in time
        w = np.linspace(0.0, 1.0, j - i + 1)[1:]
        w = (w * w * (3 - 2 * w))[:, None]
        k = lo - c["a"]
        self.rel[i:j] = (1 - w[:, :, None]) * self.rel[i:j] + w[:, :, None] * piece[k:]
        self.steps[i:j] = (1 - w) * self.steps[i:j] + w * moved[k:]
        self.feet[i:j] = np.where(w > 0.5, feet[k:], self.feet[i:j])
        self._previous = self.rel[j - 2 : j].copy() if j - 2 >= 0 else self._previous

    def _finish(self, first: int) -> None:
        """Finish the poses from frame ``first`` to the end planned (amplitude, travel, feet), seeing the
        ``HISTORY`` frames before it as they were danced."""
        config = self.graph.config
        w0 = max(self.base, first - HISTORY)
        i0, i1 = w0 - self.base, first - self.base
        amplitude = np.clip(_smooth(self.amplitude[i0:], FPS // 2), config.quiet_scale * 0.5, 1.0)
        rel = self.graph._scaled(self.rel[i0:], amplitude, np.zeros(len(amplitude)), self.lengths)
        start = float(self.position[i1 - 1]) if i1 > 0 else 0.0
        x = self.graph._travel(self.steps[i0:], amplitude, start=start, first=i1 - i0)[:, 0]
        x[: i1 - i0] = self.position[i0:i1]
        world = rel.copy()
        world[..., 0] += x[:, None]
        locked = body.lock_feet(world, self.feet[i0:] & (amplitude[:, None] > 0.2), lengths=self.lengths)
        self.out[i1:] = locked[i1 - i0 :]
        self.position[i1:] = x[i1 - i0 :]

    # ------------------------------------------------------------------------------------ poses
    def pose(self, frame: int) -> np.ndarray:
        """The finished pose (21, 2) of ``frame`` (planned: ``frame < end``); frames before it may be forgotten."""
        if not self.base <= frame < self.end:
            raise IndexError(f"frame {frame} is not planned (planned: {self.base}..{self.end - 1})")
        pose = self.out[frame - self.base].copy()
        keep = frame - HISTORY - FPS  # forget what no finish will see again: memory stays flat
        if keep - self.base > 4 * FPS:
            cut = keep - self.base
            for name in ("rel", "steps", "feet", "amplitude", "position", "out"):
                setattr(self, name, getattr(self, name)[cut:])
            self.base = keep
        return pose

    def provenance(self) -> list[dict]:
        """The source clips danced so far: clip id, seconds used, terms (as the offline dance's .json)."""
        terms = {s["clip"]: s.get("terms", "") for s in self.graph.bank.sources}
        return [{"clip": c, "seconds": round(v, 1), "terms": terms.get(c, "")} for c, v in sorted(self.used.items(), key=lambda x: -x[1])]
