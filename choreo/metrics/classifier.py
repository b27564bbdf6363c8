"""An independent style classifier: hand-crafted window features + multinomial logistic regression."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Optional, Sequence

import numpy as np

from ..constants import FPS
from ..skeleton import BONES, JOINT_INDEX, mirror
from .motion import _fill_nan_1d, split_windows

# The 21-joint choreo layout, bone list and left/right mirror map (for the classifier's augmentation):
# choreo.skeleton's own (numpy only, like everything here).
_J = JOINT_INDEX
_MIDHIP = _J["MidHip"]


# --------------------------------------------------------------------------------------------------------
# An independent style classifier
# --------------------------------------------------------------------------------------------------------

_LIMB_GROUPS = (
    ("head", ("Nose", "REar", "LEar")),
    ("right arm", ("RElbow", "RWrist", "RHand")),
    ("left arm", ("LElbow", "LWrist", "LHand")),
    ("right leg", ("RKnee", "RAnkle", "RToe")),
    ("left leg", ("LKnee", "LAnkle", "LToe")),
    ("trunk", ("Neck", "MidHip", "RShoulder", "LShoulder", "RHip", "LHip")),
)
_SPEED_BANDS_HZ = ((0.2, 0.7), (0.7, 1.5), (1.5, 3.0), (3.0, 6.0), (6.0, 15.0))


def _clean_window(poses: np.ndarray) -> np.ndarray:
    """NaN joints filled by interpolation over time (a joint missing throughout: copy of the MidHip)."""
    poses = np.array(poses, dtype=np.float64)[..., :2]
    for j in range(poses.shape[1]):
        for c in range(2):
            if not np.isfinite(poses[:, j, c]).all():
                if np.isfinite(poses[:, j, c]).any():
                    poses[:, j, c] = _fill_nan_1d(poses[:, j, c])
                else:
                    poses[:, j, c] = np.nan
    missing = ~np.isfinite(poses)
    if missing.any():
        hip = np.nan_to_num(poses[:, _MIDHIP : _MIDHIP + 1].repeat(poses.shape[1], axis=1))
        poses[missing] = hip[missing]
    return poses


def window_features(poses: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Hand-crafted style features of one window: (T, 21, 2) -> (F,) float64.

    Pose statistics (joint positions relative to the hip: mean and spread), joint speed (log mean, log
    spread) and acceleration (log mean), the spectrum of each limb group's speed in five bands
    (0.2-0.7-1.5-3-6-15 Hz, as shares of its energy), bone-direction statistics (circular mean and spread,
    angular speed), and a few global numbers (overall speed, vertical/horizontal balance, stillness).
    """
    poses = _clean_window(poses)
    t, j, _ = poses.shape
    if j != 21:
        raise ValueError(f"window_features expects the 21-joint layout, got {j} joints")
    if t < 8:
        raise ValueError(f"window too short for style features: {t} frames")
    relative = poses - poses[:, _MIDHIP : _MIDHIP + 1]
    feats = [relative.mean(axis=0).ravel(), relative.std(axis=0).ravel()]

    velocity = np.diff(poses, axis=0) * fps  # (T-1, J, 2)
    speed = np.linalg.norm(velocity, axis=-1)  # (T-1, J)
    accel = np.linalg.norm(np.diff(poses, n=2, axis=0), axis=-1) * fps**2
    feats += [np.log1p(speed.mean(axis=0)), np.log1p(speed.std(axis=0)), np.log1p(accel.mean(axis=0) / 10)]

    freqs = np.fft.rfftfreq(speed.shape[0], 1.0 / fps)
    for _, names in _LIMB_GROUPS:
        group_speed = speed[:, [_J[n] for n in names]].mean(axis=1)
        power = np.abs(np.fft.rfft(group_speed - group_speed.mean())) ** 2
        total = power[freqs >= _SPEED_BANDS_HZ[0][0]].sum() + 1e-12
        feats.append(np.array([power[(freqs >= lo) & (freqs < hi)].sum() / total for lo, hi in _SPEED_BANDS_HZ]))

    vectors = np.stack([poses[:, c] - poses[:, p] for p, c in BONES], axis=1)  # (T, B, 2)
    angles = np.arctan2(vectors[..., 1], vectors[..., 0])
    mean_cos, mean_sin = np.cos(angles).mean(axis=0), np.sin(angles).mean(axis=0)
    resultant = np.sqrt(mean_cos**2 + mean_sin**2)
    angular_speed = np.abs(np.angle(np.exp(1j * np.diff(angles, axis=0)))) * fps
    feats += [mean_cos, mean_sin, np.sqrt(np.clip(-2 * np.log(np.clip(resultant, 1e-6, 1)), 0, None)),
              np.log1p(angular_speed.mean(axis=0))]  # fmt: skip

    mean_speed = speed.mean(axis=1)
    vertical = np.abs(velocity[..., 1]).mean()
    horizontal = np.abs(velocity[..., 0]).mean()
    feats.append(
        np.array([
            np.log1p(mean_speed.mean()),
            np.log1p(mean_speed.std()),
            np.log((vertical + 1e-6) / (horizontal + 1e-6)),
            float(np.mean(mean_speed < 0.1 * (np.median(mean_speed) + 1e-9))),
            np.log1p(np.abs(np.diff(poses[:, _MIDHIP, 1])).mean() * fps),  # hip bounce
        ])
    )  # fmt: skip
    return np.concatenate(feats)


