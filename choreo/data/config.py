"""How training windows are cut (:class:`DataConfig`) and the hold-out split every family and benchmark uses:
the LAST ``test_fraction`` (20 %) of every clip's frames is the test split, never trained on (:func:`split_point`)."""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass
from typing import Any

from ..errors import ChoreoError


@dataclass(frozen=True)
class DataConfig:
    """How the training windows are cut and augmented: read by every family's training (GenDance's
    ``TrainConfig`` extends it with its loop's settings)."""

    window: int = 120  # frames per training window (4 s); also the style reference length
    style_balance: float = 0.3  # style sampling weight = frames**style_balance (0 uniform over styles, 1 by length)
    mirror_prob: float = 0.5  # augmentation: mirror left/right
    yaw_degrees: tuple[float, ...] = (-30.0, -15.0, 0.0, 15.0, 30.0)  # augmentation: camera yaws of 3D clips
    scale_jitter: float = 0.05  # augmentation: uniform scale factor 1 +- this
    shift_jitter: float = 0.05  # augmentation: uniform x/y offset +- this (model units, torso ~ 1)
    use_music_less_clips: bool = True  # False = drop clips with neither audio nor beats (ablation)
    test_fraction: float = 0.2  # the last 20 % of every clip is the held-out test split
    align_dwm: bool = True  # check and correct the Dance-with-Melody music offsets (check_alignment)

    @classmethod
    def from_dict(cls, values: dict[str, Any], source: str = "data config") -> "DataConfig":
        return dataclass_from_dict(cls, values, source)


def dataclass_from_dict(cls, values: dict[str, Any], source: str):
    """A frozen config dataclass from JSON values: unknown fields refused by name, lists read as tuples."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ChoreoError(f"{source}: unknown {cls.__name__} field(s) {', '.join(unknown)} (known: {', '.join(sorted(names))})")
    base = asdict(cls())
    base.update(values)
    for key, value in list(base.items()):  # JSON has lists where the dataclass has tuples
        if isinstance(value, list):
            base[key] = tuple(value)
    return cls(**base)


def split_point(n_frames: int, test_fraction: float = 0.2) -> int:
    """Frames [0, split_point) are the train split, [split_point, n_frames) the held-out test split."""
    return int(round(n_frames * (1.0 - test_fraction)))
