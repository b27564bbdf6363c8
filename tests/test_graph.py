"""The motion graph as one dancer (issue 19): a clean bank, one body, joins only where the dancer could
have gone, feet that hold, travel, quiet passages danced small, breaks held, repeated sections repeated,
and where every move came from. On real pack clips (popping, waltz) with a tiny encoder."""

from __future__ import annotations

import numpy as np
import pytest

from choreo.conditioning import MusicInput
from choreo.skeleton import bone_lengths
from choreo.skeleton.layout import BONES
from choreo.skeleton.layout import JOINT_INDEX as J

FPS = 30


def _music(seconds: float, bpm: float, rms=None, mfcc=None) -> MusicInput:
    """Features of a song with a beat: ``rms`` (T,) loudness per frame, ``mfcc`` (T, 20) timbre."""
    frames = int(seconds * FPS)
    features = np.zeros((frames, 36), np.float32)
    features[:, 33] = 0.1 if rms is None else rms
    if mfcc is not None:
        features[:, :20] = mfcc
    beats = np.arange(0.25, seconds, 60.0 / bpm)
    features[np.round(beats * FPS).astype(int).clip(0, frames - 1), 35] = 1.0  # onsets on the beats
    return MusicInput(features, beats)


def _style(graph, name: str) -> np.ndarray:
    return graph.move_embedding[graph.move_style == graph.bank.styles.index(name)].mean(0)


def _speed(poses: np.ndarray) -> np.ndarray:
    from choreo.skeleton import normalize

    centred, _ = normalize(poses)
    return np.linalg.norm(np.diff(centred, axis=0), axis=-1).mean(-1) * FPS


# ------------------------------------------------------------------------------------------- the bank
def test_glitches_are_repaired_and_calibration_poses_left_out(two_style_data):
    from choreo.generators.graph import clean

    clip = two_style_data.by_style["popping"][0]
    poses = clip.model_poses()[600:1200].copy()  # after the clip's opening T-pose
    broken = poses.copy()
    broken[100, J["RWrist"]] += [0.8, 0.5]  # a one-frame spike
    arms = [J[n] for n in ("RShoulder", "RElbow", "RWrist", "RHand")]
    mirrored = [J[n] for n in ("LShoulder", "LElbow", "LWrist", "LHand")]
    broken[300, arms + mirrored] = poses[300, mirrored + arms]  # a one-frame left/right swap of the arms
    fixed, count = clean.repair_glitches(broken)
    assert count >= 2
    assert np.abs(fixed[100, J["RWrist"]] - poses[100, J["RWrist"]]).max() < 0.1
    assert np.abs(fixed[300] - poses[300]).max() < 0.15
    assert np.abs(fixed[:90] - poses[:90]).max() < 1e-5  # the rest is untouched
    # a still intro and a held T-pose are not danced
    t_pose = poses[200].copy()
    for side in "RL":
        sign = -1 if side == "R" else 1
        shoulder = t_pose[J[f"{side}Shoulder"]]
        for k, joint in enumerate(("Elbow", "Wrist", "Hand")):
            t_pose[J[f"{side}{joint}"]] = shoulder + [sign * 0.35 * (k + 1), 0.0]
    with_t_pose = np.concatenate([poses[:150], np.repeat(t_pose[None], 60, 0), poses[150:]])
    usable = clean.usable_frames(with_t_pose)
    assert not usable[150:210].any() and usable[:100].mean() > 0.9 and usable[300:].mean() > 0.9
    with_intro = np.concatenate([np.repeat(poses[:1], 60, 0), poses])  # standing, waiting for the music
    usable = clean.usable_frames(with_intro)
    assert not usable[:50].any() and usable[100:].mean() > 0.9


def test_skipped_beat_grids_are_filled_at_the_fundamental_beat(shared_data):
    from choreo.generators.graph.build import fundamental_beats

    beats = np.load(shared_data / "coach-v1" / "locking" / "motorica-locking-d02.npz")["beat_times"]
    assert np.median(np.diff(beats)) > 1.0  # the source's grid skips every other beat (~1.17 s)
    grid = fundamental_beats(beats)
    assert 0.55 < np.median(np.diff(grid)) < 0.62
    assert np.abs(beats[:, None] - grid[None]).min(1).max() < 1e-4  # every beat of the source is kept
    steady = np.arange(0, 30, 0.5)
    np.testing.assert_allclose(fundamental_beats(steady), steady)  # a full grid stays as it is


