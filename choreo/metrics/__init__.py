"""Evaluation metrics for generated dances: rhythm, tempo, style and realism.

Every function works on plain numpy arrays, so it can score any dance, real or generated:

- poses: float ``(T, J, 2)`` (J = 21 in the choreo layout) at ``fps`` frames per second, y up, in model
  space (torso ~ 1); NaN joints are tolerated where it makes sense.
- beat times: float ``(B,)`` seconds from frame 0 of the dance.

What is here (and which published recipe each follows):

- Beat alignment score, paper Eq. 6, in Bailando's direction (for every music beat, its nearest dance
  beat), sigma 50 ms; dance beats are local minima of the Gaussian-smoothed mean joint speed (Bailando).
  :func:`beat_alignment_report` scores the same dance against the same music's beats shifted by 1/4..3/4
  of a beat, because BAS alone is weak (a dance with many slow-downs scores well against any music):
  the gain own / shifted is the figure that counts.
- Tempo following: :func:`dominant_period` of the joint-speed signal, :func:`tempo_following`.
- Style consistency / diversity, paper Eq. 7: :func:`fit_pca`, :func:`style_distance`.
- Realism (FID_k and Div_k of Bailando/AIST++): :func:`kinetic_features`, :func:`frechet_distance`,
  :func:`diversity`; plus :func:`bone_length_stability`, :func:`jitter`, :func:`frozen_share`.
- Beat-folded speed swing: :func:`folded_speed`, :func:`speed_swing` (the mean joint speed in 12
  beat-phase bins of the song's beat grid: how much of a pulse the dance has, and not more).
- Novelty: :func:`novelty_features`, :func:`nearest_distances`, :func:`novelty_ratio` (the distance of 2-s
  windows to the nearest training window, over that of held-out real windows: replays score low).
- :class:`StyleClassifier`: an independent style classifier (hand-crafted window features + multinomial
  logistic regression), NOT the model's own style learner.
- :func:`evaluate_dances`: all the applicable metrics for a set of dances.
- Windows: :func:`cut_windows` (frames) and :func:`split_windows` (seconds), the one window cutter.

The modules: ``motion`` (speed curves, dance beats, windows), ``rhythm``, ``realism``, ``novelty``,
``classifier``, ``report``; every public name is re-exported here (``from choreo import metrics as M``).
"""

from ..constants import FPS
from . import naturalness  # issue 19's measures: M.naturalness.join_acceleration_ratio, ...
from .classifier import ClassifierConfig, StyleClassifier, mirror_poses, window_features
from .motion import MOTION_SMOOTH_S, cut_windows, joint_speeds, mean_joint_speed, motion_beats, split_windows
from .novelty import NOVELTY_WINDOW_S, nearest_distances, novelty_features, novelty_ratio
from .realism import (
    PCA,
    FeatureStats,
    bone_length_stability,
    diversity,
    fit_pca,
    frechet_distance,
    frozen_share,
    jitter,
    kinetic_features,
    style_distance,
)
from .report import dance_metrics, evaluate_dances
from .rhythm import (
    BEAT_SIGMA_S,
    SWING_BINS,
    TEMPO_MULTIPLES,
    beat_alignment,
    beat_alignment_report,
    beat_period,
    beat_phase,
    dominant_period,
    folded_speed,
    local_beat_periods,
    shift_beats,
    speed_swing,
    tempo_following,
)

__all__ = [
    "BEAT_SIGMA_S", "FPS", "MOTION_SMOOTH_S", "NOVELTY_WINDOW_S", "PCA", "SWING_BINS", "TEMPO_MULTIPLES",
    "ClassifierConfig", "FeatureStats", "StyleClassifier", "beat_alignment", "beat_alignment_report",
    "beat_period", "beat_phase", "bone_length_stability", "cut_windows", "dance_metrics", "diversity", "dominant_period",
    "evaluate_dances", "fit_pca", "folded_speed", "frechet_distance", "frozen_share", "jitter",
    "joint_speeds", "kinetic_features", "local_beat_periods", "mean_joint_speed", "mirror_poses",
    "motion_beats", "nearest_distances", "novelty_features", "novelty_ratio", "shift_beats", "speed_swing",
    "split_windows", "style_distance", "tempo_following", "window_features",
]  # fmt: skip
