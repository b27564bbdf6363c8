"""Style knowledge: fitting, sampling, files, mixing and style folders (numpy only, synthetic data).

The synthetic attention weights are what a multi-head style learner produces: per head a softmax over
10 prototypes of Gaussian logits, with correlated per-window variation; two styles favour different
prototypes.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from choreo.errors import StyleError
from choreo.styles import (
    STYLE_FORMAT_VERSION,
    Style,
    check_model,
    file_sha256,
    fit_style,
    from_log_ratio,
    list_styles,
    load_style,
    mix,
    parse_mix,
    resolve_style,
    to_log_ratio,
    user_style_dir,
)

H, P, D = 4, 10, 16
FINGERPRINT = "model-abc123"


def softmax(x: np.ndarray) -> np.ndarray:
    x = x - x.max(axis=-1, keepdims=True)
    e = np.exp(x)
    return e / e.sum(axis=-1, keepdims=True)


def synthetic_attention(n: int, style_seed: int, seed: int, temperature: float = 1.0) -> np.ndarray:
    """``(n, H, P)`` attention weights of one synthetic style (fixed by ``style_seed``)."""
    style_rng = np.random.default_rng(style_seed)
    centre = style_rng.normal(0.0, 1.5, (H, P))  # which prototypes the style favours
    factors = style_rng.normal(0.0, 0.5, (3, H, P))  # correlated ways the style varies
    rng = np.random.default_rng(seed)
    logits = centre + np.einsum("nk,khp->nhp", rng.normal(size=(n, 3)), factors) + rng.normal(0, 0.3, (n, H, P))
    return softmax(logits / temperature)


PROTOTYPE_VECTORS = np.random.default_rng(99).normal(size=(H, P, D))


def embed_from_attention(attention: np.ndarray) -> np.ndarray:
    """A stand-in for the model's mapping (paper eq. 1): mean over heads of attention-weighted prototypes."""
    return np.einsum("nhp,hpd->nd", attention, PROTOTYPE_VECTORS) / H


@pytest.fixture(scope="module")
def popping() -> Style:
    attention = synthetic_attention(400, style_seed=1, seed=10)
    return fit_style(attention, "popping", FINGERPRINT, embeddings=embed_from_attention(attention),
                     clips=[{"name": "pop1.npz", "sha256": "a" * 64}], description="sharp hits")


@pytest.fixture(scope="module")
def locking() -> Style:
    attention = synthetic_attention(300, style_seed=2, seed=20)
    return fit_style(attention, "locking", FINGERPRINT, embeddings=embed_from_attention(attention))


def assert_on_simplex(weights: np.ndarray) -> None:
    assert np.isfinite(weights).all()
    assert (weights > 0).all()
    np.testing.assert_allclose(weights.sum(axis=-1), 1.0, atol=1e-12)


def assert_positive_definite(cov: np.ndarray) -> None:
    np.testing.assert_allclose(cov, cov.T, atol=1e-14)
    assert np.linalg.eigvalsh(cov).min() > 0
    np.linalg.cholesky(cov)


# -- the log-ratio map ---------------------------------------------------------------------------------


def test_log_ratio_round_trip():
    attention = synthetic_attention(50, 1, 0)
    coords = to_log_ratio(attention)
    assert coords.shape == (50, H * (P - 1))
    np.testing.assert_allclose(from_log_ratio(coords, H, P), attention, rtol=1e-10, atol=1e-13)
    # any point of the log-ratio space is a valid attention, even far out
    assert_on_simplex(from_log_ratio(np.random.default_rng(0).normal(0, 20, (100, 36)), H, P))


def test_tiny_weights_are_clamped_not_infinite():
    attention = np.full((2, H, P), 1.0 / (P - 1))
    attention[:, :, 0] = 0.0  # an exactly-zero weight
    coords = to_log_ratio(attention)
    assert np.isfinite(coords).all()
    back = from_log_ratio(coords, H, P)
    assert_on_simplex(back)
    np.testing.assert_allclose(back, attention, atol=1e-5)


# -- fit -> sample -------------------------------------------------------------------------------------


def test_fit_shapes_and_metadata(popping):
    assert popping.mean.shape == (36,) and popping.cov.shape == (36, 36)
    assert popping.mean_attention.shape == (H, P) and popping.mean_embedding.shape == (D,)
    assert popping.n_windows == 400 and popping.heads == H and popping.prototypes == P
    assert_positive_definite(popping.cov)
    assert 0.0 <= popping.fit_info["shrinkage"] < 0.2  # many windows: little shrinkage


