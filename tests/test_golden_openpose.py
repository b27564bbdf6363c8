"""choreo's OpenPose drawing against golden pictures drawn by the REAL controlnet_aux (a peer check).

How the goldens were made (tests/golden/make_openpose_goldens.py, in a scratch venv, never the project's:
controlnet_aux pulls torch, timm and a second OpenCV):

    python3 -m venv /tmp/cnaux && /tmp/cnaux/bin/pip install controlnet_aux==0.0.10
    /tmp/cnaux/bin/python tests/golden/make_openpose_goldens.py

Each ``tests/golden/openpose/<name>.json`` holds a frame size and COCO-18 keypoints in pixels (None =
missing); ``<name>.png`` is what ``controlnet_aux.open_pose.draw_poses`` (0.0.10, body only) drew for them,
handed over as fractions of the frame as the ControlNet editors' JSON loader does. choreo must draw the
same picture: differing pixels at most 0.01 % of the frame (measured: none).
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from choreo import export as E

GOLDEN = Path(__file__).resolve().parent / "golden" / "openpose"
NAMES = sorted(p.stem for p in GOLDEN.glob("*.json"))


def test_there_are_goldens():
    assert len(NAMES) >= 4 and all((GOLDEN / f"{n}.png").is_file() for n in NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_choreo_draws_what_controlnet_aux_draws(name):
    spec = json.loads((GOLDEN / f"{name}.json").read_text())
    w, h = spec["size"]
    kp = np.array([[np.nan, np.nan] if p is None else p for p in spec["keypoints"]], dtype=np.float64)
    golden = cv2.imread(str(GOLDEN / f"{name}.png"), cv2.IMREAD_COLOR)[..., ::-1]  # RGB
    assert golden.shape == (h, w, 3)
    ours = E.draw_openpose(np.zeros((h, w, 3), np.uint8), kp, bgr=False)
    differing = int((ours != golden).any(-1).sum())
    assert differing <= 1e-4 * w * h, f"{name}: {differing} pixels differ"
    # the picture is not trivially empty, and the BGR drawing (PNG and video writers) is the same picture
    assert (golden.sum(-1) > 0).sum() > 1000
    np.testing.assert_array_equal(E.draw_openpose(np.zeros((h, w, 3), np.uint8), kp, bgr=True)[..., ::-1], ours)
