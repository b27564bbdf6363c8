"""choreo.metrics and ``choreo evaluate`` on constructed dances with known answers, and on real windows."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from choreo import metrics as M

FPS = 30


# ------------------------------------------------------------------------------------------ synthetic dances
def rest_pose() -> np.ndarray:
    """A standing figure in model space (torso 1, y up): (21, 2)."""
    return np.array(
        [[0, 1.35], [0, 1.0], [-0.35, 0.95], [-0.45, 0.55], [-0.5, 0.15], [0.35, 0.95], [0.45, 0.55], [0.5, 0.15],
         [0, 0], [-0.2, 0], [-0.22, -0.9], [-0.24, -1.8], [0.2, 0], [0.22, -0.9], [0.24, -1.8], [-0.12, 1.4],
         [0.12, 1.4], [-0.52, 0.0], [0.52, 0.0], [-0.3, -1.9], [0.3, -1.9]]
    )  # fmt: skip


def stop_on_beats(beat_period: float, first_beat: float, seconds: float, seed: int = 0) -> np.ndarray:
    """Every joint swings x = a cos(pi (t - first_beat) / period) along its own direction: the speed
    |sin| drops to exactly 0 on every beat first_beat + k * period. -> (T, 21, 2)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(seconds * FPS))) / FPS
    direction = rng.normal(size=(21, 2))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    amplitude = rng.uniform(0.1, 0.4, size=(21, 1))
    swing = np.cos(np.pi * (t - first_beat) / beat_period)[:, None, None]
    return (rest_pose()[None] + swing * amplitude * direction[None]).astype(np.float32)


def beat_grid(period: float, first: float, seconds: float) -> np.ndarray:
    return np.arange(first, seconds, period)


# ------------------------------------------------------------------------------------------ beat alignment
def test_motion_beats_sit_on_the_slowdowns():
    dance = stop_on_beats(0.5, 0.2, 10.0)
    beats = M.motion_beats(dance)
    truth = beat_grid(0.5, 0.2, 10.0)
    inner = truth[(truth > 0.2) & (truth < 9.8)]
    assert len(beats) == pytest.approx(len(inner), abs=1)
    assert np.abs(beats[:, None] - inner[None]).min(axis=0).max() < 0.02  # every slow-down found, within 20 ms


def test_bas_is_one_on_the_beats_and_zero_half_a_beat_off():
    dance = stop_on_beats(0.5, 0.2, 20.0)
    beats = beat_grid(0.5, 0.2, 20.0)
    dance_beats = M.motion_beats(dance)
    assert M.beat_alignment(beats, dance_beats) > 0.9
    assert M.beat_alignment(beats + 0.25, dance_beats) < 0.01
    assert M.beat_alignment(beats, dance_beats, direction="dance_to_music") > 0.9
    report = M.beat_alignment_report(dance, beats, seed=0)
    assert report["own"] > 0.9
    assert report["shifted"] < 0.06  # every control beat is >= 1/4 beat (125 ms) from a slow-down
    assert report["gain"] > 15
    # The same dance against beats half a beat off: its own score is the control's level, gain < 1.
    off = M.beat_alignment_report(dance, beats + 0.25, seed=0)
    assert off["own"] < 0.01 and off["gain"] < 0.5


def test_bas_edge_cases():
    assert math.isnan(M.beat_alignment([], [1.0]))
    assert M.beat_alignment([1.0, 2.0], []) == 0.0
    assert M.beat_alignment([1.0], [1.05], sigma=0.05) == pytest.approx(math.exp(-0.5))
    with pytest.raises(ValueError):
        M.beat_alignment([1.0], [1.0], direction="sideways")
    # Music beats outside the dance's span do not count.
    dance = stop_on_beats(0.5, 0.2, 10.0)
    inside = M.beat_alignment_report(dance, beat_grid(0.5, 0.2, 10.0))
    longer = M.beat_alignment_report(dance, beat_grid(0.5, 0.2, 60.0))
    assert longer["own"] == pytest.approx(inside["own"]) and longer["n_music_beats"] == inside["n_music_beats"]