@pytest.mark.parametrize("n_samples", [2000, 40000])
def test_samples_approach_the_fitted_gaussian(popping, n_samples):
    samples = popping.sample(n_samples, np.random.default_rng(5))
    assert samples.shape == (n_samples, H, P)
    coords = to_log_ratio(samples)
    mean_error = np.linalg.norm(coords.mean(axis=0) - popping.mean) / np.sqrt(np.trace(popping.cov))
    cov_error = np.linalg.norm(np.cov(coords.T) - popping.cov) / np.linalg.norm(popping.cov)
    # Monte-Carlo errors shrink like 1/sqrt(n): bound them by a few standard errors
    assert mean_error < 4 / np.sqrt(n_samples)
    assert cov_error < 12 / np.sqrt(n_samples)
    # the samples' mean attention is the fitted windows' mean attention (logistic-normal data)
    assert np.abs(samples.mean(axis=0) - popping.mean_attention).max() < 0.02


def test_error_falls_with_more_samples(popping):
    errors = []
    for n in (500, 50000):
        coords = to_log_ratio(popping.sample(n, np.random.default_rng(11)))
        errors.append(np.linalg.norm(np.cov(coords.T) - popping.cov))
    assert errors[1] < errors[0] / 3


@pytest.mark.parametrize("spread", [0.5, 1.0, 3.0])
def test_every_sample_is_on_the_simplex(popping, spread):
    assert_on_simplex(popping.sample(5000, np.random.default_rng(1), spread=spread))


def test_spread_scales_the_standard_deviation(popping):
    # same noise, so each sample's offset from the centre scales exactly (small spreads: no weight clamped)
    narrow = to_log_ratio(popping.sample(2000, np.random.default_rng(3), spread=0.1)) - popping.mean
    wide = to_log_ratio(popping.sample(2000, np.random.default_rng(3), spread=0.4)) - popping.mean
    np.testing.assert_allclose(wide, 4.0 * narrow, rtol=1e-6, atol=1e-9)


def test_spread_zero_gives_the_mean(popping):
    samples = popping.sample(7, np.random.default_rng(0), spread=0.0)
    for sample in samples:
        np.testing.assert_allclose(sample, popping.mean_weights(), rtol=1e-12)
    np.testing.assert_allclose(to_log_ratio(popping.mean_weights()[None])[0], popping.mean, atol=1e-9)


def test_same_seed_same_samples_different_seed_different(popping):
    a = popping.sample(10, np.random.default_rng(42))
    b = popping.sample(10, np.random.default_rng(42))
    c = popping.sample(10, np.random.default_rng(43))
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-3
    np.testing.assert_array_equal(popping.sample(10, 42), a)  # a seed works too


def test_bad_sample_arguments(popping):
    with pytest.raises(StyleError, match="spread"):
        popping.sample(3, np.random.default_rng(0), spread=-1)
    with pytest.raises(StyleError, match="number of samples"):
        popping.sample(-2, np.random.default_rng(0))
    assert popping.sample(0, np.random.default_rng(0)).shape == (0, H, P)


def test_mean_embedding_is_the_embedding_of_the_mean_attention(popping):
    # eq. 1 is linear in the attention weights, so the two must agree
    np.testing.assert_allclose(popping.mean_embedding, embed_from_attention(popping.mean_attention[None])[0],
                               atol=1e-12)


def test_two_styles_fit_to_separate_gaussians(popping, locking):
    new_popping = synthetic_attention(200, style_seed=1, seed=77)
    new_locking = synthetic_attention(200, style_seed=2, seed=78)
    assert (popping.distance(new_popping) < locking.distance(new_popping)).all()
    assert (locking.distance(new_locking) < popping.distance(new_locking)).all()
    # and sampled dances' embeddings stay nearer their own style's embedding
    emb = embed_from_attention(popping.sample(500, np.random.default_rng(0)))
    own = np.linalg.norm(emb - popping.mean_embedding, axis=1)
    other = np.linalg.norm(emb - locking.mean_embedding, axis=1)
    assert (own < other).mean() > 0.99


# -- few or degenerate windows ---------------------------------------------------------------------------