def test_one_body_per_style_every_clip_retargeted_to_it(tiny_graph, two_style_data):
    from choreo.generators.graph import body
    from choreo.generators.graph.build import prepare_clip

    bank = tiny_graph.bank
    for k in range(bank.n_clips):  # a bone is never longer than the body's (foreshortened: shorter)
        ratio = np.linalg.norm(body.bone_vectors(bank.clip(k)), axis=-1) / bank.skeleton[bank.style_of[k]]
        assert ratio.max() <= body.MAX_RATIO + 0.01
    # each dancer's own proportions are gone: every bone's near-full length is the style's body's, in every clip
    for clip in two_style_data.clips:
        poses = clip.model_poses()[: clip.train_end]
        lengths = bank.skeleton[bank.styles.index(clip.style)]
        retargeted = prepare_clip(poses, clip.travel, clip.beat_times, lengths)[0]
        np.testing.assert_allclose(body.reference_lengths(retargeted), lengths, rtol=0.03)
        np.testing.assert_allclose(lengths, lengths[body.MIRROR_BONE])  # left and right alike: a mirrored move has the same body
    # the sources define their joints differently (Dance with Melody's thigh is far longer than Motorica's):
    # one body for both styles would deform one of them
    assert np.abs(bank.skeleton[0] / bank.skeleton[1] - 1).max() > 0.2


def test_bank_sources_name_the_clips_and_their_terms_from_the_manifest(tiny_graph, shared_data):
    import json

    manifest = {c["id"]: c["license"] for c in json.loads((shared_data / "coach-v1" / "manifest.json").read_text())["clips"]}
    for source in tiny_graph.bank.sources:
        clip_id = source["clip"].split("/")[-1]
        assert source["terms"] == manifest[clip_id] and source["start_s"] >= 0


# ------------------------------------------------------------------------------------------ the dance
@pytest.fixture(scope="module")
def popping_dance(tiny_graph):
    music = _music(60, 120)
    poses = tiny_graph.generate(music, _style(tiny_graph, "popping"), seed=0)
    return poses, dict(tiny_graph.last_plan), dict(tiny_graph.last_detail)


