"""choreo export: OpenPose JSON round trip, the OpenPose drawing scheme, CSV/JSON, atomic folders, bad input."""

from __future__ import annotations

import csv
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from choreo import export as E
from choreo import skeleton
from choreo.cli import app
from choreo.errors import MotionError
from choreo.export import openpose_json
from choreo.motion_io import read_motion

runner = CliRunner()
_J = skeleton.JOINT_INDEX

BASE = {
    "Nose": (0.0, 1.45), "Neck": (0.0, 1.0), "RShoulder": (-0.4, 0.95), "RElbow": (-0.55, 0.5),
    "RWrist": (-0.6, 0.05), "LShoulder": (0.4, 0.95), "LElbow": (0.55, 0.5), "LWrist": (0.6, 0.05),
    "MidHip": (0.0, 0.0), "RHip": (-0.2, 0.0), "RKnee": (-0.25, -0.9), "RAnkle": (-0.25, -1.8),
    "LHip": (0.2, 0.0), "LKnee": (0.25, -0.9), "LAnkle": (0.25, -1.8), "REar": (-0.15, 1.4),
    "LEar": (0.15, 1.4), "RHand": (-0.62, -0.1), "LHand": (0.62, -0.1), "RToe": (-0.3, -1.95), "LToe": (0.3, -1.95),
}  # fmt: skip


def make_dance(T: int = 90, seed: int = 0) -> np.ndarray:
    """A smooth synthetic model-space dance (y up, torso 1) whose MidHip is the mean of its hips."""
    rng = np.random.default_rng(seed)
    base = np.array([BASE[n] for n in skeleton.JOINTS], dtype=np.float64)
    t = np.arange(T)[:, None, None] / 30.0
    phase = rng.uniform(0, 2 * np.pi, (1, 21, 2))
    freq = rng.uniform(0.5, 2.0, (1, 21, 2))
    poses = base[None] + 0.12 * np.sin(2 * np.pi * freq * t + phase)
    poses[:, _J["MidHip"]] = (poses[:, _J["RHip"]] + poses[:, _J["LHip"]]) / 2
    return poses.astype(np.float32)


def save_dance(folder, name="song.locking", T=90, metadata=None):
    folder.mkdir(parents=True, exist_ok=True)
    npy = folder / f"{name}.npy"
    np.save(npy, make_dance(T))
    meta = {"style": "locking", "fps": 30.0, "frames": T, "seed": 3} if metadata is None else metadata
    (folder / f"{name}.json").write_text(json.dumps(meta))
    return npy


def round_trip(folder, dance: np.ndarray) -> np.ndarray:
    """Read an openpose-json export back with choreo's reader and undo the recorded transform:
    -> the per-joint maximum error in torso lengths (21,)."""
    motion = read_motion(folder)
    prov = E.read_provenance(folder)
    pixels = np.stack([motion.poses[..., 0], -motion.poses[..., 1]], axis=-1)  # the reader flips y up
    back = E.to_model_space(pixels, prov)
    torso = skeleton.torso_length(dance)
    return np.linalg.norm(back - dance, axis=-1).max(0) / torso


@pytest.mark.parametrize("layout", ["body25", "coco18"])
def test_openpose_json_round_trip_through_choreos_own_reader(tmp_path, layout):
    npy = save_dance(tmp_path / "in")
    dance = np.load(npy)
    result = E.export_dance(npy, "openpose-json", tmp_path / "out", layout=layout)
    files = sorted(result.folder.glob("*_keypoints.json"))
    assert len(files) == len(dance) and files[0].name == "song.locking_000000000000_keypoints.json"
    doc = json.loads(files[0].read_text())
    assert doc["version"] == 1.3 and len(doc["people"][0]["pose_keypoints_2d"]) == 3 * len(skeleton.LAYOUTS[layout])
    err = round_trip(result.folder, dance)
    # COCO-18 has no MidHip (the reader takes the mean of the hips, as this dance has it) and no toes
    carried = [j for j, n in enumerate(skeleton.JOINTS) if layout == "body25" or n not in ("RToe", "LToe")]
    assert err[carried].max() < 1e-3, dict(zip(skeleton.JOINTS, err.round(6)))
    if layout == "coco18":  # COCO-18 has no toes: the reader re-estimates them from the shin (documented)
        assert err[_J["RToe"]] > 1e-3


def test_the_folder_holds_only_frames_for_tools_that_take_every_json(tmp_path):
    # Pose2Sim lists the folder's *.json and reads each as a frame: the record is in a subfolder
    import fnmatch
    import os

    npy = save_dance(tmp_path / "in", T=12)
    result = E.export_dance(npy, "openpose-json", tmp_path / "out")
    names = fnmatch.filter(os.listdir(result.folder), "*.json")
    assert len(names) == 12 and all(n.endswith("_keypoints.json") for n in names)
    for name in names:
        assert len(json.loads((result.folder / name).read_text())["people"][0]["pose_keypoints_2d"]) == 75
    assert (result.folder / E.PROVENANCE_NAME).is_file() and E.read_provenance(result.folder)["frames"] == 12
    # a folder of an older choreo, with export.json at the top, still reads
    old = tmp_path / "old"
    old.mkdir()
    (old / "export.json").write_text((result.folder / E.PROVENANCE_NAME).read_text())
    assert E.read_provenance(old)["transform"] == E.read_provenance(result.folder)["transform"]
    with pytest.raises(E.OutputError, match="not a readable export record"):
        E.read_provenance(tmp_path / "in")


def test_force_replaces_a_folder_with_its_record_subfolder_or_an_old_top_level_record(tmp_path):
    npy = save_dance(tmp_path, T=10)
    args = ["export", str(npy), "--format", "csv", "-o", str(tmp_path / "out"), "-q"]
    assert runner.invoke(app, args).exit_code == 0
    folder = tmp_path / "out" / "song.locking-csv"
    assert sorted(p.name for p in folder.iterdir()) == ["choreo", "song.locking.csv"]
    assert runner.invoke(app, [*args, "--force"]).exit_code == 0  # choreo/ is the export's own
    (folder / E.PROVENANCE_NAME).rename(folder / E.LEGACY_PROVENANCE_NAME)  # a folder of an older choreo
    (folder / "choreo").rmdir()
    assert runner.invoke(app, [*args, "--force"]).exit_code == 0
    assert sorted(p.name for p in folder.iterdir()) == ["choreo", "song.locking.csv"]
    (folder / "NOTES.txt").write_text("the user's")
    result = runner.invoke(app, [*args, "--force"])
    assert result.exit_code == 1 and "NOTES.txt" in result.output and (folder / "NOTES.txt").is_file()