@pytest.mark.parametrize("n_windows", [1, 2, 3])
def test_few_windows_give_a_positive_definite_covariance(n_windows):
    style = fit_style(synthetic_attention(n_windows, 1, 0), "few", FINGERPRINT)
    assert_positive_definite(style.cov)
    assert style.n_windows == n_windows
    assert_on_simplex(style.sample(1000, np.random.default_rng(0), spread=3.0))
    if n_windows >= 2:
        assert style.fit_info["shrinkage"] > 0.5  # OAS shrinks hard when there is little data


def test_identical_windows_still_give_a_valid_style():
    attention = np.repeat(synthetic_attention(1, 1, 0), 6, axis=0)
    style = fit_style(attention, "still", FINGERPRINT)
    assert_positive_definite(style.cov)
    samples = style.sample(200, np.random.default_rng(0))
    assert_on_simplex(samples)
    assert np.abs(samples - attention[0]).max() < 0.05  # a point style stays at its point


def test_peaked_attention_with_zeros_is_fitted():
    attention = synthetic_attention(30, 3, 0, temperature=0.02)  # nearly one-hot, many weights ~0
    assert attention.min() < 1e-30
    style = fit_style(attention, "peaked", FINGERPRINT)
    assert_positive_definite(style.cov)
    assert_on_simplex(style.sample(500, np.random.default_rng(0)))


@pytest.mark.parametrize(
    "attention, message",
    [
        (np.zeros((0, H, P)), "no windows"),
        (np.full((3, P), 0.1), "shape"),
        (np.where(np.arange(P) == 0, np.nan, 0.1) * np.ones((3, H, P)), "NaN"),
        (np.full((3, H, P), np.inf), "NaN or infinite"),
        (np.full((3, H, P), 0.2), "off the simplex"),
        (np.concatenate([np.full((3, H, 1), -0.1), np.full((3, H, P - 1), 1.1 / (P - 1))], axis=-1), "off the simplex"),
    ],
)
def test_bad_attention_is_refused(attention, message):
    with pytest.raises(StyleError, match=message):
        fit_style(attention, "bad", FINGERPRINT)


def test_bad_embeddings_and_shrinkage_are_refused():
    attention = synthetic_attention(5, 1, 0)
    with pytest.raises(StyleError, match="embeddings must have shape"):
        fit_style(attention, "x", FINGERPRINT, embeddings=np.zeros((4, D)))
    with pytest.raises(StyleError, match="shrinkage"):
        fit_style(attention, "x", FINGERPRINT, shrinkage=1.5)
    fixed = fit_style(attention, "x", FINGERPRINT, shrinkage=0.25)
    assert fixed.fit_info["shrinkage"] == 0.25


# -- files -----------------------------------------------------------------------------------------------


def test_save_load_round_trip_is_identical(popping, tmp_path):
    path = popping.save(tmp_path / "popping.json")
    loaded = Style.load(path)
    assert loaded.to_dict() == popping.to_dict()
    for key in ("mean", "cov", "mean_attention", "mean_embedding"):
        np.testing.assert_array_equal(getattr(loaded, key), getattr(popping, key))
    assert loaded.clips == [{"name": "pop1.npz", "sha256": "a" * 64}]
    assert loaded.description == "sharp hits" and loaded.format_version == STYLE_FORMAT_VERSION
    same_seed = [style.sample(5, np.random.default_rng(1)) for style in (loaded, popping)]
    np.testing.assert_array_equal(*same_seed)
    data = json.loads(path.read_text())
    assert data["format"] == "choreo-style" and data["model_fingerprint"] == FINGERPRINT and data["n_windows"] == 400


def test_save_refuses_to_overwrite(popping, tmp_path):
    path = popping.save(tmp_path / "p.json")
    with pytest.raises(Exception, match="already exists"):
        popping.save(path)
    popping.save(path, force=True)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp file left behind


def _write(tmp_path, text, name="style.json"):
    path = tmp_path / name
    path.write_text(text) if isinstance(text, str) else path.write_bytes(text)
    return path