def test_frozen_and_flat_dances_have_no_noise_beats():
    rng = np.random.default_rng(1)
    frozen = np.repeat(rest_pose()[None], 300, axis=0) + rng.normal(scale=1e-6, size=(300, 21, 2))
    assert len(M.motion_beats(frozen)) == 0
    # A dance that freezes for 2 s in the middle: one beat for the freeze, none inside it.
    dance = stop_on_beats(0.5, 0.2, 10.0)
    dance[120:180] = dance[120]
    beats = M.motion_beats(dance)
    assert ((beats > 4.1) & (beats < 5.9)).sum() <= 1
    assert M.frozen_share(dance) == pytest.approx(59 / 299, abs=0.02)


# ------------------------------------------------------------------------------------------ tempo
@pytest.mark.parametrize("period", [0.4, 0.6, 0.75, 1.2])
def test_dominant_period_of_a_periodic_dance(period):
    dance = stop_on_beats(period, 0.1, 20.0)
    assert M.dominant_period(dance) == pytest.approx(period, rel=0.02)


def test_dominant_period_undefined_for_frozen_or_short():
    assert math.isnan(M.dominant_period(np.repeat(rest_pose()[None], 300, axis=0)))
    assert math.isnan(M.dominant_period(stop_on_beats(0.5, 0.1, 0.2)))


def test_tempo_following():
    assert M.tempo_following(1.0, 0.5) == (True, 2.0)
    assert M.tempo_following(0.25, 0.5)[0] and M.tempo_following(0.52, 0.5)[0]
    ok, ratio = M.tempo_following(0.77, 0.5)
    assert not ok and ratio == pytest.approx(1.54)
    assert not M.tempo_following(0.5 * 1.3, 0.5)[0]
    assert M.tempo_following(1.5, 0.5, multiples=(1, 3))[0]  # 3/4 music: a step per bar
    assert M.tempo_following(float("nan"), 0.5) == (False, pytest.approx(float("nan"), nan_ok=True))
    # A dance swinging on every beat at 100 BPM follows a 100 BPM (and a 50 BPM) beat, not 73 BPM.
    period = M.dominant_period(stop_on_beats(0.6, 0.0, 20.0))
    assert M.tempo_following(period, 0.6)[0] and M.tempo_following(period, 1.2)[0]
    assert not M.tempo_following(period, 60 / 73)[0]


# ------------------------------------------------------------------------------------------ style distance
def test_style_distance_in_pca_space_hand_computed():
    a = np.array([[-2.0, 0.0], [2.0, 0.0]])
    b = np.array([[0.0, 0.5], [0.0, -0.5]])
    pca = M.fit_pca(np.concatenate([a, b]), n_components=1)  # the x axis carries the variance
    assert abs(pca.components[0, 0]) == pytest.approx(1.0)
    assert M.style_distance(a, b, pca) == pytest.approx(2.0)  # |+-2 - 0|
    assert M.style_distance(a, a, pca) == pytest.approx(4.0)  # self pairs excluded
    # With every component kept, PCA is a rotation: distances are the plain Euclidean ones.
    a3 = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    b3 = np.array([[0.0, 4.0, 0.0]])
    pca3 = M.fit_pca(np.concatenate([a3, b3]), n_components=3)
    assert M.style_distance(a3, b3, pca3) == pytest.approx((4.0 + 5.0) / 2)
    assert M.style_distance(a3, a3, pca3) == pytest.approx(3.0)


# ------------------------------------------------------------------------------------------ realism
def test_kinetic_features_of_constant_velocity():
    t = np.arange(60)[:, None] / FPS
    poses = np.repeat(rest_pose()[None], 60, axis=0)
    poses[:, :, 0] += 1.0 * t  # 1 unit/s right
    poses[:, :, 1] += 2.0 * t  # 2 units/s up
    feats = M.kinetic_features(poses).reshape(21, 3)
    np.testing.assert_allclose(feats[:, 0], 1.0, rtol=1e-6)
    np.testing.assert_allclose(feats[:, 1], 4.0, rtol=1e-6)
    np.testing.assert_allclose(feats[:, 2], 0.0, atol=1e-6)