def test_round_trip_with_fps_and_size_and_travel(tmp_path):
    npy = save_dance(tmp_path / "in", T=60)
    dance = np.load(npy).astype(np.float64)
    travel = np.stack([np.linspace(0, 2, 60), np.zeros(60)], -1)
    src = E.load_dance(npy)
    src.travel = travel.astype(np.float32)
    result = E.export_dance(src, "openpose-json", tmp_path / "out", size="640x480", travel=True)
    prov = E.read_provenance(result.folder)
    assert prov["size"] == [640, 480] and prov["travel"] is True
    err = round_trip(result.folder, (dance + travel[:, None]).astype(np.float32))
    assert err.max() < 1e-3


def test_the_transform_is_one_per_dance_and_fills_the_frame(tmp_path):
    poses = make_dance(120)
    tr = E.fit_transform(poses, (512, 768), 0.05)
    px = tr.to_pixels(poses)
    assert px[..., 0].min() >= 0 and px[..., 0].max() <= 512 and px[..., 1].min() >= 0 and px[..., 1].max() <= 768
    span = px[..., 1].max() - px[..., 1].min()
    assert span > 0.75 * 768  # portrait frame, a standing dancer: the height is what limits
    np.testing.assert_allclose(tr.to_model(px), poses, atol=1e-5)


def test_confidence_of_estimated_derived_and_missing_joints(tmp_path):
    poses = make_dance(30)
    poses[5, _J["LWrist"]] = np.nan
    src = E.DanceSource(poses, estimated=np.array([n in ("RHand", "LHand") for n in skeleton.JOINTS]))
    conf = E.joint_confidence(src)
    kp, kc, names = E.openpose_keypoints(poses, conf, "body25")
    c = dict(zip(names, kc[0]))
    assert c["Nose"] == 1.0 and c["Neck"] == 1.0 and c["MidHip"] == 1.0
    assert c["REye"] == E.DERIVED_CONFIDENCE and c["LHeel"] == E.DERIVED_CONFIDENCE
    assert conf[0, _J["RHand"]] == E.ESTIMATED_CONFIDENCE
    assert kc[5, names.index("LWrist")] == 0 and np.isnan(kp[5, names.index("LWrist")]).all()
    # big and small toe straddle choreo's toe: their mean is the toe (what the reader takes back)
    mean = (kp[:, names.index("LBigToe")] + kp[:, names.index("LSmallToe")]) / 2
    np.testing.assert_allclose(mean, poses[:, _J["LToe"]], atol=1e-6)
    # the json writes a missing joint as 0, 0, 0
    result = E.export_dance(src, "openpose-json", tmp_path, layout="coco18")
    doc = json.loads(next(result.folder.glob("*_000000000005_keypoints.json")).read_text())
    i = skeleton.COCO18_NAMES.index("LWrist")
    assert doc["people"][0]["pose_keypoints_2d"][3 * i : 3 * i + 3] == [0, 0, 0]


def controlnet_loader(doc: dict) -> list:
    """What the ControlNet UIs' JSON loader (sd-webui-controlnet / controlnet_aux ``decode_json_as_poses``)
    does with a file, after its published behaviour: it reads ``canvas_width`` / ``canvas_height``
    (KeyError without them) and keeps a point only if its confidence is >= 1.0. -> each person's
    keypoints, a dropped point as None."""
    _ = doc["canvas_height"], doc["canvas_width"]
    people = []
    for person in doc.get("people", []):
        flat = person["pose_keypoints_2d"]
        people.append([(x, y) if c >= 1.0 else None for x, y, c in zip(flat[0::3], flat[1::3], flat[2::3])])
    return people


def test_the_controlnet_loader_keeps_every_limb_and_choreos_confidences_stay(tmp_path):
    poses = make_dance(10)
    poses[5, _J["LWrist"]] = np.nan
    src = E.DanceSource(poses, estimated=np.array([n in ("RHand", "LHand") for n in skeleton.JOINTS]))
    result = E.export_dance(src, "openpose-json", tmp_path, layout="coco18", size="640x480")
    files = sorted(result.folder.glob("*_keypoints.json"))
    doc = json.loads(files[0].read_text())
    assert (doc["canvas_width"], doc["canvas_height"]) == (640, 480)
    (kept,) = controlnet_loader(doc)
    drawn = [(a, b) for a, b in E.OPENPOSE_LIMBS if kept[a] is not None and kept[b] is not None]
    assert len(drawn) == 17  # the eyes (derived, 0.5 in choreo's own field) survive
    person = doc["people"][0]
    names = skeleton.COCO18_NAMES
    assert person["choreo_pose_confidence"][names.index("REye")] == E.DERIVED_CONFIDENCE
    assert person["choreo_pose_confidence"][names.index("Nose")] == 1.0
    assert person["hand_right_keypoints_2d"][3 * 9 + 2] == 1.0 and person["choreo_hand_right_confidence"] == E.ESTIMATED_CONFIDENCE
    (kept5,) = controlnet_loader(json.loads(files[5].read_text()))
    assert kept5[names.index("LWrist")] is None  # a missing joint stays 0, 0, 0


