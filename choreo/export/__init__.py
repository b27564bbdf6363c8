"""Dances out to the tools people use: OpenPose JSON, OpenPose pose images / video, CSV and JSON.

A dance here is what ``choreo generate`` writes: ``poses (T, 21, 2)`` float32 in model space (y up,
torso ~ 1, travel across the floor removed) at 30 fps, with the metadata ``<stem>.json`` beside the
``.npy``; a ``.motion.npz`` of ``choreo extract`` is read too (it has per-joint confidences, the
estimated-joint flags and the floor travel of its source).

Pixel space: the whole dance is fitted into ``size`` (width, height; default 512x768, portrait, as
pose-guided video generators expect) with ONE transform for every frame
(``px = x * scale + x0``, ``py = y0 - y * scale``; :func:`choreo.video.fit_frame`, the renderer's own
fit), so the dancer fills the frame without pulsing. Every export is one folder
``<out_dir>/<stem>-<format>/`` (``out_dir``: beside the dance unless given), written into a temp folder
and renamed at the end (complete or absent), holding the files and ``choreo/export.json`` (a subfolder:
tools that glob the folder see only frames): the dance's metadata, the size, the fps and the transform,
so the inverse (``x = (px - x0) / scale``, ``y = (y0 - py) / scale``) gives model space back.

Formats (:data:`FORMATS`):

* ``openpose-json``: ``<stem>_<12-digit frame>_keypoints.json`` per frame in OpenPose's schema
  (``version``, ``people[0].pose_keypoints_2d`` as x, y, confidence triples), BODY_25 or COCO-18
  (``layout``). The hands go in ``hand_{left,right}_keypoints_2d`` (21 triples, the middle-finger
  knuckle, OpenPose hand point 9, set; the others 0), which is what choreo's OpenPose reader takes as
  the hand. Points the layout has and choreo does not are derived (rules in :func:`openpose_keypoints`).
* ``pose-images`` / ``pose-video``: the OpenPose drawing of COCO-18 keypoints, a PNG per frame or an H.264
  MP4 (BT.709, tagged), in one of two looks (``look``): ``openpose`` (:func:`draw_openpose`: limbs dimmed
  to 60 % first, full-colour dots on top, as ControlNet's annotators draw) or ``dwpose``
  (:func:`draw_dwpose`: MimicMotion's DWPose drawing, thin sticks at a 2160-px reference scale, red and
  blue swapped, brightness by confidence).
* ``csv`` / ``json``: frame, time, pixel x, y (y down) and confidence of the 21 joints, with a header naming
  them and their units (``time_s``, ``<joint>_x_px``, ``<joint>_y_px``, ``<joint>_conf``).

Confidence (openpose-json): every point written has 1.0 in its triple (the ControlNet editors' loader
drops points below 1.0; a missing one is ``0, 0, 0``), and choreo's own confidence goes in the person's
``choreo_pose_confidence``: a joint of the dance gets the dance's confidence
(``.motion.npz``; 1.0 for a generated dance); a joint the dance's flags mark as estimated gets at most
:data:`ESTIMATED_CONFIDENCE`; a point derived here (eyes, heels, big/small toes) gets
:data:`DERIVED_CONFIDENCE` times the smallest confidence of the joints it is made from; a missing (NaN)
joint gets 0.

=================  ======================================================================================
module             what it holds
=================  ======================================================================================
``source``         :func:`load_dance`: a ``.npy`` (+ ``.json``) or ``.motion.npz`` -> :class:`DanceSource`
``pixels``         :class:`Transform`, :func:`fit_transform`, :func:`parse_size`
``keypoints``      :func:`openpose_keypoints` (BODY_25, COCO-18, derived points), :func:`joint_confidence`
``openpose_draw``  :func:`draw_openpose`: ControlNet's COCO-18 drawing; :func:`draw_dwpose`: MimicMotion's
``openpose_json``  the ``openpose-json`` format; ``pose_images``, ``pose_video``, ``table`` (csv, json) the others
``folders``        one export folder, complete or absent (:func:`atomic_folder`)
``write``          :func:`export_dance`, :func:`read_provenance`, :func:`to_model_space`
=================  ======================================================================================
"""

from ..errors import OutputError
from .folders import atomic_folder, check_folder_writable, export_folder
from .keypoints import (DERIVED_CONFIDENCE, ESTIMATED_CONFIDENCE, EYE_ABOVE_NOSE, EYE_TOWARDS_EAR, HEEL_SHIN, OPENPOSE_LAYOUTS,
                        TOE_HALF_SPREAD, joint_confidence, openpose_keypoints)  # fmt: skip
from .openpose_draw import (DWPOSE_MIN_SCORE, DWPOSE_REFERENCE_SIDE, LOOKS, OPENPOSE_COLORS, OPENPOSE_JOINT_RADIUS,
                            OPENPOSE_LIMB_ALPHA, OPENPOSE_LIMBS, OPENPOSE_STICK_WIDTH, draw_dwpose, draw_openpose)  # fmt: skip
from .pixels import DEFAULT_MARGIN, DEFAULT_SIZE, Transform, fit_transform, parse_size
from .source import DanceSource, load_dance
from .write import (EXPORT_FORMAT_VERSION, FORMATS, LEGACY_PROVENANCE_NAME, PROVENANCE_NAME, ExportResult, export_dance,
                    read_provenance, to_model_space)  # fmt: skip

__all__ = [
    "DEFAULT_MARGIN", "DEFAULT_SIZE", "DERIVED_CONFIDENCE", "DWPOSE_MIN_SCORE", "DWPOSE_REFERENCE_SIDE", "LOOKS", "ESTIMATED_CONFIDENCE", "EXPORT_FORMAT_VERSION", "EYE_ABOVE_NOSE",
    "EYE_TOWARDS_EAR", "FORMATS", "HEEL_SHIN", "OPENPOSE_COLORS", "OPENPOSE_JOINT_RADIUS", "OPENPOSE_LAYOUTS", "OPENPOSE_LIMBS",
    "LEGACY_PROVENANCE_NAME", "OPENPOSE_LIMB_ALPHA", "OPENPOSE_STICK_WIDTH", "PROVENANCE_NAME", "TOE_HALF_SPREAD", "DanceSource",
    "ExportResult", "OutputError",
    "Transform", "atomic_folder", "check_folder_writable", "draw_dwpose", "draw_openpose", "export_dance", "export_folder", "fit_transform",
    "joint_confidence", "load_dance", "openpose_keypoints", "parse_size", "read_provenance", "to_model_space",
]