def test_joins_only_through_transitions_below_the_threshold(tiny_graph, popping_dance):
    _, plan, detail = popping_dance
    t = tiny_graph.transitions
    above = (t["entry"] >= 0) & (t["cost"] > tiny_graph.config.transition_threshold)
    # only a beat's 3 nearest entries of its own style may lie above the threshold (a small style's way on)
    entry_style = tiny_graph.bank.style_of[tiny_graph.beat_clip[np.maximum(t["entry"], 0) // 2]]
    exit_style = tiny_graph.bank.style_of[tiny_graph.beat_clip][:, None]
    assert np.all(entry_style[above] == np.broadcast_to(exit_style, above.shape)[above])
    assert above.sum(1).max() <= 3 and above.mean() < 0.1
    assert plan["cuts"] == 0 and len(plan["joins"]) > 10
    # every hand-over of the dance is a transition of the graph (or simply playing on)
    moves, mirrored = detail["moves"], detail["mirrored"]
    for step in range(1, len(moves)):
        exit_beat = tiny_graph.move_exit[moves[step - 1]]
        flip = int(mirrored[step]) ^ int(mirrored[step - 1])
        code = 2 * tiny_graph.move_first[moves[step]] + flip
        assert code in set(t["entry"][exit_beat].tolist())


def test_bones_keep_their_length_across_joins(tiny_graph, popping_dance):
    """One body: no bone is ever longer than the body's (a straight-line morph would stretch and shrink
    limbs through a join); the torso keeps its length across every join; and a join changes a bone's
    (foreshortened) length no faster than the moves themselves do."""
    from choreo.generators.graph import body

    poses, plan, detail = popping_dance
    ratio = np.linalg.norm(body.bone_vectors(poses), axis=-1) / tiny_graph.bank.skeleton[detail["body_style"]]
    assert ratio.max() <= body.MAX_RATIO + 5e-3  # (float16 bank)
    lengths = bone_lengths(poses)
    # the hand-overs below the compatibility threshold (a small style's few above it are its only way on)
    below = {int(a) for a, c in zip(detail["starts"], detail["join_cost"]) if c <= tiny_graph.config.transition_threshold}
    assert len(below) >= 0.5 * len(plan["joins"])  # (a tiny bank of 30 s a style: the full one, 95 %)
    joins = [j for j in plan["joins"] if 4 <= j < len(poses) - 4 and j in below]
    torso = [i for i, (a, b) in enumerate(BONES) if {a, b} == {J["Neck"], J["MidHip"]}]
    for j in joins:
        before, after = np.median(lengths[j - 3 : j, torso], 0), np.median(lengths[j : j + 3, torso], 0)
        assert np.abs(after / before - 1).max() < 0.1, j
    change = np.abs(lengths[1:] / lengths[:-1] - 1).max(1)
    at_join = np.zeros(len(change), bool)
    at_join[[j - 1 for j in joins]] = True
    assert np.percentile(change[at_join], 90) <= 1.5 * np.percentile(change[~at_join], 90)


def test_planted_feet_hold_and_the_dancer_travels_inside_the_stage(tiny_graph, popping_dance):
    poses, _, detail = popping_dance
    contacts = detail["contacts"] & (detail["amplitude"][:, None] > 0.2) & (detail["hold"][:, None] < 0.5)
    assert 0.1 < contacts.mean() < 0.95
    drift = []
    for side, ankle in enumerate((J["RAnkle"], J["LAnkle"])):
        edges = np.flatnonzero(np.diff(np.concatenate([[0], contacts[:, side].astype(np.int8), [0]])))
        for a, b in zip(edges[::2], edges[1::2]):
            if b - a >= 20:  # inside the run (past lock_feet's 8-frame fade in and out), the ankle stays put
                inner = poses[a + 8 : b - 8, ankle]
                drift.append(np.abs(inner - inner[0]).max())
    assert len(drift) > 5 and np.median(drift) < 0.02
    hip = poses[:, J["MidHip"], 0]
    assert np.abs(hip).max() <= tiny_graph.config.stage + 0.6  # the soft wall (plus the hips' own sway)


def test_same_seed_same_dance_and_the_metadata_of_a_dance(tiny_graph):
    music = _music(20, 110)
    a = tiny_graph.generate(music, _style(tiny_graph, "waltz"), seed=3)
    b = tiny_graph.generate(music, _style(tiny_graph, "waltz"), seed=3)
    np.testing.assert_array_equal(a, b)
    plan = tiny_graph.last_plan
    used = plan["sources"]
    assert used and {u["clip"] for u in used} <= set(tiny_graph.bank.names)
    assert 0.6 * 20 < sum(u["seconds"] for u in used) < 1.5 * 20  # the source seconds danced (re-timed to the song)


def test_quiet_passages_are_danced_smaller_and_a_break_is_held(tiny_graph):
    seconds = 48
    t = np.arange(seconds * FPS) / FPS
    rms = np.where((t // 8) % 2 == 0, 0.12, 0.015).astype(np.float32)  # loud and quiet, 8 s each
    rms[(t >= 34) & (t < 38)] = 1e-5  # and a 4-s break
    poses = tiny_graph.generate(_music(seconds, 120, rms=rms), _style(tiny_graph, "popping"), seed=1)
    speed = _speed(poses)
    frame = (np.arange(len(speed)) + 0.5) / FPS
    inner = lambda lo, hi: (frame >= lo + 1) & (frame < hi - 1)  # noqa: E731 - away from the 0.5-s fades
    loud = np.concatenate([speed[inner(a, a + 8)] for a in (0, 16)])
    quiet = np.concatenate([speed[inner(a, a + 8)] for a in (8, 24)])
    held = speed[inner(34, 38)]
    assert quiet.mean() < 0.7 * loud.mean()
    assert held.mean() < 0.25 * loud.mean()
    assert np.median(held) > 0.1  # a held dancer breathes, 5 cm/s (held dead still: 0.06, the feet's and hips' drift)


def test_a_repeated_section_gets_the_same_moves_and_structure_off_does_not(tiny_graph):
    rng = np.random.default_rng(0)
    seconds = 64
    frames = seconds * FPS
    # A B A C, 16 s each: a section's timbre changes every second; A's second time round is its first
    sections = {name: np.repeat(rng.normal(0, 20, (16, 20)), FPS, axis=0) for name in "ABC"}
    mfcc = np.concatenate([sections[name] for name in "ABAC"]) + rng.normal(0, 1, (frames, 20))
    music = _music(seconds, 120, mfcc=mfcc.astype(np.float32))
    tiny_graph.generate(music, _style(tiny_graph, "popping"), seed=2)
    detail = dict(tiny_graph.last_detail)
    assert tiny_graph.last_plan["structure"] is True and tiny_graph.last_plan["repeated_steps"] >= 8
    starts = detail["starts"] / FPS
    first = np.flatnonzero((starts >= 1) & (starts < 15))
    second = np.flatnonzero((starts >= 33) & (starts < 47))
    n = min(len(first), len(second))
    same = np.mean(detail["moves"][first[:n]] == detail["moves"][second[:n]])
    assert same > 0.8
    tiny_graph.generate(music, _style(tiny_graph, "popping"), seed=2, structure=False)
    off = dict(tiny_graph.last_detail)
    assert tiny_graph.last_plan["repeated_steps"] == 0
    assert np.mean(off["moves"][first[:n]] == off["moves"][second[:n]]) < 0.5


# ------------------------------------------------------------------------------- the CLI, the shipped model
def test_a_short_user_style_says_how_little_it_has_and_a_dance_names_its_sources(shared_data, tmp_path, monkeypatch):
    """fit-style from 10 s of a real clip warns (under 30 s of distinct moves), so does generate; the dance's
    .json lists the source clips it was made of, with seconds and terms, and they are the user's own."""
    import json

    from typer.testing import CliRunner

    from choreo.cli import app
    from choreo.motion_io import read_motion
    from choreo.skeleton import normalize
    from choreo.synth import example_song, write_wav

    monkeypatch.setenv("CHOREO_STYLE_DIR", str(tmp_path / "styles"))
    motion = read_motion(shared_data / "coach-v1" / "popping" / "motorica-popping-d02.npz")
    poses, _ = normalize(motion.poses)
    np.save(tmp_path / "mine.npy", np.nan_to_num(poses[900:1200]))  # 10 s of a real dance
    runner = CliRunner()
    r = runner.invoke(app, ["fit-style", str(tmp_path / "mine.npy"), "--name", "mine", "--out", str(tmp_path / "mine.json")])
    assert r.exit_code == 0, r.output
    assert "of distinct moves" in r.output and "warning: only" in r.output
    write_wav(tmp_path / "song.wav", example_song(seconds=12, bpm=110, sr=22050, seed=2), 22050)
    r = runner.invoke(app, ["generate", str(tmp_path / "song.wav"), "--style", str(tmp_path / "mine.json"), "--seed", "0",
                            "-o", str(tmp_path), "--structure", "off"])
    assert r.exit_code == 0, r.output
    assert "distinct moves" in r.output
    meta = json.loads(next(tmp_path.glob("song.*.json")).read_text())
    assert meta["structure"] is False and meta["style_seconds"] < 30
    used = {s["clip"]: s for s in meta["sources"]}
    assert "mine" in used and used["mine"]["terms"] == "the user's own clip"
    assert used["mine"]["seconds"] > 0.5 * sum(s["seconds"] for s in meta["sources"])
    manifest = {c["id"]: c["license"] for c in json.loads((shared_data / "coach-v1" / "manifest.json").read_text())["clips"]}
    for name, source in used.items():  # any move the bank lent: its terms are the pack's own
        assert name == "mine" or source["terms"] == manifest[name]