def test_choreos_reader_takes_the_true_confidences_back_from_its_openpose_export(tmp_path):
    """The triples say 1.0 for the ControlNet loader; choreo's OpenPose reader reads the true confidences
    from ``choreo_pose_confidence`` / ``choreo_hand_*_confidence`` instead (a file without them: the triples)."""
    T = 30
    poses = make_dance(T)
    conf = np.round(np.random.default_rng(5).uniform(0.2, 1.0, (T, 21)), 4)
    result = E.export_dance(E.DanceSource(poses, confidence=conf), "openpose-json", tmp_path, layout="body25")
    files = sorted(result.folder.glob("*_keypoints.json"))
    first = json.loads(files[0].read_text())["people"][0]
    assert set(first["pose_keypoints_2d"][2::3]) == {1.0}  # inflated for the ControlNet loader
    motion = read_motion(result.folder)
    # BODY_25 carries every choreo joint but the toes (the mean of its big and small toe, derived points)
    carried = [j for j, n in enumerate(skeleton.JOINTS) if n not in ("RToe", "LToe")]
    np.testing.assert_allclose(motion.confidence[:, carried], conf[:, carried], atol=1e-4)
    toes = [_J["RToe"], _J["LToe"]]
    assert (motion.confidence[:, toes] <= E.DERIVED_CONFIDENCE + 1e-6).all()
    # without choreo's fields (another tool rewrote the files) the triples are all there is
    plain = tmp_path / "plain"
    plain.mkdir()
    for f in files:
        doc = json.loads(f.read_text())
        for key in ("choreo_pose_confidence", "choreo_hand_left_confidence", "choreo_hand_right_confidence"):
            doc["people"][0].pop(key)
        (plain / f.name).write_text(json.dumps(doc))
    assert (read_motion(plain).confidence[:, carried] == 1.0).all()
    # a point removed in an editor that kept choreo's fields stays missing (filled in: confidence 0)
    edited = json.loads(files[10].read_text())
    i = skeleton.BODY25_NAMES.index("LWrist")
    edited["people"][0]["pose_keypoints_2d"][3 * i : 3 * i + 3] = [0, 0, 0]
    files[10].write_text(json.dumps(edited))
    assert read_motion(result.folder).confidence[10, _J["LWrist"]] == 0
    # a field that is there but holds no confidences is one clear error, not a guess
    edited["people"][0]["choreo_pose_confidence"] = [2.0] * 25
    files[10].write_text(json.dumps(edited))
    from choreo.errors import MotionError

    with pytest.raises(MotionError, match="choreo_pose_confidence.*25 numbers"):
        read_motion(result.folder)


def test_motion_npz_flags_and_travel(tmp_path):
    poses = make_dance(40)
    conf = np.ones((40, 21), np.float32)
    conf[:, _J["Nose"]] = 0.8
    est = np.zeros(21, bool)
    est[_J["RToe"]] = True
    root = np.stack([np.linspace(10, 30, 40), np.full(40, 5.0)], -1).astype(np.float32)
    path = tmp_path / "clip.motion.npz"
    np.savez(path, poses=poses, confidence=conf, estimated=est, norm_scale=np.float32(10), norm_root_trajectory=root, fps=np.float32(30))
    src = E.load_dance(path)
    assert src.name == "clip"
    np.testing.assert_allclose(src.travel[-1], [2.0, 0.0], atol=1e-6)
    c = E.joint_confidence(src)
    assert c[0, _J["Nose"]] == pytest.approx(0.8) and c[0, _J["RToe"]] == E.ESTIMATED_CONFIDENCE


# ------------------------------------------------------------------------------------ the drawing


def reference_draw(keypoints: np.ndarray, size) -> np.ndarray:
    """ControlNet's OpenPose annotator drawing (controlnet_aux 0.0.10 ``draw_bodypose``, as its published
    description has it), the plain way on the whole frame, RGB: the 17 limbs first, each an ellipse of
    half-width 4 filled with its colour dimmed to ``int(c * 0.6)`` (opaque), then the 18 dots of radius 4
    in full colour on top."""
    w, h = size
    canvas = np.zeros((h, w, 3), np.uint8)
    for i, (a, b) in enumerate(E.OPENPOSE_LIMBS):
        (xa, ya), (xb, yb) = keypoints[a], keypoints[b]
        length = math.hypot(xa - xb, ya - yb)
        angle = math.degrees(math.atan2(ya - yb, xa - xb))
        poly = cv2.ellipse2Poly((int((xa + xb) / 2), int((ya + yb) / 2)), (int(length / 2), 4), int(angle), 0, 360, 1)
        cv2.fillConvexPoly(canvas, poly, [int(float(c) * 0.6) for c in E.OPENPOSE_COLORS[i]])
    for i, (x, y) in enumerate(keypoints):
        cv2.circle(canvas, (int(x), int(y)), 4, E.OPENPOSE_COLORS[i], thickness=-1)
    return canvas


def controlnet_1_0_draw(keypoints: np.ndarray, size) -> np.ndarray:
    """The old order (ControlNet 1.0, choreo before issue 20): dots first, each limb blended 60 % over
    them. Kept only to show that the test below tells the two apart."""
    w, h = size
    canvas = np.zeros((h, w, 3), np.uint8)
    for i, (x, y) in enumerate(keypoints):
        cv2.circle(canvas, (int(x), int(y)), 4, E.OPENPOSE_COLORS[i], thickness=-1)
    for i, (a, b) in enumerate(E.OPENPOSE_LIMBS):
        layer = canvas.copy()
        (xa, ya), (xb, yb) = keypoints[a], keypoints[b]
        angle = math.degrees(math.atan2(ya - yb, xa - xb))
        poly = cv2.ellipse2Poly((int((xa + xb) / 2), int((ya + yb) / 2)), (int(math.hypot(xa - xb, ya - yb) / 2), 4), int(angle), 0, 360, 1)
        cv2.fillConvexPoly(layer, poly, E.OPENPOSE_COLORS[i])
        canvas = cv2.addWeighted(canvas, 0.4, layer, 0.6, 0)
    return canvas


def joint_centre_share(draw, coco: np.ndarray, size) -> float:
    """The share of drawn joints whose centre pixel ``(int(x), int(y))`` has the joint's own colour,
    over ``coco (T, 18, 2)`` pixels (RGB drawings)."""
    hits = total = 0
    for kp in coco:
        img = draw(kp)
        for i, (x, y) in enumerate(kp):
            total += 1
            hits += tuple(int(v) for v in img[int(y), int(x)]) == E.OPENPOSE_COLORS[i]
    return hits / total


def coco_pose_pixels() -> np.ndarray:
    poses = make_dance(1)
    tr = E.fit_transform(poses, (512, 768))
    kp, _, _ = E.openpose_keypoints(tr.to_pixels(poses), np.ones((1, 21)), "coco18")
    return kp[0]