def mirror_poses(poses: np.ndarray) -> np.ndarray:
    """The dance seen in a mirror: x negated and left/right joints swapped. (T, 21, 2) -> (T, 21, 2)."""
    return mirror(np.asarray(poses, dtype=np.float64), axis=0.0)


@dataclass
class ClassifierConfig:
    """Settings of :class:`StyleClassifier` (stored in its ``to_dict``)."""

    window_s: float = 4.0  # window length the classifier sees; longer dances are scored window by window
    fps: float = FPS  # frame rate of the poses
    weight_decay: float = 1e-2  # L2 penalty on the logistic-regression weights (features are z-scored)
    max_iter: int = 300  # L-BFGS iterations
    mirror: bool = True  # also train on mirrored windows: a style does not depend on the dancer's side


class StyleClassifier:
    """An independent style classifier: hand-crafted window features + multinomial logistic regression.

    Independent of the model's style learner (different inputs, features and training), so it can judge
    whether generated dances are recognisably in their style. Fit on real windows of a fixed length
    (default 4 s, see :func:`split_windows`); a longer dance is classified by averaging the log
    probabilities of its windows. Classes are weighted inversely to their counts, so a style with many
    clips does not swallow the others.
    """

    FORMAT = "choreo-style-classifier"
    VERSION = 1

    def __init__(self, config: Optional[ClassifierConfig] = None):
        self.config = config or ClassifierConfig()
        self.styles: list[str] = []
        self.feature_mean: Optional[np.ndarray] = None  # (F,)
        self.feature_std: Optional[np.ndarray] = None  # (F,)
        self.weights: Optional[np.ndarray] = None  # (F, C)
        self.bias: Optional[np.ndarray] = None  # (C,)

    # --- features -------------------------------------------------------------------------------------
    def _features(self, windows: Sequence[np.ndarray]) -> np.ndarray:
        return np.stack([window_features(w, self.config.fps) for w in windows])

    def _dance_features(self, dance: np.ndarray) -> np.ndarray:
        """(n_windows, F) for one dance of any length."""
        return self._features(split_windows(dance, self.config.window_s, fps=self.config.fps))

    # --- training -------------------------------------------------------------------------------------
    def fit(self, windows: Sequence[np.ndarray], labels: Sequence[str], seed: int = 0) -> "StyleClassifier":
        """Train on windows (each (T, 21, 2), ideally ``window_s`` long) with one style label each."""
        import torch

        if len(windows) != len(labels):
            raise ValueError(f"{len(windows)} windows but {len(labels)} labels")
        self.styles = sorted(set(labels))
        if len(self.styles) < 2:
            raise ValueError("a style classifier needs at least two styles")
        index = {s: i for i, s in enumerate(self.styles)}
        y = np.array([index[s] for s in labels])
        x = self._features(windows)
        if self.config.mirror:
            x = np.concatenate([x, self._features([mirror_poses(w) for w in windows])])
            y = np.concatenate([y, y])
        self.feature_mean = x.mean(axis=0)
        self.feature_std = np.maximum(x.std(axis=0), 1e-6)
        z = (x - self.feature_mean) / self.feature_std

        torch.manual_seed(seed)
        counts = np.bincount(y, minlength=len(self.styles)).astype(np.float64)
        class_weight = torch.tensor(len(y) / (len(self.styles) * np.maximum(counts, 1)), dtype=torch.float64)
        zt = torch.tensor(z, dtype=torch.float64)
        yt = torch.tensor(y, dtype=torch.long)
        weights = torch.zeros(z.shape[1], len(self.styles), dtype=torch.float64, requires_grad=True)
        bias = torch.zeros(len(self.styles), dtype=torch.float64, requires_grad=True)
        optimizer = torch.optim.LBFGS([weights, bias], max_iter=self.config.max_iter, line_search_fn="strong_wolfe")

        def closure():
            optimizer.zero_grad()
            logits = zt @ weights + bias
            loss = torch.nn.functional.cross_entropy(logits, yt, weight=class_weight)
            loss = loss + self.config.weight_decay * (weights**2).sum()
            loss.backward()
            return loss

        optimizer.step(closure)
        self.weights = weights.detach().numpy().copy()
        self.bias = bias.detach().numpy().copy()
        return self

    # --- inference ------------------------------------------------------------------------------------
    def _check_fitted(self) -> None:
        if self.weights is None:
            raise ValueError("the style classifier is not fitted")

    def _log_proba(self, feats: np.ndarray) -> np.ndarray:
        logits = ((feats - self.feature_mean) / self.feature_std) @ self.weights + self.bias
        logits = logits - logits.max(axis=1, keepdims=True)
        return logits - np.log(np.exp(logits).sum(axis=1, keepdims=True))

    def predict_proba(self, dances: Sequence[np.ndarray]) -> np.ndarray:
        """Style probabilities (N, C), columns in ``self.styles`` order; a dance longer than a window gets
        the normalised mean of its windows' log probabilities."""
        self._check_fitted()
        rows = []
        for dance in dances:
            mean_log = self._log_proba(self._dance_features(dance)).mean(axis=0)
            p = np.exp(mean_log - mean_log.max())
            rows.append(p / p.sum())
        return np.stack(rows) if rows else np.zeros((0, len(self.styles)))

    def predict(self, dances: Sequence[np.ndarray]) -> list[str]:
        """The most likely style of each dance or window."""
        proba = self.predict_proba(dances)
        return [self.styles[i] for i in np.argmax(proba, axis=1)]

    def accuracy_per_style(self, dances: Sequence[np.ndarray], labels: Sequence[str]) -> dict[str, float]:
        """Share of dances recognised as their label, per style, plus ``"overall"`` (all dances) and
        ``"balanced"`` (mean of the per-style accuracies). Styles the classifier does not know count as misses."""
        predictions = self.predict(dances)
        result: dict[str, float] = {}
        for style in sorted(set(labels)):
            hits = [p == style for p, lab in zip(predictions, labels) if lab == style]
            result[style] = float(np.mean(hits))
        per_style = list(result.values())
        result["overall"] = float(np.mean([p == lab for p, lab in zip(predictions, labels)])) if labels else float("nan")
        result["balanced"] = float(np.mean(per_style)) if per_style else float("nan")
        return result

    # --- persistence ----------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict (plain lists of floats) that :meth:`from_dict` turns back into the classifier."""
        self._check_fitted()
        return {
            "format": self.FORMAT,
            "version": self.VERSION,
            "config": asdict(self.config),
            "styles": list(self.styles),
            "feature_mean": self.feature_mean.tolist(),
            "feature_std": self.feature_std.tolist(),
            "weights": self.weights.tolist(),
            "bias": self.bias.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "StyleClassifier":
        if not isinstance(data, dict) or data.get("format") != cls.FORMAT:
            raise ValueError("not a choreo style classifier")
        if data.get("version") != cls.VERSION:
            raise ValueError(f"style classifier format version {data.get('version')} (this choreo reads {cls.VERSION})")
        clf = cls(ClassifierConfig(**data["config"]))
        clf.styles = list(data["styles"])
        clf.feature_mean = np.asarray(data["feature_mean"], dtype=np.float64)
        clf.feature_std = np.asarray(data["feature_std"], dtype=np.float64)
        clf.weights = np.asarray(data["weights"], dtype=np.float64)
        clf.bias = np.asarray(data["bias"], dtype=np.float64)
        if clf.weights.shape != (len(clf.feature_mean), len(clf.styles)):
            raise ValueError("style classifier weights do not match its features and styles")
        return clf