def _corrupt(popping, **changes):
    data = popping.to_dict()
    for key, value in changes.items():
        if value is KeyError:
            del data[key]
        else:
            data[key] = value
    return json.dumps(data)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda s: json.dumps(s.to_dict())[:500], "malformed or truncated"),
        (lambda s: "", "empty style file"),
        (lambda s: b"\x80\x04\x95PK\x00\xff", "binary"),
        (lambda s: "[1, 2, 3]", "not a choreo style file"),
        (lambda s: json.dumps({"dims": {"layers": 3}}), "no 'format' field"),
        (lambda s: _corrupt(s, format="choreo-samples"), "format is 'choreo-samples'"),
        (lambda s: _corrupt(s, format_version=STYLE_FORMAT_VERSION + 1), "newer than this choreo"),
        (lambda s: _corrupt(s, format_version=0), "older than this choreo"),
        (lambda s: _corrupt(s, format_version="1"), "format_version"),
        (lambda s: _corrupt(s, cov=KeyError), "missing 'cov'"),
        (lambda s: _corrupt(s, mean=[0.0] * 35), "'mean' has shape"),
        (lambda s: _corrupt(s, mean="zeros"), "'mean' must be numbers"),
        (lambda s: _corrupt(s, cov=(-np.eye(36)).tolist()), "not positive definite"),
        (lambda s: _corrupt(s, cov=(np.eye(36) + np.triu(np.ones((36, 36)), 1)).tolist()), "not symmetric"),
        (lambda s: _corrupt(s, heads=4.5), "'heads'"),
        (lambda s: _corrupt(s, n_windows=0), "'n_windows'"),
        (lambda s: _corrupt(s, name=""), "'name'"),
        (lambda s: _corrupt(s, clips=[{"name": 3}]), "'clips'"),
        (lambda s: _corrupt(s, mean_attention=np.full((H, P), 0.5).tolist()), "simplex"),
    ],
)
def test_bad_style_files_fail_with_one_line_naming_the_file(popping, tmp_path, make, message):
    path = _write(tmp_path, make(popping))
    with pytest.raises(StyleError, match=message) as info:
        Style.load(path)
    text = str(info.value)
    assert text.startswith(str(path)) and "\n" not in text


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(StyleError, match="no such style file"):
        Style.load(tmp_path / "nope.json")
    with pytest.raises(StyleError, match="is a folder"):
        Style.load(tmp_path)


def test_style_of_another_model_is_refused(popping, tmp_path):
    path = popping.save(tmp_path / "popping.json")
    check_model(popping, FINGERPRINT)  # same model: fine
    with pytest.raises(StyleError, match="belongs to another model") as info:
        check_model(Style.load(path), "model-zzz999", path)
    assert str(info.value).startswith(str(path))
    with pytest.raises(StyleError, match="belongs to another model"):
        load_style(path, dirs=[], model_fingerprint="model-zzz999")
    assert load_style(path, dirs=[], model_fingerprint=FINGERPRINT).name == "popping"


# -- mixing --------------------------------------------------------------------------------------------


def test_mix_lies_between_the_styles(popping, locking):
    blend = mix([popping, locking], [7, 3])  # weights are normalised
    assert blend.name == "popping=0.7,locking=0.3"
    assert_positive_definite(blend.cov)
    np.testing.assert_allclose(blend.mean, 0.7 * popping.mean + 0.3 * locking.mean)
    gap = np.linalg.norm(popping.mean - locking.mean)
    np.testing.assert_allclose(np.linalg.norm(blend.mean - popping.mean), 0.3 * gap)
    np.testing.assert_allclose(np.linalg.norm(blend.mean - locking.mean), 0.7 * gap)
    np.testing.assert_allclose(blend.mean_attention, 0.7 * popping.mean_attention + 0.3 * locking.mean_attention)
    # its samples are nearer the heavier style, in attention and in embedding space
    samples = blend.sample(2000, np.random.default_rng(0))
    assert_on_simplex(samples)
    centre = samples.mean(axis=0)
    assert np.abs(centre - popping.mean_attention).sum() < np.abs(centre - locking.mean_attention).sum()
    emb = embed_from_attention(samples).mean(axis=0)
    assert np.linalg.norm(emb - popping.mean_embedding) < np.linalg.norm(emb - locking.mean_embedding)
    assert blend.n_windows == popping.n_windows + locking.n_windows


def test_mix_of_one_style_is_that_style(popping, locking):
    same = mix([popping, locking], [1.0, 0.0])
    np.testing.assert_allclose(same.mean, popping.mean)
    np.testing.assert_allclose(same.cov, popping.cov)
    assert same.n_windows == popping.n_windows


@pytest.mark.parametrize(
    "weights, message",
    [([0.5, -0.5], ">= 0"), ([0.0, 0.0], "sum to 0"), ([1.0], "2 styles but 1 weights"), ([np.nan, 1], "finite")],
)
def test_bad_mix_weights_are_refused(popping, locking, weights, message):
    with pytest.raises(StyleError, match=message):
        mix([popping, locking], weights)