def test_the_scheme_is_the_published_coco18_table():
    assert len(E.OPENPOSE_COLORS) == 18 and len(E.OPENPOSE_LIMBS) == 17
    assert E.OPENPOSE_COLORS[0] == (255, 0, 0) and E.OPENPOSE_COLORS[12] == (0, 0, 255) and E.OPENPOSE_COLORS[17] == (255, 0, 85)
    names = skeleton.COCO18_NAMES
    limbs = [(names[a], names[b]) for a, b in E.OPENPOSE_LIMBS]
    assert limbs[:4] == [("Neck", "RShoulder"), ("Neck", "LShoulder"), ("RShoulder", "RElbow"), ("RElbow", "RWrist")]
    assert limbs[12:] == [("Neck", "Nose"), ("Nose", "REye"), ("REye", "REar"), ("Nose", "LEye"), ("LEye", "LEar")]


def test_the_keypoints_go_in_coco18_order():
    poses = make_dance(1)
    kp, _, names = E.openpose_keypoints(poses, np.ones((1, 21)), "coco18")
    assert names == skeleton.COCO18_NAMES
    for k, n in enumerate(names):
        if n in _J:
            np.testing.assert_array_equal(kp[0, k], poses[0, _J[n]])


def test_drawing_matches_the_reference_scheme_pixel_for_pixel():
    kp = coco_pose_pixels()
    ours = E.draw_openpose(np.zeros((768, 512, 3), np.uint8), kp, bgr=False)
    ref = reference_draw(kp, (512, 768))
    assert (ours != ref).any(-1).sum() == 0
    bgr = E.draw_openpose(np.zeros((768, 512, 3), np.uint8), kp, bgr=True)
    np.testing.assert_array_equal(bgr[..., ::-1], ref)
    assert (controlnet_1_0_draw(kp, (512, 768)) != ref).any(-1).sum() > 100  # the old order is not it


def test_joint_dots_are_on_top_of_the_limbs():
    # the joint-centre pixels carry their joint's colour (issue 20: >= 99 %; the old order: about a third)
    poses = make_dance(60, seed=4)
    size = (512, 768)
    coco, _, _ = E.openpose_keypoints(E.fit_transform(poses, size).to_pixels(poses), np.ones((60, 21)), "coco18")
    ours = joint_centre_share(lambda kp: E.draw_openpose(np.zeros((768, 512, 3), np.uint8), kp, bgr=False), coco, size)
    old = joint_centre_share(lambda kp: controlnet_1_0_draw(kp, size), coco, size)
    assert ours >= 0.99 and old < 0.5, (ours, old)
    # where two limbs cross, the later one is drawn over the earlier, unmixed: every lit pixel of the
    # drawing has a dot colour or a dimmed limb colour
    img = E.draw_openpose(np.zeros((768, 512, 3), np.uint8), coco[0], bgr=False)
    palette = {(0, 0, 0)} | set(E.OPENPOSE_COLORS) | {tuple(int(float(c) * 0.6) for c in col) for col in E.OPENPOSE_COLORS}
    assert {tuple(int(v) for v in p) for p in img.reshape(-1, 3)} <= palette


def test_joint_dots_and_limb_colours_in_an_exported_png(tmp_path):
    # every dot alone has its keypoint's colour
    for i in range(18):
        kp = np.full((18, 2), np.nan)
        kp[i] = (100.3, 200.7)
        img = E.draw_openpose(np.zeros((300, 200, 3), np.uint8), kp, bgr=False)
        assert tuple(img[200, 100]) == E.OPENPOSE_COLORS[i] and img[200, 110].sum() == 0
    # in a written PNG, each limb's middle has its colour dimmed to 60 %
    npy = save_dance(tmp_path, T=3)
    result = E.export_dance(npy, "pose-images", tmp_path / "out")
    pngs = sorted(result.folder.glob("*.png"))
    assert len(pngs) == 3 and pngs[0].name == "song.locking_000000000000.png"
    img = cv2.imread(str(pngs[0]))[..., ::-1]
    tr = E.Transform.from_dict(E.read_provenance(result.folder)["transform"])
    kp, _, _ = E.openpose_keypoints(tr.to_pixels(np.load(npy)[:1]), np.ones((1, 21)), "coco18")
    for i, (a, b) in enumerate(E.OPENPOSE_LIMBS):
        mx, my = ((kp[0, a] + kp[0, b]) / 2).astype(int)
        expected = [int(float(c) * 0.6) for c in E.OPENPOSE_COLORS[i]]
        assert list(img[my, mx]) == expected, (i, img[my, mx], expected)


def mimicmotion_reference_draw(keypoints: np.ndarray, scores: np.ndarray, size) -> np.ndarray:
    """The dwpose look written from MimicMotion's published ``draw_pose`` (mimicmotion/dwpose/util.py),
    independently of choreo's drawer: keypoints as fractions of the frame, a canvas whose shorter side is
    2160 px, limbs in colour x (score_a x score_b) skipping any keypoint under 0.3, the whole canvas x 0.6,
    dots in colour x score for scores over 0.3, a bilinear resize to the frame and BGR -> RGB. -> RGB."""
    w, h = size
    ratio = 2160 / min(w, h) if min(w, h) != 2160 else 1
    canvas = np.zeros((int(h * ratio), int(w * ratio), 3), np.uint8)
    H, W = canvas.shape[:2]
    frac = keypoints / np.array([w, h], dtype=np.float64)
    scores = scores.astype(np.float32)
    for i, (a, b) in enumerate(E.OPENPOSE_LIMBS):
        if scores[a] < 0.3 or scores[b] < 0.3 or not (np.isfinite(frac[a]).all() and np.isfinite(frac[b]).all()):
            continue
        xs, ys = frac[[a, b], 0] * float(W), frac[[a, b], 1] * float(H)
        length = ((ys[0] - ys[1]) ** 2 + (xs[0] - xs[1]) ** 2) ** 0.5
        angle = math.degrees(math.atan2(ys[0] - ys[1], xs[0] - xs[1]))
        poly = cv2.ellipse2Poly((int(np.mean(xs)), int(np.mean(ys))), (int(length / 2), 4), int(angle), 0, 360, 1)
        cv2.fillConvexPoly(canvas, poly, [int(c * (scores[a] * scores[b])) for c in E.OPENPOSE_COLORS[i]])
    canvas = (canvas * 0.6).astype(np.uint8)
    for i in range(18):
        if scores[i] > 0.3 and np.isfinite(frac[i]).all():
            cv2.circle(canvas, (int(frac[i, 0] * W), int(frac[i, 1] * H)), 4, [int(c * scores[i]) for c in E.OPENPOSE_COLORS[i]], thickness=-1)
    return cv2.cvtColor(cv2.resize(canvas, (w, h)), cv2.COLOR_BGR2RGB)