def test_frechet_distance_is_zero_for_a_set_with_itself_and_grows_with_a_shift():
    rng = np.random.default_rng(0)
    real = rng.normal(size=(300, 8)) * rng.uniform(0.5, 3, size=8) + rng.normal(size=8)
    assert M.frechet_distance(real, real) < 1e-6
    stats = M.FeatureStats.of(real)
    distances = [M.frechet_distance(real + delta * stats.std, real) for delta in (0.1, 0.5, 1.0)]
    assert distances[0] < distances[1] < distances[2]
    # A shift of delta standard deviations in every feature adds 8 delta^2 (same covariance).
    assert distances[2] == pytest.approx(8.0, rel=1e-3)
    # Same value as the textbook formula with scipy's sqrtm on a well-conditioned case.
    from scipy import linalg

    other = rng.normal(size=(200, 8)) * 1.3
    za, zb = stats.apply(other), stats.apply(real)
    ca, cb = np.cov(za, rowvar=False), np.cov(zb, rowvar=False)
    textbook = np.sum((za.mean(0) - zb.mean(0)) ** 2) + np.trace(ca + cb - 2 * linalg.sqrtm(ca @ cb).real)
    assert M.frechet_distance(other, real) == pytest.approx(textbook, rel=1e-4)
    # Small sets stay defined.
    assert np.isfinite(M.frechet_distance(other[:1], real)) and np.isfinite(M.frechet_distance(other[:3], real[:2]))


def test_diversity_bone_stability_jitter():
    assert M.diversity(np.array([[0.0, 0.0], [3.0, 4.0], [0.0, 0.0]])) == pytest.approx((5 + 0 + 5) / 3)
    # A rigid figure turning in the image plane: bones keep their length.
    angle = np.linspace(0, 1.0, 90)
    rot = np.stack([np.stack([np.cos(angle), -np.sin(angle)], -1), np.stack([np.sin(angle), np.cos(angle)], -1)], -2)
    rigid = np.einsum("tij,kj->tki", rot, rest_pose())
    assert M.bone_length_stability(rigid) < 1e-6
    stretched = rigid * (1 + 0.1 * np.sin(np.arange(90) / 5))[:, None, None]
    assert M.bone_length_stability(stretched) == pytest.approx(np.std(1 + 0.1 * np.sin(np.arange(90) / 5)) / np.mean(1 + 0.1 * np.sin(np.arange(90) / 5)), rel=1e-3)
    smooth = stop_on_beats(0.5, 0.0, 5.0)
    shaky = smooth + np.random.default_rng(0).normal(scale=0.01, size=smooth.shape)
    assert M.jitter(shaky) > 5 * M.jitter(smooth)
    assert M.frozen_share(smooth) < 0.1 and M.frozen_share(np.repeat(rest_pose()[None], 50, 0)) == 1.0


def test_evaluate_dances_with_reference():
    dances = [stop_on_beats(0.5, 0.2, 8.0, seed=s) for s in range(3)]
    beats = [beat_grid(0.5, 0.2, 8.0)] * 3
    reference = [stop_on_beats(0.5, 0.0, 16.0, seed=10 + s) for s in range(4)]
    result = M.evaluate_dances(dances, beats, reference=reference)
    assert len(result["dances"]) == 3
    assert result["summary"]["bas_gain"] > 10 and result["summary"]["tempo_ok_share"] == 1.0
    assert result["summary"]["fid_k"] >= 0 and "fid_k_real_vs_real" in result["reference"]
    json.dumps(result)  # plain numbers only
    nothing = M.evaluate_dances(dances)  # no music: no rhythm numbers, the rest still there
    assert "bas_own" not in nothing["dances"][0] and nothing["dances"][0]["jitter"] > 0


# ------------------------------------------------------------------------------------------ style classifier
def synthetic_style(kind: str, rng: np.random.Generator, seconds: float = 4.0) -> np.ndarray:
    """'slow': big arm swings near 0.5 Hz; 'fast': small, quick arm and knee moves near 2.5 Hz."""
    t = np.arange(int(seconds * FPS)) / FPS
    freq, amp = (rng.uniform(0.4, 0.7), rng.uniform(0.3, 0.5)) if kind == "slow" else (rng.uniform(2.0, 3.0), rng.uniform(0.05, 0.15))
    poses = np.repeat(rest_pose()[None], len(t), axis=0)
    for joint in (3, 4, 6, 7, 17, 18, 10, 13):
        phase = rng.uniform(0, 2 * np.pi)
        poses[:, joint, 0] += amp * np.sin(2 * np.pi * freq * t + phase)
        poses[:, joint, 1] += 0.5 * amp * np.cos(2 * np.pi * freq * t + phase)
    return poses + rng.normal(scale=0.003, size=poses.shape)


