"""The live dancer: audio blocks in, one finished pose per frame out, strictly causally.

:class:`LiveDancer` ties the online rhythm (:mod:`.rhythm`: onsets, tempo, beat phase) to the motion
graph's causal planner (:mod:`choreo.generators.graph.live`). Each audio block is analysed; for every
30-fps frame it completes, the planner chooses the next step if it is due (from the beats predicted, the
loudness of the last second and the style), and the frame's pose is given, with the time it took from
the block's arrival (``latency_ms``)::

    from choreo.live import LiveDancer
    dancer = LiveDancer("default", "locking", sr=22050, seed=0)
    for block in blocks:                  # float32 mono, any size
        for frame in dancer.push(block):  # LiveFrame(index, time, pose (21, 2), status)
            show(frame.pose)
"""

from __future__ import annotations

import threading
import time
from collections import deque

import numpy as np

from ..constants import FPS
from ..errors import ModelError, StyleError
from .frames import LiveFrame

LOUD_WINDOW = 60.0  # s of music heard that the loudness and energy references come from


class LiveDancer:
    """A dancer that dances to the music as it plays (see the module docstring).

    ``model``: a model name, path or loaded model of the motion-graph family. ``style``: a style name, file
    or mix (``"popping=0.7,locking=0.3"``), as ``choreo generate`` takes. ``seed``: the style sample and every
    choice of move (same audio, same seed: the same dance, however the audio is cut into blocks).
    ``spread``: the style sample's spread, ``strength``: the style strength. ``sr``: the audio's rate."""

    def __init__(self, model="default", style="locking", *, sr: int = 22050, seed: int | None = None, spread: float = 1.0,
                 strength: float = 1.0, horizon: int = 12, rhythm=None):
        from ..api.models import as_model
        from ..api.styles import check_seed
        from ..generators.graph.live import LivePlanner
        if rhythm is None:
            from .rhythm import OnlineRhythm

        check_seed(seed)
        self.model = as_model(model)
        if not hasattr(self.model, "with_style") or getattr(self.model, "family", "") != "graph":
            raise ModelError(f"{getattr(self.model, 'choreo_source', 'this model')}: choreo live needs a motion-graph "
                             f"model (family 'graph'), not '{getattr(self.model, 'family', '?')}'")
        self.seed = int(seed) if seed is not None else int(np.random.SeedSequence().entropy % (1 << 31))
        self.spread = float(spread)
        self.rng = np.random.default_rng(self.seed)
        self.rhythm = rhythm if rhythm is not None else OnlineRhythm(int(sr), FPS)
        self.sr = int(sr)
        graph, embedding, self.style_label, self.attention = self._style(style)
        self.strength = float(strength)
        self.mix = self.style_label if "=" in self.style_label else ""
        self.planner = LivePlanner(graph, embedding, strength=self.strength, seed=self.rng.integers(1 << 31), horizon=horizon)
        self._pending: list[dict] = []
        self._lock = threading.Lock()
        self._rms: deque = deque(maxlen=int(LOUD_WINDOW * FPS))
        self._onset: deque = deque(maxlen=int(LOUD_WINDOW * FPS))
        self._levels: deque = deque(maxlen=256)
        self._energies: deque = deque(maxlen=256)
        self.frames = 0
        self.last = None  # the rhythm's last frame
        self.latency_ms: deque = deque(maxlen=int(600 * FPS))

    # ------------------------------------------------------------------------------------ style
    def _style(self, spec):
        from ..api.styles import canonical_style, load_style, style_label

        style_obj = load_style(spec, self.model)
        label = style_label(canonical_style(spec, self.model))
        attention = style_obj.sample(1, self.rng, spread=self.spread)
        embedding = self.model.embed_from_attention(attention)[0]
        return self.model.with_style(style_obj), embedding, label, np.asarray(attention[0])

    def control(self, change: dict) -> None:
        """Change the style (``{"style": name}``), the mix (``{"mix": "a=0.5,b=0.5"}``) or the style strength
        (``{"strength": 0.7}``) from the next step on. Thread-safe: the web page and the keys call it."""
        with self._lock:
            self._pending.append(dict(change))

    def _apply_controls(self) -> list[str]:
        """Apply the pending changes; the one-line errors of those that fail (the dance goes on)."""
        with self._lock:
            pending, self._pending = self._pending, []
        errors = []
        for change in pending:
            try:
                spec = change.get("mix") or change.get("style")
                strength = change.get("strength")
                if strength is not None:
                    from ..generators.base import check_strength

                    self.strength = check_strength(float(strength))
                if spec:
                    graph, embedding, label, attention = self._style(spec)
                    self.style_label, self.attention = label, attention
                    self.mix = label if "mix" in change else ""
                else:
                    graph, embedding = self.planner.graph, self._embedding()
                self.planner.set_style(graph, embedding, self.strength)
            except (StyleError, ModelError, ValueError, TypeError) as exc:
                errors.append(str(exc))
        return errors

    def _embedding(self) -> np.ndarray:
        return self.model.embed_from_attention(self.attention[None])[0]

    # ------------------------------------------------------------------------------------ music heard
    def _music(self, seconds: float) -> tuple[float, float]:
        """(level dB under the loud music heard so far, energy rank) of the last ``seconds``."""
        n = max(1, int(round(seconds * FPS)))
        rms = np.asarray(self._rms, np.float64)
        onset = np.asarray(self._onset, np.float64)
        recent_rms, recent_onset = rms[-n:], onset[-n:]
        level = 20 * np.log10(np.mean(recent_rms) + 1e-6)
        loudness = float(np.mean(recent_rms + recent_onset / (np.abs(onset).max() + 1e-6) * rms.mean()))
        levels = np.asarray(self._levels)
        loud = np.percentile(levels, 90) if len(levels) >= 4 else max([level, *levels])
        energies = np.asarray(self._energies)
        energy = float((energies < loudness).mean()) if len(energies) >= 4 else 0.5
        self._levels.append(level)
        self._energies.append(loudness)
        return float(level - loud), energy

    def _knots(self, state) -> tuple[np.ndarray, bool]:
        """The next step's song beats (s): it starts where the planned dance ends, then the next two beats
        the tracker predicts; without a lock, two beats of the last tempo (the default one at first)."""
        start = self.planner.end / FPS
        step_beats = self.planner.graph.config.step_beats
        period = float(state.period) if state is not None and state.period and np.isfinite(state.period) and state.period > 0 \
            else 60.0 / self.planner.graph.config.default_bpm
        if state is not None and state.locked and np.isfinite(state.next_beat):
            # the beats predicted at this frame (its next beat and period: never the tracker's later state,
            # which has heard the rest of the audio block)
            after = start + 0.35 * period
            first = float(state.next_beat) + period * max(0.0, np.ceil((after - float(state.next_beat)) / period))
            beats = first + period * np.arange(step_beats)
            return np.concatenate([[start], beats]), True
        return start + period * np.arange(step_beats + 1), False

    # ------------------------------------------------------------------------------------ the loop
    def push(self, samples: np.ndarray) -> list[LiveFrame]:
        """Audio (mono float32, any length) -> the frames it completes, each with its pose and status."""
        arrived = time.perf_counter()
        errors = self._apply_controls() if self._pending else []
        out = []
        for state in self.rhythm.push(np.asarray(samples, np.float32).reshape(-1)):
            self._rms.append(float(state.rms))
            self._onset.append(float(state.onset))
            f = int(state.index)
            while self.planner.due(f):
                knots, locked = self._knots(state)
                level, energy = self._music(knots[-1] - knots[0])
                self.planner.decide(f, knots, level, energy, locked)
            pose = self.planner.pose(f)
            latency = (time.perf_counter() - arrived) * 1000.0
            self.latency_ms.append(latency)
            status = {"tempo": round(float(state.tempo), 1), "locked": bool(state.locked), "latency_ms": round(latency, 2),
                      "style": self.style_label, "strength": self.strength, "mix": self.mix, "beat": bool(state.beat)}
            if errors:
                status["error"] = errors[-1]
                errors = []
            out.append(LiveFrame(f, f / FPS, pose, status))
            self.frames, self.last = f + 1, state
        return out

    def metadata(self) -> dict:
        """What the dance danced so far was made of, for its .json (as an offline dance's)."""
        from .. import __version__
        from ..api.dances import DANCE_FORMAT_VERSION

        p = self.planner
        latency = np.asarray(self.latency_ms) if self.latency_ms else np.zeros(1)
        return {
            "format_version": DANCE_FORMAT_VERSION,
            "choreo_version": __version__,
            "live": True,
            "style": self.style_label,
            "style_strength": self.strength,
            "spread": self.spread,
            "seed": self.seed,
            "attention": self.attention.round(6).tolist(),
            "model": getattr(self.model, "choreo_source", "?"),
            "model_family": "graph",
            "model_fingerprint": self.model.fingerprint,
            "fps": float(FPS),
            "frames": int(self.frames),
            "tempo_bpm": round(float(self.last.tempo), 2) if self.last is not None else float("nan"),
            "beats": [round(float(b), 3) for b in getattr(self.rhythm, "beats", [])],
            "latency_ms": {"p50": round(float(np.percentile(latency, 50)), 2), "p95": round(float(np.percentile(latency, 95)), 2)},
            "joins": [int(j) for j in p.joins if j < self.frames],
            "sources": p.provenance(),
        }