def test_the_dwpose_look_is_mimicmotions_drawing_pixel_for_pixel():
    poses = make_dance(3, seed=7)
    for size in ((512, 768), (576, 1024), (640, 360)):
        tr = E.fit_transform(poses, size)
        coco, conf, _ = E.openpose_keypoints(tr.to_pixels(poses), np.ones((3, 21)), "coco18")
        rng = np.random.default_rng(size[0])
        for t in range(len(coco)):
            scores = rng.uniform(0.2, 1.0, 18)  # some under 0.3: left out, with their limbs (exactly 0.3 is
            # ill-defined in MimicMotion: a limb is drawn from a keypoint that is not; choreo draws neither)
            ref = mimicmotion_reference_draw(coco[t], scores, size)
            ours = E.draw_dwpose(np.zeros((size[1], size[0], 3), np.uint8), coco[t], scores, bgr=False)
            assert (ours != ref).any(-1).sum() == 0, (size, t, (ours != ref).any(-1).sum())
            bgr = E.draw_dwpose(np.zeros((size[1], size[0], 3), np.uint8), coco[t], scores, bgr=True)
            np.testing.assert_array_equal(bgr[..., ::-1], ref)


def test_the_dwpose_look_swaps_red_and_blue_thins_the_sticks_and_dims_by_confidence():
    nose = np.full((18, 2), np.nan)
    nose[0] = (200.3, 300.6)
    openpose = E.draw_openpose(np.zeros((768, 512, 3), np.uint8), nose, bgr=False)
    dwpose = E.draw_dwpose(np.zeros((768, 512, 3), np.uint8), nose, np.ones(18), bgr=False)
    assert tuple(openpose[300, 200]) == (255, 0, 0) and tuple(dwpose[300, 200]) == (0, 0, 255)  # the nose: red, blue
    half = E.draw_dwpose(np.zeros((768, 512, 3), np.uint8), nose, np.full(18, 0.5), bgr=False)
    assert tuple(half[300, 200]) == (0, 0, 127)  # a dot in its colour times its confidence
    gone = E.draw_dwpose(np.zeros((768, 512, 3), np.uint8), nose, np.full(18, 0.3), bgr=False)
    assert gone.sum() == 0  # 0.3 and under: not drawn (choreo's rule where MimicMotion's is ill-defined)
    # a long horizontal limb (neck - right shoulder): 9 px thick in the OpenPose look, about 2 in dwpose
    kp = np.full((18, 2), np.nan)
    kp[1], kp[2] = (100.0, 400.0), (400.0, 400.0)
    thick = (E.draw_openpose(np.zeros((768, 512, 3), np.uint8), kp, bgr=False)[:, 250].sum(-1) > 0).sum()
    thin = E.draw_dwpose(np.zeros((768, 512, 3), np.uint8), kp, np.ones(18), bgr=False)[:, 250]
    assert thick == 9 and 1 <= (thin.sum(-1) > 0).sum() <= 3
    assert thin.max() <= int(255 * 0.6)  # the limb's colour, dimmed to 60 %, blended by the resize


def test_exports_in_the_dwpose_look_and_a_bad_look_is_one_line(tmp_path):
    npy = save_dance(tmp_path, T=3)
    images = E.export_dance(npy, "pose-images", tmp_path / "out", look="dwpose")
    record = E.read_provenance(images.folder)
    assert record["look"] == "dwpose" and "MimicMotion" in record["drawing"]
    tr = E.Transform.from_dict(record["transform"])
    coco, conf, _ = E.openpose_keypoints(tr.to_pixels(np.load(npy)[:1]), np.ones((1, 21)), "coco18")
    png = cv2.imread(str(sorted(images.folder.glob("*.png"))[0]))[..., ::-1]
    np.testing.assert_array_equal(png, mimicmotion_reference_draw(coco[0], conf[0], (512, 768)))
    video = E.export_dance(npy, "pose-video", tmp_path / "out", look="dwpose")
    assert "yuv420p(tv, bt709, progressive)" in _stream_colour(video.folder / "song.locking.mp4")
    result = runner.invoke(app, ["export", str(npy), "--format", "pose-images", "--look", "dw"])
    assert result.exit_code == 1 and "unknown --look 'dw'" in result.output and "Traceback" not in result.output
    result = runner.invoke(app, ["export", str(npy), "--format", "csv", "--look", "dwpose"])
    assert result.exit_code == 1 and "has no drawing" in result.output
    result = runner.invoke(app, ["export", str(npy), "--format", "pose-images", "--look", "dwpose", "-o", str(tmp_path / "cli")])
    assert result.exit_code == 0, result.output
    assert E.read_provenance(tmp_path / "cli" / "song.locking-pose-images")["look"] == "dwpose"


def test_the_pose_videos_openpose_frames_are_the_drawing_in_bt709():
    """The pose video draws the OpenPose look as palette indices and looks Y, Cb, Cr up in tables, only
    inside the dancer's box: the same I420 as converting the colour drawing pixel by pixel, within a level."""
    from choreo.export.openpose_draw import pose_frames
    from choreo.export.pose_video import openpose_i420_bt709
    from choreo.video.encode import bgr_to_i420_bt709

    T, size = 40, (512, 768)
    poses = make_dance(T, seed=2) * np.array([1.6, 1.0])  # wide arms: the box changes from frame to frame
    coco, _, _ = E.openpose_keypoints(E.fit_transform(poses, size).to_pixels(poses), np.ones((T, 21)), "coco18")
    coco[10, 4] = np.nan  # a missing wrist
    coco[11] = np.nan  # no dancer at all
    coco[12, :, 0] += 400  # half the dancer off the frame
    worst = 0
    for t, (bgr, i420) in enumerate(zip(pose_frames(coco, size), openpose_i420_bt709(coco, size))):
        diff = np.abs(bgr_to_i420_bt709(bgr).astype(int) - i420.astype(int))
        worst = max(worst, int(diff.max()))
        assert i420.shape == (size[0] * size[1] * 3 // 2,)
    assert worst <= 1


def test_pose_video_has_the_resampled_frame_count(tmp_path):
    npy = save_dance(tmp_path, T=60)
    result = E.export_dance(npy, "pose-video", tmp_path / "out", fps=15)
    mp4 = result.folder / "song.locking.mp4"
    cap = cv2.VideoCapture(str(mp4))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    assert n == result.frames == 30 and E.read_provenance(result.folder)["fps"] == 15


def _stream_colour(mp4: Path) -> str:
    """The colour description ffmpeg reports for the video stream: what a player reads (ffprobe is not
    installed here; ``ffmpeg -i`` prints the same fields, "yuv420p(tv, bt709, progressive)")."""
    import imageio_ffmpeg

    info = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(mp4)], capture_output=True, text=True).stderr
    (line,) = [x for x in info.splitlines() if "Video:" in x]
    return line


