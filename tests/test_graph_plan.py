"""The motion graph's plan as a choreographer would have it: a chorus that comes back is danced the same,
music made of one loop is not danced as one phrase looped, and no move is looped on its own."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from choreo.generators.graph.plan import repeated_sections

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "song.wav"


def _sections(names: str, steps: int = 8, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    timbre = {name: rng.normal(size=(steps, 6)) for name in sorted(set(names))}
    return np.concatenate([timbre[n] for n in names]) + rng.normal(0, 0.01, (steps * len(names), 6))


def _danced(copy: dict[int, int], n: int) -> np.ndarray:
    """Per step: the step whose moves it dances (itself, or the original it copies, through copies of copies)."""
    out = []
    for i in range(n):
        while i in copy:
            i = copy[i]
        out.append(i)
    return np.array(out)


def test_a_chorus_that_comes_back_is_danced_the_same_each_time():
    music = _sections("BABACA")  # verse, chorus, verse, chorus, bridge, chorus: 8 steps each
    danced = _danced(repeated_sections(music), len(music))
    chorus = [danced[8 * k : 8 * k + 8] for k in (1, 3, 5)]
    assert np.array_equal(chorus[0], np.arange(8, 16))  # the first time: its own moves
    assert all(np.array_equal(c, chorus[0]) for c in chorus[1:])  # the second and third time: the same
    assert np.array_equal(danced[16:24], np.arange(0, 8))  # and the verse's return the verse's
    assert np.array_equal(danced[32:40], np.arange(32, 40))  # the bridge is new


def test_music_of_one_loop_is_a_phrase_and_its_repeat_then_new_moves():
    music = _sections("A" * 6)  # one 8-step loop for 48 steps (a 4-on-the-floor track)
    copy = repeated_sections(music)
    danced = _danced(copy, len(music))
    assert copy, "a repeated phrase is still danced again"
    for i in range(len(music)):  # no step's moves more than twice within 24 steps
        near = np.abs(np.arange(len(music)) - i) <= 24
        assert np.sum(danced[near] == danced[i]) <= 2, (i, danced.tolist())
    assert len(set(danced.tolist())) >= 24  # at least half the song danced anew, not one phrase looped


@pytest.fixture(scope="module")
def model():
    from choreo import api

    return api.load_model("default")


def test_no_move_is_looped_on_its_own(model):
    """A move handing over to itself (or its mirror image) plays at most three times in a row, and no move
    (outside a repeated section) is danced more than four times in 8 steps: the bundled example song (a
    loop-built track) for three styles and two seeds each. Before: up to 5 in a row here, and on held-out
    songs a clip's two moves played on and joined back to their start 8 times in 8 steps."""
    from choreo import api

    longest, repeats, joins, crowded = 1, 0, 0, 0
    for style in ("rumba", "hiphop", "anime"):
        for seed in (0, 1):
            api.generate(str(EXAMPLE), style, model=model, seed=seed)
            detail = model.with_style(api.load_style(style, model=model)).last_detail
            moves, kinds, copies = detail["moves"], detail["kinds"], set(detail["repeats"])
            run = 1
            for t in range(1, len(moves)):
                again = moves[t] == moves[t - 1] and kinds[t - 1] != "on"
                run = run + 1 if again else 1
                longest, repeats, joins = max(longest, run), repeats + again, joins + (kinds[t - 1] != "on")
            for t in range(len(moves)):
                window = [moves[k] for k in range(t, min(len(moves), t + 8)) if k not in copies]
                crowded = max(crowded, max((window.count(m) for m in set(window)), default=0))
    assert longest <= 3, longest
    assert repeats <= 0.1 * joins, (repeats, joins)
    assert crowded <= 4, crowded


def test_recurring_steps_counts_a_loop_and_not_a_new_dance():
    """The loop measure of evaluate_motion: a 2-beat move looped comes back in each of the next 8 steps; a
    dance whose every step is new comes back in none; two moves taking turns, in 4 of the next 8."""
    from choreo.metrics.naturalness import recurring_steps
    from choreo.skeleton import JOINT_INDEX

    fps, beat = 30, 0.5  # 120 BPM: a 2-beat step is 30 frames
    t = np.arange(40 * fps) / fps
    step = (t // (2 * beat)).astype(int)
    rng = np.random.default_rng(0)
    rest = rng.normal(0, 0.5, (21, 2))
    rest[JOINT_INDEX["Neck"]], rest[JOINT_INDEX["MidHip"]] = (0, 1), (0, 0)
    shapes = rng.normal(0, 0.4, (step.max() + 1, 21, 2))  # every step's own way of moving
    beats = np.arange(0, 40, beat)
    phase = np.sin(np.pi * (t % (2 * beat)) / (2 * beat))[:, None, None]  # out and back within a step

    def dance(shape_of_step):
        poses = rest[None] + phase * shapes[shape_of_step]
        poses[:, JOINT_INDEX["MidHip"]] = 0.0
        return poses

    assert recurring_steps(dance(np.zeros_like(step)), beats) == pytest.approx(8.0)  # one move, looped
    assert recurring_steps(dance(step), beats) < 0.2  # a new move every step
    assert recurring_steps(dance(step % 2), beats) == pytest.approx(4.0, abs=0.3)  # two moves taking turns
