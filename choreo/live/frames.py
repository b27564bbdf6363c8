"""One frame of the live dance, as the live planner hands it to the outputs (web page, OSC, recorder)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The keys of :attr:`LiveFrame.status` and their types.
STATUS_KEYS: dict[str, type] = {
    "tempo": float,  # BPM, 0.0 before the tracker has a tempo
    "locked": bool,  # the beat tracker is locked on
    "latency_ms": float,  # from the audio block's arrival to this pose
    "style": str,
    "strength": float,  # style strength (0 = ignore the style, 1 = default)
    "mix": str,  # the --mix in use, "" for none
    "beat": bool,  # this frame is on a beat
}


@dataclass(frozen=True, eq=False)
class LiveFrame:
    """Frame ``index`` of the live dance at ``time`` seconds since the start.

    ``pose`` is ``(21, 2)`` float32 in choreo's model space (y up, units of torso lengths, the dancer's
    travel included: what ``choreo render`` draws from a dance ``.npy``), joints in the order of
    :data:`choreo.skeleton.JOINTS`. ``status`` has the keys of :data:`STATUS_KEYS`.
    """

    index: int
    time: float
    pose: np.ndarray
    status: dict