def _first_frame_rgb(mp4: Path, size, matrix: str) -> np.ndarray:
    """Frame 0 decoded to RGB by ffmpeg as a player would: with ``matrix`` ("auto": the stream's tags)."""
    import imageio_ffmpeg

    w, h = size
    vf = "format=rgb24" if matrix == "auto" else f"scale=in_color_matrix={matrix}:in_range=tv,format=rgb24"
    raw = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-loglevel", "error", "-i", str(mp4), "-frames:v", "1", "-vf", vf,
                          "-f", "rawvideo", "-"], capture_output=True, check=True).stdout
    return np.frombuffer(raw, np.uint8)[: w * h * 3].reshape(h, w, 3)


def test_pose_video_is_bt709_and_says_so(tmp_path):
    """The pose video is converted with the BT.709 matrix and tagged bt709 (primaries, transfer, matrix)
    in tv range, in the H.264 stream and in the MP4's colr box: a player that honours the tags, one that
    assumes BT.709 (as players do for HD), and OpenCV all get the drawing's colours back (measured at the
    dots' centres: at most 7 levels off, 1.7 on average; decoded as BT.601: 25 and 8.4)."""
    size = (512, 768)
    npy = save_dance(tmp_path, T=4)
    result = E.export_dance(npy, "pose-video", tmp_path / "out", size=size)
    mp4 = result.folder / "song.locking.mp4"
    assert "yuv420p(tv, bt709, progressive)" in _stream_colour(mp4)
    data = mp4.read_bytes()
    colr = data.find(b"colrnclx")
    assert colr > 0 and data[colr + 8 : colr + 15] == bytes([0, 1, 0, 1, 0, 1, 0])  # primaries, transfer, matrix 1; not full range
    tr = E.Transform.from_dict(E.read_provenance(result.folder)["transform"])
    kp, _, _ = E.openpose_keypoints(tr.to_pixels(np.load(npy)[:1]), np.ones((1, 21)), "coco18")
    drawn = E.draw_openpose(np.zeros((size[1], size[0], 3), np.uint8), kp[0], bgr=False)
    centres = [(int(y), int(x)) for x, y in kp[0]]  # the dots' centres: flat colour, away from edges
    want = np.array([drawn[c] for c in centres], int)
    cap = cv2.VideoCapture(str(mp4))
    ok, bgr = cap.read()
    cap.release()
    decoded = {"tags": _first_frame_rgb(mp4, size, "auto"), "bt709": _first_frame_rgb(mp4, size, "bt709"), "opencv": bgr[..., ::-1]}
    for how, img in decoded.items():
        got = np.array([img[c] for c in centres], int)
        err = np.abs(got - want)
        assert err.max() <= 8 and err.mean() <= 2.5, (how, err.max(), err.mean())  # 4:2:0 chroma on 9-px dots, x264
    # a player that decodes it as BT.601 is off by much more: the test tells the matrices apart
    bt601 = np.array([_first_frame_rgb(mp4, size, "bt601")[c] for c in centres], int)
    assert np.abs(bt601 - want).max() > 15 and np.abs(bt601 - want).mean() > 5  # measured: 25 and 8.4


