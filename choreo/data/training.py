"""Training data: aligned (music input, poses) windows of coach clips, style labels and reference windows.

Every clip is read once, turned into model space (3D clips once per augmentation yaw, before projection),
and its music input (T, 41) is built frame-aligned with its poses (choreo.conditioning.raw_music_input):
audio features where the clip has audio, rhythm channels from beat times where it has beats, zeros
otherwise (the clips: ``sources``; their music offsets checked: ``align``). Windows come from one split
only (``config.split_point``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from .. import skeleton
from ..conditioning import raw_music_input
from ..constants import FPS, HAS_AUDIO, MUSIC_INPUT_DIM, NUM_AUDIO_FEATURES, POSE_DIM
from ..errors import ChoreoError, DataError
from ..motion_io import read_motion
from .align import Alignment, align_features, check_alignment
from .config import DataConfig, split_point
from .sources import ClipSource, list_sources, load_music_features


@dataclass
class Clip:
    """One coach clip in memory, ready to cut windows from."""

    name: str
    style: str
    style_id: int
    poses: dict  # yaw (deg) -> (T, 42) float32 model space, NaN-filled; 2D clips only have yaw 0.0
    mask: np.ndarray  # (T, 42) float32: 1 where the joint was measured (loss weight), 0 filled/estimated
    music: np.ndarray  # (T, 41) float32 raw music input (choreo.conditioning.raw_music_input)
    features: Optional[np.ndarray]  # (T, 36) audio features aligned to the frames (None without audio)
    beat_times: Optional[np.ndarray]  # beat times in s from frame 0 (None without beats)
    audio_path: Optional[Path]
    audio_offset_s: Optional[float]  # after correction
    train_end: int  # split_point
    alignment: Optional[Alignment] = None
    travel: Optional[np.ndarray] = None  # (T, 2) the 1-s average hip path (front view) in torso lengths from frame 0

    @property
    def n_frames(self) -> int:
        return len(self.mask)

    @property
    def has_audio(self) -> bool:
        return self.features is not None

    @property
    def has_beats(self) -> bool:
        return self.beat_times is not None and len(self.beat_times) >= 2

    def frames(self, split: str) -> tuple[int, int]:
        if split == "train":
            return 0, self.train_end
        if split == "test":
            return self.train_end, self.n_frames
        if split == "all":
            return 0, self.n_frames
        raise ValueError(f"split must be train, test or all, got {split!r}")

    def model_poses(self, yaw: float = 0.0) -> np.ndarray:
        """(T, 21, 2) model space, front view unless another augmentation yaw is asked for."""
        return self.poses[yaw].reshape(-1, 21, 2)


# --------------------------------------------------------------------------------------------- dataset
class TrainingData:
    """All clips of a training directory in memory, and the window sampler of the training loop.

    ``TrainingData(data_dir, config, cache_dir)``; ``.clips``, ``.styles`` (sorted names; style id =
    index), ``.skipped`` [(name, reason)], ``.warnings`` [(name, reason)], ``.alignments`` [Alignment]; ``sample_batch(rng, ...)`` cuts a
    style-balanced batch of augmented windows; ``windows(split, length, stride)`` for evaluation.
    """

    def __init__(
        self,
        data_dir: str | Path,
        config: DataConfig | None = None,
        cache_dir: str | Path | None = None,
        min_frames: int | None = None,
        progress: Optional[Callable[[int, int, str], None]] = None,
        exclude_styles: tuple[str, ...] = (),
    ):
        self.config = config = config or DataConfig()
        self.data_dir = Path(data_dir)
        self.cache_dir = Path(cache_dir) if cache_dir else None
        self.skipped: list[tuple[str, str]] = []
        self.alignments: list[Alignment] = []
        self.warnings: list[tuple[str, str]] = []  # clips used without part of their data
        window = config.window
        # a clip must hold one window (+ its initial pose) and one reference window in its train split
        self.min_frames = min_frames if min_frames is not None else window + 1
        sources = [s for s in list_sources(self.data_dir) if s.style not in set(exclude_styles)]
        self.excluded_styles = tuple(sorted(set(exclude_styles)))
        self.styles = sorted({s.style for s in sources})
        self.clips: list[Clip] = []
        for i, source in enumerate(sources):
            if progress is not None:
                progress(i, len(sources), source.name)
            try:
                clip = self._load_clip(source)
            except ChoreoError as exc:
                self.skipped.append((source.name, str(exc)))
                continue
            except Exception as exc:  # noqa: BLE001 - one bad file never stops the others
                self.skipped.append((source.name, f"{type(exc).__name__}: {exc}"))
                continue
            if clip.train_end < self.min_frames:
                self.skipped.append((source.name, f"only {clip.n_frames} frames: its train split is shorter than one window of {self.min_frames}"))
                continue
            if not config.use_music_less_clips and not (clip.has_audio or clip.has_beats):
                self.skipped.append((source.name, "no audio and no beats (use_music_less_clips = false)"))
                continue
            self.clips.append(clip)
        if progress is not None:
            progress(len(sources), len(sources), "")
        if not self.clips:
            reasons = "; ".join(f"{n}: {r}" for n, r in self.skipped[:3])
            raise DataError(f"{self.data_dir}: no usable clip ({len(self.skipped)} skipped: {reasons})")
        present = {c.style for c in self.clips}
        missing = [s for s in self.styles if s not in present]
        if missing:
            raise DataError(
                f"{self.data_dir}: style(s) {', '.join(missing)} have no readable clip long enough for a "
                f"{window}-frame window (fix or remove those folders)"
            )
        self._index_styles()

    def _index_styles(self) -> None:
        """Clips by style and the style-balanced sampling weights (from ``clips`` and ``styles``)."""
        self.by_style = {s: [c for c in self.clips if c.style == s] for s in self.styles}
        frames = np.array([sum(c.train_end for c in self.by_style[s]) for s in self.styles], float)
        weights = frames ** self.config.style_balance
        self.style_probs = weights / weights.sum()

    def keep_clips(self, names) -> None:
        """Keep only the clips named (``names``: a collection of clip names), and the styles they have."""
        names = set(names)
        self.clips = [c for c in self.clips if c.name in names]
        if not self.clips:
            raise DataError(f"{self.data_dir}: no clip left to use")
        self.styles = sorted({c.style for c in self.clips})
        for clip in self.clips:
            clip.style_id = self.styles.index(clip.style)
        self._index_styles()

    # ------------------------------------------------------------------------------------ one clip
    def _load_clip(self, source: ClipSource) -> Clip:
        motion = read_motion(source.motion_path)
        confidence = np.asarray(motion.confidence, np.float32)
        estimated = np.asarray(getattr(motion, "estimated", np.zeros(21, bool)), bool)
        measured = (confidence > 0) & ~estimated[None, :]
        n = len(confidence)
        views = {}
        travel = None
        joints3d = getattr(motion, "joints3d", None)
        yaws = self.config.yaw_degrees if joints3d is not None else (0.0,)
        if 0.0 not in yaws:
            yaws = (0.0, *yaws)
        for yaw in yaws:
            if joints3d is not None:
                filled3d = skeleton.fill_missing(np.asarray(joints3d, np.float32), confidence)
                poses = skeleton.project(filled3d, float(yaw))
            else:
                poses = skeleton.fill_missing(np.asarray(motion.poses, np.float32), confidence)
            normed, params = skeleton.normalize(poses)
            if yaw == 0.0:
                root = np.asarray(params.root_trajectory, np.float64)
                travel = ((root - root[:1]) / params.scale).astype(np.float32)
            if not np.isfinite(normed).all():
                raise DataError(f"{source.motion_path}: poses still contain NaN after filling missing joints")
            views[float(yaw)] = normed.reshape(n, POSE_DIM).astype(np.float32)
        mask = np.repeat(measured.astype(np.float32), 2, axis=1)  # (T, 42), x and y of each joint

        features = beats = None
        audio_path, offset = source.audio_path, source.audio_offset_s
        if audio_path is None and motion.music is not None and motion.source in ("video", "video-npz"):
            # a video's own sound, or the soundtrack that a clip extracted from a video names
            audio_path, offset = Path(motion.music), motion.music_offset_s
        alignment = None
        music = None
        if audio_path is not None:
            try:
                music = load_music_features(audio_path, self.cache_dir)
            except ChoreoError as exc:  # keep the dance, train it without music, and say so
                self.warnings.append((source.name, f"music not used: {exc}"))
        if music is not None:
            offset = float(offset or 0.0)
            song_beats = np.asarray(music.beat_times, np.float64)
            # checked for every clip with audio; corrected only for the Dance-with-Melody clips, whose
            # offsets the pack says are uncertain (MMD and hand-made clips are trusted as given)
            correct = self.config.align_dwm and source.name.startswith("dwm-")
            alignment = check_alignment(source.name, views[0.0].reshape(n, 21, 2), song_beats - offset, correct=correct)
            self.alignments.append(alignment)
            offset += alignment.correction_s
            features, audio_mask = align_features(np.asarray(music.features, np.float32), offset, n)
            beats = song_beats - offset
            beats = beats[(beats > -2.0) & (beats < n / FPS + 2.0)]
        else:
            audio_mask = None
            if getattr(motion, "beat_times", None) is not None and len(motion.beat_times) >= 2:
                beats = np.asarray(motion.beat_times, np.float64)
        raw = raw_music_input(features, beats, n, audio_mask)
        return Clip(
            name=source.name, style=source.style, style_id=self.styles.index(source.style), poses=views, mask=mask,
            music=raw, features=features, beat_times=beats, audio_path=audio_path, audio_offset_s=offset,
            train_end=split_point(n, self.config.test_fraction), alignment=alignment, travel=travel,
        )

    # ------------------------------------------------------------------------------------ statistics
    def statistics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(music_mean (36,), music_std (36,), pose_mean (42,), pose_std (42,)) over the train split."""
        audio = [c.music[: c.train_end][c.music[: c.train_end, HAS_AUDIO] > 0, :NUM_AUDIO_FEATURES] for c in self.clips]
        audio = [a for a in audio if len(a)]
        if audio:
            stacked = np.concatenate(audio)
            music_mean, music_std = stacked.mean(0), stacked.std(0)
        else:
            music_mean, music_std = np.zeros(NUM_AUDIO_FEATURES), np.ones(NUM_AUDIO_FEATURES)
        poses = np.concatenate([c.poses[0.0][: c.train_end] for c in self.clips])
        music_std = np.where(music_std > 1e-6, music_std, 1.0)
        pose_std = np.maximum(poses.std(0), 1e-3)
        return music_mean.astype(np.float32), music_std.astype(np.float32), poses.mean(0).astype(np.float32), pose_std.astype(np.float32)

    def summary(self) -> dict:
        return {
            "clips": len(self.clips),
            "skipped": len(self.skipped),
            "warnings": len(self.warnings),
            "styles": {s: len(self.by_style[s]) for s in self.styles},
            "train_frames": int(sum(c.train_end for c in self.clips)),
            "test_frames": int(sum(c.n_frames - c.train_end for c in self.clips)),
            "with_audio": sum(c.has_audio for c in self.clips),
            "with_beats_only": sum((not c.has_audio) and c.has_beats for c in self.clips),
        }

    # ------------------------------------------------------------------------------------ sampling
    def _augment(self, poses: np.ndarray, rng: np.random.Generator, augment: bool) -> np.ndarray:
        """(T, 42) model space -> augmented copy: mirror, scale and shift jitter (the same for every frame)."""
        if not augment:
            return poses.copy()
        config = self.config
        p = poses.reshape(len(poses), 21, 2)
        if rng.random() < config.mirror_prob:
            p = skeleton.mirror(p, axis=0.0)
        scale = 1.0 + rng.uniform(-config.scale_jitter, config.scale_jitter)
        shift = rng.uniform(-config.shift_jitter, config.shift_jitter, size=2)
        return (p * scale + shift).astype(np.float32).reshape(len(poses), POSE_DIM)

    def _cut(self, clip: Clip, start: int, length: int, rng: np.random.Generator, augment: bool):
        yaw = float(rng.choice(list(clip.poses))) if augment else 0.0
        poses = self._augment(clip.poses[yaw][start : start + length], rng, augment)
        return poses

    def _start(self, clip: Clip, length: int, split: str, rng: np.random.Generator, avoid: tuple[int, int] | None = None) -> int:
        lo, hi = clip.frames(split)
        last = hi - length
        if last < lo:
            raise DataError(f"{clip.name}: the {split} split has {hi - lo} frames, fewer than a window of {length}")
        if avoid is not None:  # a reference from another part of the same clip: no overlap if there is room
            a, b = avoid
            choices = [s for s in (rng.integers(lo, last + 1) for _ in range(8)) if s + length <= a or s >= b]
            if choices:
                return int(choices[0])
        return int(rng.integers(lo, last + 1))

    def sample_batch(
        self, rng: np.random.Generator, batch_size: int, window: int, reference_window: int, split: str = "train", augment: bool = True
    ) -> dict[str, np.ndarray]:
        """A style-balanced batch: ``music`` (B, W, 41), ``poses`` (B, W+1, 42) (frame 0 = initial pose),
        ``mask`` (B, W+1, 42), ``reference`` (B, Wr, 42) from another clip of the same style when there
        is one, else another part of the same clip, ``style`` (B,) int64."""
        styles = rng.choice(len(self.styles), size=batch_size, p=self.style_probs)
        out = {
            "music": np.empty((batch_size, window, MUSIC_INPUT_DIM), np.float32),
            "poses": np.empty((batch_size, window + 1, POSE_DIM), np.float32),
            "mask": np.empty((batch_size, window + 1, POSE_DIM), np.float32),
            "reference": np.empty((batch_size, reference_window, POSE_DIM), np.float32),
            "style": styles.astype(np.int64),
        }
        for b, style_id in enumerate(styles):
            clips = self.by_style[self.styles[style_id]]
            lengths = np.array([c.train_end for c in clips], float)
            k = int(rng.choice(len(clips), p=lengths / lengths.sum()))
            clip = clips[k]
            start = self._start(clip, window + 1, split, rng)
            out["poses"][b] = self._cut(clip, start, window + 1, rng, augment)
            out["mask"][b] = clip.mask[start : start + window + 1]
            out["music"][b] = clip.music[start + 1 : start + window + 1]
            if len(clips) > 1:
                others = [c for i, c in enumerate(clips) if i != k]
                ref_clip = others[int(rng.integers(len(others)))]
                ref_start = self._start(ref_clip, reference_window, split, rng)
            else:
                ref_clip = clip
                ref_start = self._start(clip, reference_window, split, rng, avoid=(start, start + window + 1))
            out["reference"][b] = self._cut(ref_clip, ref_start, reference_window, rng, augment)
        return out

    def windows(self, split: str, length: int, stride: int | None = None) -> list[tuple[Clip, int]]:
        """Every (clip, start) of non-overlapping (or ``stride``) windows of ``length`` frames in a split."""
        stride = stride or length
        out = []
        for clip in self.clips:
            lo, hi = clip.frames(split)
            out += [(clip, s) for s in range(lo, hi - length + 1, stride)]
        return out