def test_classifier_separates_two_synthetic_styles_and_round_trips():
    rng = np.random.default_rng(0)
    train = [synthetic_style(k, rng) for k in ("slow", "fast") for _ in range(15)]
    labels = [k for k in ("slow", "fast") for _ in range(15)]
    test = [synthetic_style(k, rng) for k in ("slow", "fast") for _ in range(10)]
    test_labels = [k for k in ("slow", "fast") for _ in range(10)]
    clf = M.StyleClassifier().fit(train, labels)
    accuracy = clf.accuracy_per_style(test, test_labels)
    assert accuracy["slow"] >= 0.9 and accuracy["fast"] >= 0.9
    restored = M.StyleClassifier.from_dict(json.loads(json.dumps(clf.to_dict())))
    np.testing.assert_allclose(restored.predict_proba(test), clf.predict_proba(test), atol=1e-9)
    # A long dance is scored window by window.
    long_dance = np.concatenate([synthetic_style("fast", rng) for _ in range(3)])
    assert clf.predict([long_dance]) == ["fast"]
    with pytest.raises(ValueError):
        M.StyleClassifier.from_dict({"format": "something else"})


def _real_windows(shared_data, clip_ids):
    """Model-space (T, 21, 2) windows of pack clips: 4 s windows from each clip's train split (first 80 %,
    hop 2 s) and from its held-out split (last 20 %, no overlap), the project's split."""
    motion_io = pytest.importorskip("choreo.motion_io")
    from choreo.skeleton import normalize

    train, test = [], []
    for clip_id, style in clip_ids:
        poses, _ = normalize(motion_io.read_motion(shared_data / "coach-v1" / style / f"{clip_id}.npz").poses)
        cut = int(round(0.8 * len(poses)))
        train += [(w, style) for w in M.split_windows(poses[:cut], 4.0, 2.0)]
        test += [(w, style) for w in M.split_windows(poses[cut:], 4.0, 4.0)]
    return train, test


@pytest.mark.shared
def test_classifier_separates_real_waltz_and_popping(shared_data):
    clips = [("motorica-popping-d01", "popping"), ("motorica-popping-d02", "popping")]
    clips += [(f"dwm-waltz-{n:02d}", "waltz") for n in (1, 4, 8, 12, 21, 26)]
    train, test = _real_windows(shared_data, clips)
    clf = M.StyleClassifier().fit([w for w, _ in train], [s for _, s in train])
    accuracy = clf.accuracy_per_style([w for w, _ in test], [s for _, s in test])
    assert accuracy["popping"] >= 0.8 and accuracy["waltz"] >= 0.8, accuracy  # chance: 0.5


@pytest.mark.shared
def test_bas_control_on_real_mocap_with_beats(shared_data):
    """Motorica locking was danced to its music: its slow-downs beat the shifted control clearly."""
    data = np.load(shared_data / "coach-v1" / "locking" / "motorica-locking-d02.npz")
    poses = data["keypoints"][..., :2]
    report = M.beat_alignment_report(poses, data["beat_times"])
    assert report["gain"] > 1.3, report


# ------------------------------------------------------------------------------------------ the CLI
runner = CliRunner()


def click_track(path, beats: np.ndarray, seconds: float, sr: int = 22050) -> None:
    import soundfile as sf

    audio = np.zeros(int(seconds * sr), np.float32)
    click = (np.sin(2 * np.pi * 1500 * np.arange(int(0.03 * sr)) / sr) * np.exp(-np.arange(int(0.03 * sr)) / (0.005 * sr))).astype(np.float32)
    for b in beats:
        start = int(round(b * sr))
        audio[start : start + len(click)] += 0.8 * click[: len(audio) - start]
    sf.write(path, audio, sr)


@pytest.fixture(scope="module")
def dance_and_music(tmp_path_factory):
    folder = tmp_path_factory.mktemp("evaluate")
    beats = beat_grid(0.5, 0.5, 12.0)
    np.save(folder / "dance.npy", stop_on_beats(0.5, 0.5, 12.0))
    click_track(folder / "clicks.wav", beats, 12.0)
    (folder / "dance.json").write_text(json.dumps({"song": "clicks.wav"}))  # relative to the sidecar
    return folder