def test_the_bt709_conversion_is_the_published_matrix(tmp_path):
    """Flat patches through the encoder, losslessly (crf 0), and the decoded Y, Cb, Cr planes read as they
    are: BT.709 in 8-bit tv range, Y = 16 + 219 (0.2126 R + 0.7152 G + 0.0722 B) / 255, Cb and Cr 128 +- 112."""
    import imageio_ffmpeg

    from choreo.video import encode_h264

    expected = {(255, 0, 0): (63, 102, 240), (0, 255, 0): (173, 42, 26), (0, 0, 255): (32, 240, 118),
                (255, 255, 255): (235, 128, 128), (0, 0, 0): (16, 128, 128), (255, 85, 0): (115, 74, 206)}
    w, h = 16 * len(expected), 16
    frame = np.zeros((h, w, 3), np.uint8)
    for k, rgb in enumerate(expected):
        frame[:, 16 * k : 16 * (k + 1)] = rgb[::-1]  # BGR
    mp4 = tmp_path / "patches.mp4"
    encode_h264([frame] * 2, mp4, (w, h), 30.0, 2, preset="ultrafast", crf=0, colour="bt709")
    raw = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-loglevel", "error", "-i", str(mp4), "-frames:v", "1",
                          "-f", "rawvideo", "-pix_fmt", "yuv420p", "-"], capture_output=True, check=True).stdout
    y = np.frombuffer(raw[: w * h], np.uint8).reshape(h, w)
    cb = np.frombuffer(raw[w * h : w * h * 5 // 4], np.uint8).reshape(h // 2, w // 2)
    cr = np.frombuffer(raw[w * h * 5 // 4 : w * h * 3 // 2], np.uint8).reshape(h // 2, w // 2)
    for k, (rgb, yuv) in enumerate(expected.items()):
        got = (int(y[8, 16 * k + 8]), int(cb[4, 8 * k + 4]), int(cr[4, 8 * k + 4]))
        assert max(abs(a - b) for a, b in zip(got, yuv)) <= 1, (rgb, got, yuv)
    with pytest.raises(E.OutputError, match="colour matrix"):
        encode_h264([frame], tmp_path / "x.mp4", (w, h), 30.0, 1, colour="srgb")


# ------------------------------------------------------------------------------------ csv and json


def test_csv_header_and_one_row_per_frame(tmp_path):
    npy = save_dance(tmp_path, T=75)
    result = runner.invoke(app, ["export", str(npy), "--format", "csv", "-o", str(tmp_path / "out"), "-q"])
    assert result.exit_code == 0, result.output
    with open(tmp_path / "out" / "song.locking-csv" / "song.locking.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0][:5] == ["frame", "time_s", "Nose_x_px", "Nose_y_px", "Nose_conf"] and len(rows[0]) == 2 + 3 * 21
    assert rows[0][-3:] == ["LToe_x_px", "LToe_y_px", "LToe_conf"]
    assert len(rows) - 1 == 75 and rows[-1][0] == "74" and float(rows[-1][1]) == pytest.approx(74 / 30)
    assert {r[4] for r in rows[1:]} == {"1.0000"}
    prov = json.loads((tmp_path / "out" / "song.locking-csv" / "choreo" / "export.json").read_text())
    assert prov["source_metadata"]["style"] == "locking" and prov["frames"] == 75 and prov["size"] == [512, 768]


def test_csv_confidence_of_estimated_and_missing_joints(tmp_path):
    poses = make_dance(10)
    poses[3, _J["LWrist"]] = np.nan
    src = E.DanceSource(poses, estimated=np.array([n == "RHand" for n in skeleton.JOINTS]))
    result = E.export_dance(src, "csv", tmp_path)
    with open(next(result.folder.glob("*.csv"))) as f:
        rows = list(csv.DictReader(f))
    assert float(rows[0]["RHand_conf"]) == E.ESTIMATED_CONFIDENCE and float(rows[0]["Neck_conf"]) == 1.0
    assert rows[3]["LWrist_x_px"] == "" and float(rows[3]["LWrist_conf"]) == 0


def test_json_export_names_the_joints(tmp_path):
    npy = save_dance(tmp_path, T=20)
    result = E.export_dance(npy, "json", tmp_path / "out", fps=10)
    doc = json.loads((result.folder / "song.locking.json").read_text())
    assert doc["joints"] == list(skeleton.JOINTS) and len(doc["frames"]) == result.frames == 7
    assert doc["frames"][1]["time"] == pytest.approx(0.1) and len(doc["frames"][0]["keypoints"]) == 21
    assert doc["frames"][0]["confidence"] == [1.0] * 21 and doc["time_units"] == "seconds"


# ------------------------------------------------------------------------------------ bad input


def _error_lines(result):
    return [line for line in result.output.splitlines() if line.startswith("error:")]


def test_bad_options_are_one_red_line(tmp_path):
    npy = save_dance(tmp_path)
    for args, words in (
        (["--format", "gif"], "unknown --format"),
        (["--format", "csv", "--size", "big"], "--size"),
        (["--format", "csv", "--size", "511x768"], "even"),
        (["--format", "csv", "--layout", "mpi15"], "--layout"),
        (["--format", "pose-video", "--fps", "0"], "--fps"),
        ([], "--format is required"),
    ):
        result = runner.invoke(app, ["export", str(npy), *args, "-o", str(tmp_path / "out")])
        assert result.exit_code == 1, (args, result.output)
        lines = _error_lines(result)
        assert len(lines) == 1 and words in lines[0], (args, result.output)
        assert "Traceback" not in result.output
    assert not (tmp_path / "out").exists()


def test_unwritable_folder_is_one_red_line(tmp_path):
    npy = save_dance(tmp_path)
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    result = runner.invoke(app, ["export", str(npy), "--format", "csv", "-o", str(blocker / "sub")])
    assert result.exit_code == 1 and len(_error_lines(result)) == 1 and "not a folder" in result.output


def test_files_that_are_not_dances_are_reported_and_the_batch_goes_on(tmp_path):
    good = save_dance(tmp_path)
    text = tmp_path / "notes.npy"
    text.write_text("not numpy")
    wrong = tmp_path / "wrong.npy"
    np.save(wrong, np.zeros((10, 17, 2), np.float32))
    other = tmp_path / "song.wav"
    other.write_bytes(b"RIFF")
    result = runner.invoke(app, ["export", str(text), str(good), str(wrong), str(other), "--format", "json", "-o", str(tmp_path / "out"), "-q"])
    assert result.exit_code == 1
    assert "3 of 4 dance(s) failed" in result.output
    for name in ("notes.npy", "wrong.npy", "song.wav"):
        assert name in result.output
    assert "not a dance" in result.output and "Traceback" not in result.output
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["song.locking-json"]


def test_a_folder_is_complete_or_absent_and_needs_force(tmp_path, monkeypatch):
    npy = save_dance(tmp_path, T=30)
    out = tmp_path / "out"
    E.export_dance(npy, "openpose-json", out)
    folder = out / "song.locking-openpose-json"
    assert len(list(folder.glob("*_keypoints.json"))) == 30
    with pytest.raises(E.OutputError, match="already exists"):
        E.export_dance(npy, "openpose-json", out)

    calls = {"n": 0}
    real = openpose_json._triples

    def failing(*a):
        calls["n"] += 1
        if calls["n"] == 10:
            raise KeyboardInterrupt
        return real(*a)

    monkeypatch.setattr(openpose_json, "_triples", failing)
    with pytest.raises(KeyboardInterrupt):
        E.export_dance(npy, "openpose-json", out, force=True)
    monkeypatch.undo()
    assert sorted(p.name for p in out.iterdir()) == ["song.locking-openpose-json"]  # the old one, no temp left
    assert len(list(folder.glob("*_keypoints.json"))) == 30
    E.export_dance(npy, "openpose-json", out, force=True, fps=15)
    assert len(list(folder.glob("*_keypoints.json"))) == 15 and sorted(p.name for p in out.iterdir()) == ["song.locking-openpose-json"]


def test_exports_go_beside_the_dance_unless_o_says_where(tmp_path, monkeypatch):
    # one rule, as `generate --export`: the export folder goes beside the dance, not into the current folder
    npy = save_dance(tmp_path / "dances", T=10)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    result = runner.invoke(app, ["export", str(npy), "--format", "csv", "-q"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "dances" / "song.locking-csv" / "song.locking.csv").is_file() and not any(elsewhere.iterdir())
    assert result.output.strip().endswith("song.locking-csv")
    assert E.export_dance(npy, "json").folder == tmp_path / "dances" / "song.locking-json"  # the API's default too
    result = runner.invoke(app, ["export", str(npy), "--format", "csv", "-q", "-o", "out"])
    assert result.exit_code == 0 and (elsewhere / "out" / "song.locking-csv").is_dir()


def test_export_command_has_help_with_examples():
    result = runner.invoke(app, ["export", "--help"], terminal_width=100)
    assert result.exit_code == 0 and "choreo export " in result.output.split("Examples", 1)[1]


def test_generate_export_writes_the_dance_and_its_export(tmp_path):
    from choreo.synth import example_song, write_wav

    song = tmp_path / "song.wav"
    write_wav(song, example_song(seconds=6, bpm=112, sr=22050, seed=5), 22050)
    out = tmp_path / "out"
    result = runner.invoke(app, ["generate", str(song), "--style", "popping", "--seed", "1", "-o", str(out), "-q", "--export", "openpose-json"])
    assert result.exit_code == 0, result.output
    folder = out / "song.popping-openpose-json"
    dance = np.load(out / "song.popping.npy")
    assert len(list(folder.glob("*_keypoints.json"))) == len(dance)
    assert E.read_provenance(folder)["source_metadata"]["style"] == "popping"
    bad = runner.invoke(app, ["generate", str(song), "--style", "popping", "-o", str(tmp_path / "b"), "--export", "gif"])
    assert bad.exit_code == 1 and "unknown --export" in bad.output and not (tmp_path / "b").exists()


def test_a_missing_dance_is_one_line_and_the_batch_goes_on(tmp_path):
    """A missing dance is said in one line before any progress bar (none is drawn when nothing is left to
    export); in a batch the others are exported and the missing one is listed at the end."""
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    run = subprocess.run([sys.executable, "-m", "choreo.cli", "export", "nosuch.npy", "--format", "csv"], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 1 and run.stderr == "error: nosuch.npy: no such dance file\n", run
    npy = save_dance(tmp_path, T=30)
    result = runner.invoke(app, ["export", str(tmp_path / "nosuch.npy"), str(npy), "--format", "csv", "-o", str(tmp_path / "out"), "-q"])
    assert result.exit_code == 1
    assert (tmp_path / "out" / "song.locking-csv" / "song.locking.csv").is_file()
    assert "nosuch.npy: no such dance file" in result.output


# ------------------------------------------------------------------ temporaries (issue 21 item 8)


def test_a_killed_exports_temporary_is_named_for_its_process_and_swept_by_the_next(tmp_path):
    """kill -9 in the middle of an export (the Python API, which writes beside the final folder) leaves its
    ``.part`` folder; it carries the dead process's id, so the next export there removes it."""
    npy = save_dance(tmp_path / "in", T=20)
    out = tmp_path / "out"
    script = ("import os, signal, sys\n"
              "from choreo.export import export_dance\n"
              "def progress(done, total):\n"
              "    if done >= 3:\n"
              "        os.kill(os.getpid(), signal.SIGKILL)\n"
              "export_dance(sys.argv[1], 'openpose-json', sys.argv[2], progress=progress)\n")
    killed = subprocess.run([sys.executable, "-c", script, str(npy), str(out)], capture_output=True, text=True, timeout=120,
                            env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert killed.returncode == -9, killed.stderr
    (left,) = list(out.iterdir())
    assert left.name.startswith(".song.locking-openpose-json.choreo-") and left.name.endswith(".part") and any(left.iterdir())
    result = E.export_dance(npy, "openpose-json", out)
    assert sorted(p.name for p in out.iterdir()) == ["song.locking-openpose-json"] and result.files == 20


def test_force_over_a_linked_export_folder_replaces_its_target_and_keeps_the_link(tmp_path):
    npy = save_dance(tmp_path / "in", T=10)
    out = tmp_path / "out"
    target = E.export_dance(npy, "csv", tmp_path / "elsewhere").folder
    (target / "choreo" / "export.json").write_text("{}")
    out.mkdir()
    (out / target.name).symlink_to(target)
    E.export_dance(npy, "csv", out, force=True)
    assert [p.name for p in out.iterdir()] == [target.name] and (out / target.name).is_symlink()  # no .old link left
    assert [p.name for p in target.parent.iterdir()] == [target.name] and E.read_provenance(target)["frames"] == 10


# ------------------------------------------------------------------ values no export can write (issue 21 item 11)


def _bad_dance(folder, kind):
    npy = save_dance(folder, T=30)
    poses = np.load(npy).astype(np.float64)
    if kind == "inf":
        poses[4:6, :2] = np.inf
    elif kind == "-inf and NaN":
        poses[3, 5, 0], poses[7] = -np.inf, np.nan
    elif kind == "1e30":
        poses[2, 4, 1] = 1e30
    elif kind == "1e40 float64":  # inf once cast to float32: still called out of range, not infinite
        poses[2, 4, 1] = -1e40
    elif kind == "travel":
        meta = json.loads(npy.with_suffix(".json").read_text())
        meta["root_trajectory"] = [[0.0, 0.0]] * 29 + [[1e30, 0.0]]
        npy.with_suffix(".json").write_text(json.dumps(meta))
    np.save(npy, poses if kind == "1e40 float64" else poses.astype(np.float32))
    return npy


@pytest.mark.parametrize("kind, said", [
    ("inf", "8 coordinates are infinite"),
    ("-inf and NaN", "1 coordinate is infinite"),
    ("1e30", "coordinates up to 1e+30, out of range for a dancer"),
    ("1e40 float64", "coordinates up to 1e+40, out of range"),
    ("travel", "'root_trajectory' values up to 1e+30, out of range"),
])
def test_infinite_or_huge_coordinates_are_refused_in_one_line_as_render_does(tmp_path, kind, said):
    npy = _bad_dance(tmp_path / "in", kind)
    result = runner.invoke(app, ["export", str(npy), "--format", "csv", "-o", str(tmp_path / "out")])
    lines = result.output.strip().splitlines()
    assert result.exit_code == 1 and len(lines) == 1 and said in lines[0], result.output
    assert lines[0].startswith(f"error: {npy}: ") and (kind != "travel" or f"{npy.with_suffix('.json')}: " in lines[0])
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
    if kind in ("inf", "1e30"):  # the same words as render's
        rendered = runner.invoke(app, ["render", str(npy), "-o", str(tmp_path / "x.mp4")])
        assert rendered.exit_code == 1 and said in rendered.output, rendered.output
    with pytest.raises(MotionError, match=re.escape(said)):
        E.export_dance(npy, "openpose-json", tmp_path / "api")