def test_mix_refuses_styles_of_different_models(popping):
    other = fit_style(synthetic_attention(20, 2, 0), "other", "model-zzz999")
    with pytest.raises(StyleError, match="another model"):
        mix([popping, other], [0.5, 0.5])
    with pytest.raises(StyleError, match="no styles"):
        mix([], [])


def test_mixed_style_saves_and_loads(popping, locking, tmp_path):
    blend = mix([popping, locking], [0.5, 0.5], name="poplock")
    loaded = Style.load(blend.save(tmp_path / "poplock.json"))
    assert loaded.to_dict() == blend.to_dict() and loaded.name == "poplock"


@pytest.mark.parametrize(
    "text, expected",
    [
        ("popping=0.7,locking=0.3", [("popping", 0.7), ("locking", 0.3)]),
        (" popping = 2 , locking=1e-1 ", [("popping", 2.0), ("locking", 0.1)]),
        ("popping=1", [("popping", 1.0)]),
        ("popping=1,locking=0", [("popping", 1.0), ("locking", 0.0)]),
        ("styles/my=odd.json=0.5,locking=0.5", [("styles/my=odd.json", 0.5), ("locking", 0.5)]),
    ],
)
def test_parse_mix(text, expected):
    assert parse_mix(text) == expected


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty"),
        ("popping", "has no weight"),
        ("popping=0.7,,locking=0.3", "empty entry"),
        ("=0.5", "no style name"),
        ("popping=abc", "not a number"),
        ("popping=nan", "finite"),
        ("popping=-0.2,locking=1", "negative"),
        ("popping=0,locking=0", "sum to 0"),
        ("popping=0.5,popping=0.5", "given twice"),
    ],
)
def test_parse_mix_rejects(text, message):
    with pytest.raises(StyleError, match=message):
        parse_mix(text)


# -- style folders ---------------------------------------------------------------------------------------


def test_user_style_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("CHOREO_STYLE_DIR", str(tmp_path / "mine"))
    assert user_style_dir() == tmp_path / "mine"
    monkeypatch.delenv("CHOREO_STYLE_DIR")
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "cfg"))
    assert user_style_dir() == tmp_path / "cfg" / "choreo" / "styles"
    monkeypatch.delenv("XDG_CONFIG_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert user_style_dir() == tmp_path / "home" / ".config" / "choreo" / "styles"


@pytest.fixture()
def style_dirs(popping, locking, tmp_path):
    user, shipped = tmp_path / "user", tmp_path / "shipped"
    popping.save(user / "popping.json")
    locking.save(shipped / "locking.json")
    popping.save(shipped / "popping.json")  # shadowed by the user's
    (shipped / "registry.json").write_text(json.dumps({"models": []}))  # not a style: skipped
    (shipped / "broken.json").write_text('{"format": "choreo-st')  # a truncated style: listed, fails on load
    (user / ".popping.x.part.json").write_text("{}")  # a half-written temp file: skipped
    return [user, shipped, tmp_path / "missing"]


def test_list_styles(style_dirs):
    user, shipped, _ = style_dirs
    assert list_styles(style_dirs) == [
        ("broken", shipped / "broken.json"),
        ("locking", shipped / "locking.json"),
        ("popping", user / "popping.json"),
    ]
    assert list_styles([]) == []


def test_resolve_style(style_dirs, tmp_path):
    user, shipped, _ = style_dirs
    assert resolve_style("locking", style_dirs) == shipped / "locking.json"
    assert resolve_style("popping", style_dirs) == user / "popping.json"
    assert resolve_style(str(shipped / "popping.json"), style_dirs) == shipped / "popping.json"
    with pytest.raises(StyleError, match=r"unknown style 'krump' \(available: broken, locking, popping"):
        resolve_style("krump", style_dirs)
    with pytest.raises(StyleError, match="no styles found"):
        resolve_style("krump", [tmp_path / "empty"])
    with pytest.raises(StyleError, match="no such style file"):
        resolve_style(str(tmp_path / "gone.json"), style_dirs)
    with pytest.raises(StyleError, match="malformed or truncated"):
        load_style("broken", style_dirs)


def test_file_sha256(tmp_path):
    path = tmp_path / "clip.npz"
    path.write_bytes(b"hello")
    assert file_sha256(path) == "2cf24dba5fb0a30e26e83b2ac5b9e29e1b161e5c1fa7425e73043362938b9824"
    with pytest.raises(StyleError, match="cannot read"):
        file_sha256(tmp_path / "missing.npz")