def test_cli_evaluate_table_and_json(dance_and_music):
    folder = dance_and_music
    result = runner.invoke(app(), ["evaluate", str(folder / "dance.npy"), "--json", str(folder / "scores.json")])
    assert result.exit_code == 0, result.output
    assert "gain" in result.output and "dance " in result.output and "all 1" in result.output
    scores = json.loads((folder / "scores.json").read_text())
    row = scores["dances"][0]
    assert row["bas_own"] > 0.7 and row["bas_gain"] > 5, row
    assert row["tempo_ok"] is True and 110 < 60 / row["beat_period_s"] < 130
    # An existing --json is refused without --force; --quiet prints nothing.
    again = runner.invoke(app(), ["evaluate", str(folder / "dance.npy"), "--json", str(folder / "scores.json")])
    assert again.exit_code == 1 and "already exists" in again.output
    quiet = runner.invoke(app(), ["evaluate", str(folder / "dance.npy"), "-M", str(folder / "clicks.wav"), "--quiet"])
    assert quiet.exit_code == 0 and quiet.output.strip() == ""


def test_cli_evaluate_bad_inputs_one_line_errors_and_batch_goes_on(dance_and_music, tmp_path):
    folder = dance_and_music
    np.save(tmp_path / "wrong.npy", np.zeros((100, 17, 2)))
    (tmp_path / "noise.npy").write_bytes(b"not numpy")
    out_json = tmp_path / "partial.json"
    result = runner.invoke(app(), [
        "evaluate", str(folder / "dance.npy"), str(tmp_path / "wrong.npy"), str(tmp_path / "noise.npy"),
        str(tmp_path / "missing.npy"), "--json", str(out_json),
    ])  # fmt: skip
    assert result.exit_code == 1
    assert "Traceback" not in result.output and "3 of 4 dance(s) failed" in result.output
    assert "21-joint layout" in result.output and "not found" in result.output  # 17 joints: read as COCO, no torso
    assert len(json.loads(out_json.read_text())["dances"]) == 1  # the good dance is still scored
    mismatch = runner.invoke(app(), ["evaluate", str(folder / "dance.npy"), str(folder / "dance.npy"),
                                     "-M", str(folder / "clicks.wav"), "-M", str(folder / "clicks.wav"), "-M", str(folder / "clicks.wav")])  # fmt: skip
    assert mismatch.exit_code == 1 and "--music" in mismatch.output
    bad_music = runner.invoke(app(), ["evaluate", str(folder / "dance.npy"), "-M", str(tmp_path / "noise.npy")])
    assert bad_music.exit_code == 1 and "Traceback" not in bad_music.output


def app():
    from choreo.cli import app as choreo_app

    return choreo_app


# ------------------------------------------------------------------------------------------ beat-folded speed
def test_beat_phase_on_an_uneven_grid():
    beats = np.array([1.0, 2.0, 4.0])
    phase = M.beat_phase(np.array([0.5, 1.0, 1.5, 3.0, 3.999, 4.0, 5.0]), beats)
    assert np.isnan(phase[0]) and np.isnan(phase[5]) and np.isnan(phase[6])  # before the first, from the last beat
    assert phase[1:5] == pytest.approx([0.0, 0.5, 0.5, 0.9995])
    assert np.isnan(M.beat_phase(np.array([1.0]), np.array([0.5]))).all()  # one beat: no grid


def test_speed_swing_of_a_dance_that_stops_on_every_beat():
    """Speed |sin(pi phase)|: bins 0 and 11 hold 0.130 of the peak, bins 5 and 6 0.989, the mean is 2/pi,
    so the swing is (0.989 - 0.130) / 0.637 = 1.35 (a beat period of 0.53 s spreads the frames over the phases)."""
    dance = stop_on_beats(0.53, 0.2, 60.0)
    beats = beat_grid(0.53, 0.2, 60.0)
    folded = M.folded_speed(dance, beats)
    assert folded.shape == (12,) and np.argmin(folded) in (0, 11) and np.argmax(folded) in (5, 6)
    assert M.speed_swing(dance, beats) == pytest.approx(1.349, abs=0.03)
    # the same dance on a grid half a beat off: still a swing (folding finds the pulse wherever it sits)
    assert M.speed_swing(dance, beats + 0.265) == pytest.approx(1.349, abs=0.03)


