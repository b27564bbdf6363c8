"""A two-sample test of naturalness: can a classifier tell generated windows from real ones?

Windows of RE-CENTRED dances (:func:`choreo.metrics.naturalness.recentred`), described by the style
classifier's window features, and a class-balanced L2 logistic regression cross-validated over dance
groups (:func:`two_sample_accuracy`); 0.5 = indistinguishable. Re-exported by
:mod:`choreo.metrics.naturalness`, whose measures it completes.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from ..constants import FPS
from .classifier import window_features
from .motion import cut_windows
from .naturalness import recentred

def _window_matrix(dances: Sequence[np.ndarray], size: int, hop: int, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """window_features of every ``size``-frame window (re-centred dances), and the dance index of each."""
    rows, owner = [], []
    for k, dance in enumerate(dances):
        if len(dance) < size:
            continue
        for window in cut_windows(recentred(dance, fps), size, hop, keep_short=False):
            rows.append(window_features(window, fps))
            owner.append(k)
    width = len(rows[0]) if rows else 0
    return (np.stack(rows) if rows else np.zeros((0, width))), np.asarray(owner, np.int64)


def _fit_logistic(x: np.ndarray, y: np.ndarray, l2: float) -> np.ndarray:
    """Class-balanced L2 logistic regression (L-BFGS from zero weights: deterministic). -> (F + 1,)."""
    from scipy.optimize import minimize

    weights = np.where(y == 1, 0.5 / max(1, (y == 1).sum()), 0.5 / max(1, (y == 0).sum()))
    xb = np.hstack([x, np.ones((len(x), 1))])

    def loss(w: np.ndarray) -> tuple[float, np.ndarray]:
        z = xb @ w
        signed = np.where(y == 1, z, -z)  # log(1 + exp(-signed)), stably
        value = np.sum(weights * np.logaddexp(0.0, -signed)) + 0.5 * l2 * np.sum(w[:-1] ** 2)
        prob = 0.5 * (1 + np.tanh(0.5 * z))  # sigmoid
        grad = xb.T @ (weights * (prob - y)) + l2 * np.concatenate([w[:-1], [0.0]])
        return float(value), grad

    result = minimize(loss, np.zeros(xb.shape[1]), jac=True, method="L-BFGS-B", options={"maxiter": 500})
    return result.x


def _deal_folds(group_classes: dict, folds: int, rng: np.random.Generator) -> dict:
    """Each group's fold: the groups holding only generated, only real, and both classes are dealt round
    robin separately (each kind in a seeded random order), so every fold gets its share of each kind."""
    fold, start = {}, 0
    for kind in (frozenset({1}), frozenset({0}), frozenset({0, 1})):
        names = sorted((g for g, c in group_classes.items() if c == kind), key=str)
        for i, k in enumerate(rng.permutation(len(names))):
            fold[names[k]] = (start + i) % folds
        start += len(names)
    return fold


def _split_for_groups(dances: Sequence[np.ndarray], groups: Sequence, parts: int, size: int) -> tuple[list, list]:
    """Too few groups for the folds: each dance cut into up to ``parts`` contiguous pieces of at least one
    window each, every piece a group of its own. -> (pieces, their group labels)."""
    out, labels = [], []
    for dance, group in zip(dances, groups):
        n = max(1, min(parts, len(dance) // size))
        bounds = np.linspace(0, len(dance), n + 1).astype(int)
        for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
            out.append(dance[a:b])
            labels.append((group, i))
    return out, labels


def two_sample_accuracy(generated_dances: Sequence[np.ndarray], real_dances: Sequence[np.ndarray], fps: float = FPS,
                        window_s: float = 1.0, hop_s: Optional[float] = None, folds: int = 5, l2: float = 5.0,
                        seed: int = 0, groups: Optional[tuple[Sequence, Sequence]] = None,
                        details: Optional[dict] = None) -> float:  # fmt: skip
    """Can a classifier tell generated dance from real? Balanced accuracy of a grouped cross-validated
    two-sample test: 0.5 = indistinguishable, 1 = always told apart. RE-CENTRED view.

    Every dance (T, 21, 2) is re-centred (:func:`recentred`), cut into ``window_s`` windows (1 s, hop
    ``hop_s``, default no overlap), and each window described by :func:`choreo.metrics.window_features`
    (pose, speed, acceleration, speed spectrum and bone-direction statistics), z-scored on the training
    folds. A class-balanced L2 logistic regression (``l2`` on the standardised weights; L-BFGS from zero:
    deterministic) is trained on ``folds - 1`` folds and predicts the last. ``l2`` = 5 is a strong prior
    (the class-balanced loss weighs 1 in all), chosen so that real against real is near chance. Measured
    with benchmarks/evaluate_motion.py's grouping (graph-v1, 8 held-out songs x 2 seeds), at l2 = 0.05 /
    1 / 5: popping's train split vs its held-out split 0.57 / 0.57 / 0.50, generated vs held-out 0.67 /
    0.65 / 0.63; waltz 0.83 / 0.79 / 0.78 and 0.96 / 0.92 / 0.89; krump 0.43 / 0.45 / 0.47 and 0.53 /
    0.57 / 0.54.

    Folds are GROUPED: all windows of a group are on one side. By default every dance is its own group;
    ``groups`` = (labels of the generated dances, labels of the real dances) puts dances with one label
    together, across the two sides too: e.g. the dances of one song (its seeds), or the train and
    held-out splits of one real clip (which would otherwise teach the classifier the clip's own style on
    one side and test it on the other, below chance). Groups are dealt to folds in a ``seed``-ed order,
    each kind (generated only, real only, both) round robin, so each fold holds both classes. When a side
    has fewer groups than ``folds``, its dances are cut into up to ``folds`` contiguous pieces (of a window
    at least), each a group (``details["split"]`` names the side: adjacent pieces of one take are less
    independent than dances). The result pools every held-out prediction of every fold: the mean of the
    two classes' accuracies (0.5 is chance whatever the window counts). ``details``, when given, receives
    the window, group and fold counts. NaN when a class has no window.
    """
    size = int(round(window_s * fps))
    hop = int(round((hop_s or window_s) * fps))
    info: dict = {"split": []}
    sides = []
    for side, (name, dances) in enumerate((("generated", generated_dances), ("real", real_dances))):
        labels = list(groups[side]) if groups is not None else [(name, k) for k in range(len(dances))]
        if len(labels) != len(dances):
            raise ValueError(f"{len(labels)} group labels for {len(dances)} {name} dances")
        kept = [(np.asarray(d), g) for d, g in zip(dances, labels) if len(d) >= size]
        dances, labels = [d for d, _ in kept], [g for _, g in kept]
        if 0 < len(set(labels)) < folds:
            dances, labels = _split_for_groups(dances, labels, folds, size)
            info["split"].append(name)
        sides.append((dances, labels))
    (x_gen, d_gen), (x_real, d_real) = (_window_matrix(d, size, hop, fps) for d, _ in sides)
    g_gen = [sides[0][1][k] for k in d_gen]
    g_real = [sides[1][1][k] for k in d_real]
    info.update(windows_generated=len(x_gen), windows_real=len(x_real), groups_generated=len(set(g_gen)),
                groups_real=len(set(g_real)))  # fmt: skip
    if details is not None:
        details.update(info)
    if len(x_gen) == 0 or len(x_real) == 0:
        return float("nan")
    group_classes: dict = {}
    for g, c in [(g, 1) for g in g_gen] + [(g, 0) for g in g_real]:
        group_classes[g] = group_classes.get(g, frozenset()) | {c}
    k = max(2, min(folds, len(set(g_gen)), len(set(g_real))))
    fold_of = _deal_folds(group_classes, k, np.random.default_rng(seed))
    fold = np.array([fold_of[g] for g in g_gen + g_real])
    x = np.vstack([x_gen, x_real])
    y = np.concatenate([np.ones(len(x_gen)), np.zeros(len(x_real))])
    x = np.where(np.isfinite(x), x, 0.0)
    correct = np.zeros(len(x), bool)
    tested = np.zeros(len(x), bool)
    for f in range(k):
        test, train = fold == f, fold != f
        if not test.any() or len(np.unique(y[train])) < 2:
            continue
        mean, std = x[train].mean(axis=0), x[train].std(axis=0)
        std = np.where(std > 1e-9, std, 1.0)
        w = _fit_logistic((x[train] - mean) / std, y[train], l2)
        z = np.hstack([(x[test] - mean) / std, np.ones((test.sum(), 1))]) @ w
        correct[test] = (z > 0) == (y[test] == 1)
        tested[test] = True
    if details is not None:
        details["folds"] = k
    gen_ok, real_ok = correct[tested & (y == 1)], correct[tested & (y == 0)]
    if len(gen_ok) == 0 or len(real_ok) == 0:
        return float("nan")
    return float(0.5 * (gen_ok.mean() + real_ok.mean()))