def test_speed_swing_of_an_even_speed_and_undefined_cases():
    t = np.arange(600) / FPS
    dance = np.repeat(rest_pose()[None], 600, axis=0)
    dance[:, :, 0] += 0.7 * t[:, None]  # constant speed 0.7: every phase alike
    beats = beat_grid(0.47, 0.1, 20.0)
    assert M.folded_speed(dance, beats) == pytest.approx(np.full(12, 0.7), rel=1e-6)
    assert M.speed_swing(dance, beats) == pytest.approx(0.0, abs=1e-6)
    assert np.isnan(M.speed_swing(np.repeat(rest_pose()[None], 600, axis=0), beats))  # a still dance
    assert np.isnan(M.speed_swing(dance, np.array([1.0])))  # no beat grid


# ------------------------------------------------------------------------------------------ novelty
def test_nearest_distances_match_brute_force():
    rng = np.random.default_rng(3)
    q, r = rng.normal(size=(37, 5)), rng.normal(size=(101, 5))
    brute = np.sqrt(((q[:, None] - r[None]) ** 2).sum(-1)).min(axis=1)
    assert M.nearest_distances(q, r, batch=8) == pytest.approx(brute, abs=1e-9)
    assert M.nearest_distances(np.zeros((0, 5)), r).shape == (0,)


def test_novelty_features_drop_the_position_and_measure_rms():
    dance = stop_on_beats(0.5, 0.0, 6.0)
    feats = M.novelty_features([dance])
    assert feats.shape == (3, 30 * 21 * 2)  # 6 s -> three 2-s windows, every 2nd frame
    moved = M.novelty_features([dance + np.array([3.0, -1.0])])
    assert moved == pytest.approx(feats, abs=1e-5)  # where the dancer stands does not count
    # one joint 0.42 further from the others in every frame: RMS distance 0.42 / sqrt(42) per coordinate
    shifted = dance.copy()
    shifted[:, 0, 0] += 0.42
    distance = np.linalg.norm(M.novelty_features([shifted])[0] - feats[0])
    assert distance == pytest.approx(0.42 * np.sqrt(1 - 1 / 21) / np.sqrt(42), rel=1e-3)
    assert M.novelty_features([dance[:59]]).shape[0] == 0  # shorter than a window


def test_novelty_ratio_tells_replays_from_new_dances():
    rng = np.random.default_rng(0)
    train = [stop_on_beats(rng.uniform(0.4, 0.7), rng.uniform(0, 1), 8.0, seed=s) for s in range(30)]
    held_out = [stop_on_beats(rng.uniform(0.4, 0.7), rng.uniform(0, 1), 8.0, seed=100 + s) for s in range(10)]
    train_feats = M.novelty_features(train, hop_s=1 / 6)
    real_feats = M.novelty_features(held_out)
    replays = M.novelty_features([t[30:150] for t in train[:10]])  # training windows, a second in: 2 each
    fresh = M.novelty_features([stop_on_beats(rng.uniform(0.4, 0.7), rng.uniform(0, 1), 8.0, seed=200 + s) for s in range(10)])
    replay = M.novelty_ratio(replays, real_feats, train_feats)
    new = M.novelty_ratio(fresh, real_feats, train_feats)
    assert replay["ratio"] < 0.1 and replay["windows"] == 20
    assert 0.6 < new["ratio"] < 1.6
    assert np.isnan(M.novelty_ratio(np.zeros((0, 5)), real_feats, train_feats)["ratio"])


def test_pca_explained_variance_ratio():
    x = np.array([[-3.0, 0.0], [3.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    pca = M.fit_pca(x, n_components=1)
    assert pca.explained_variance_ratio == pytest.approx([18 / 20])


def test_cut_windows_is_the_one_cutter():
    dance = np.arange(10)[:, None, None] * np.ones((1, 21, 2))
    assert [w[0, 0, 0] for w in M.cut_windows(dance, 4)] == [0, 4]  # the tail that does not fill a window is dropped
    assert [w[0, 0, 0] for w in M.cut_windows(dance, 4, 3)] == [0, 3, 6]
    assert len(M.cut_windows(dance, 10)) == 1 and len(M.cut_windows(dance, 11)) == 1  # short: itself...
    assert M.cut_windows(dance, 11, keep_short=False) == []  # ...or nothing
    assert [len(w) for w in M.split_windows(dance, 0.2, fps=20)] == [4, 4]  # seconds -> frames
