"""The 21-joint layout, converters, projection, mirroring and model space, on real clips and known signals."""

from __future__ import annotations

import numpy as np
import pytest

from choreo import skeleton as sk
from choreo.errors import MotionError

J = sk.JOINT_INDEX


def _pack(shared_data, rel: str) -> dict:
    with np.load(shared_data / "coach-v1" / rel) as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def aist(shared_data):
    return _pack(shared_data, "hiphop/aist-hiphop-d22-mmh0.npz")


@pytest.fixture(scope="module")
def motorica(shared_data):
    return _pack(shared_data, "popping/motorica-popping-d01.npz")


# ---------------------------------------------------------------------------------------------- layout


def test_layout_is_the_papers_21_joints():
    assert len(sk.JOINTS) == sk.NUM_JOINTS == 21
    assert sk.JOINTS[:3] == ("Nose", "Neck", "RShoulder") and sk.JOINTS[-1] == "LToe"
    assert all(sk.JOINTS[i] == n for n, i in sk.JOINT_INDEX.items())
    assert sk.LEFT | sk.RIGHT | sk.CENTER == set(range(21))
    assert not (sk.LEFT & sk.RIGHT or sk.LEFT & sk.CENTER or sk.RIGHT & sk.CENTER)
    assert sk.CENTER == {J["Nose"], J["Neck"], J["MidHip"]}


def test_mirror_permutation_swaps_sides_and_is_an_involution():
    perm = np.array(sk.MIRROR)
    assert (perm[perm] == np.arange(21)).all()
    for i, j in enumerate(perm):
        a, b = sk.JOINTS[i], sk.JOINTS[j]
        if i in sk.CENTER:
            assert i == j
        else:
            assert a[0] != b[0] and a[1:] == b[1:]


def test_bones_form_one_tree_over_all_joints():
    assert len(sk.BONES) == 20
    seen = {J["Neck"]}
    for _ in range(21):
        for a, b in sk.BONES:
            if a in seen or b in seen:
                seen |= {a, b}
    assert seen == set(range(21))


# ------------------------------------------------------------------------------------------- converters


def test_coco_clip_gets_exact_midpoints_and_flags_only_estimates(aist):
    kp, names = aist["keypoints"], list(aist["joint_names"])
    # Build a pure COCO-17 array from the pack clip and convert it with the named converter.
    coco = kp[:, [names.index(n) for n in sk.COCO17_NAMES]]
    poses, conf, estimated = sk.from_coco(coco, n=17)
    assert poses.shape == (len(kp), 21, 2) and conf.shape == (len(kp), 21)
    col = lambda n: coco[:, sk.COCO17_NAMES.index(n)]  # noqa: E731
    np.testing.assert_allclose(poses[:, J["Neck"]], (col("LShoulder") + col("RShoulder")) / 2, rtol=0, atol=1e-3)
    np.testing.assert_allclose(poses[:, J["MidHip"]], (col("LHip") + col("RHip")) / 2, rtol=0, atol=1e-3)
    # The pack's own Neck/MidHip are the same midpoints.
    np.testing.assert_allclose(poses[:, J["Neck"]], kp[:, names.index("Neck")], atol=1e-3)
    assert {sk.JOINTS[i] for i in np.flatnonzero(estimated)} == {"RHand", "LHand", "RToe", "LToe"}
    hand = col("RWrist") + sk.HAND_FOREARM_RATIO * (col("RWrist") - col("RElbow"))
    np.testing.assert_allclose(poses[:, J["RHand"]], hand, atol=1e-3)
    assert np.isfinite(poses).all()


def test_body25_toes_are_the_mean_of_big_and_small_toe(shared_data):
    idol = _pack(shared_data, "idol/video2bvh-idol-cxk.npz")
    poses, conf, estimated = sk.from_body25(idol["keypoints"], idol["confidence"])
    names = list(idol["joint_names"])
    big, small = idol["keypoints"][:, names.index("LBigToe")], idol["keypoints"][:, names.index("LSmallToe")]
    both = np.isfinite(big).all(-1) & np.isfinite(small).all(-1)
    np.testing.assert_allclose(poses[both, J["LToe"]], (big[both] + small[both]) / 2, atol=1e-3)
    assert {sk.JOINTS[i] for i in np.flatnonzero(estimated)} == {"RHand", "LHand"}
    # Undetected parts (confidence 0) stay missing in the conversion.
    missing = idol["confidence"][:, names.index("REar")] == 0
    assert missing.any() and np.isnan(poses[missing, J["REar"]]).all() and (conf[missing, J["REar"]] == 0).all()


def test_mocap_head_estimates_face_the_front(motorica):
    poses, conf, estimated = sk.convert(motorica["keypoints"], motorica["joint_names"], motorica["confidence"])
    names = list(motorica["joint_names"])
    head = motorica["keypoints"][:, names.index("Head")]
    assert {sk.JOINTS[i] for i in np.flatnonzero(estimated)} == {"Nose", "REar", "LEar"}
    # Frame 0 faces +z by construction of the pack: the nose is in front, the left ear at +x.
    assert poses[0, J["Nose"], 2] > head[0, 2] + 0.05
    assert poses[0, J["LEar"], 0] > head[0, 0] > poses[0, J["REar"], 0]
    # The ears sit symmetrically about the head centre, 2 x 0.14 torso apart.
    np.testing.assert_allclose((poses[:, J["REar"]] + poses[:, J["LEar"]]) / 2, head, atol=1e-5)
    torso = sk.torso_length(poses)
    spacing = np.linalg.norm(poses[:, J["LEar"]] - poses[:, J["REar"]], axis=-1)
    np.testing.assert_allclose(spacing, 2 * sk.EAR_HALF_SPACING * torso, rtol=1e-4)


def test_convert_rejects_a_source_without_the_limbs():
    kp = np.zeros((4, 3, 2))
    with pytest.raises(MotionError, match="RWrist"):
        sk.convert(kp, ["Nose", "Neck", "MidHip"])
    with pytest.raises(MotionError, match="duplicate"):
        sk.convert(kp, ["Nose", "Nose", "MidHip"])


# ------------------------------------------------------------------------------------ mirror and project


def test_mirror_twice_is_the_identity(aist, motorica):
    p2, _, _ = sk.from_coco(aist["keypoints"][:, [list(aist["joint_names"]).index(n) for n in sk.COCO17_NAMES]])
    p3, _, _ = sk.convert(motorica["keypoints"], motorica["joint_names"])
    for p in (p2, p3):
        np.testing.assert_allclose(sk.mirror(sk.mirror(p)), p, rtol=0, atol=1e-6 * np.nanmax(np.abs(p)) * 10)
        m = sk.mirror(p)
        # The new left wrist is the old right wrist reflected about the mean hip x; heights unchanged.
        axis = np.nanmean(p[:, J["MidHip"], 0])
        np.testing.assert_allclose(m[:, J["LWrist"], 0], 2 * axis - p[:, J["RWrist"], 0], rtol=1e-5)
        np.testing.assert_array_equal(m[:, J["LWrist"], 1:], p[:, J["RWrist"], 1:])
        np.testing.assert_array_equal(m[:, J["Nose"], 1:], p[:, J["Nose"], 1:])
        # A dancer facing the camera still has the left shoulder on the image's right.
        before = p[:, J["LShoulder"], 0] > p[:, J["RShoulder"], 0]
        after = m[:, J["LShoulder"], 0] > m[:, J["RShoulder"], 0]
        assert (before == after).all()
        np.testing.assert_allclose(sk.bone_lengths(m), sk.bone_lengths(p)[:, _mirrored_bones()], rtol=1e-4, atol=1e-4)


def _mirrored_bones() -> list[int]:
    index = {bone: i for i, bone in enumerate(sk.BONES)}
    return [index[(sk.MIRROR[a], sk.MIRROR[b])] for a, b in sk.BONES]


def test_project_front_view_and_yaw(motorica):
    j3, _, _ = sk.convert(motorica["keypoints"], motorica["joint_names"])
    front = sk.project(j3)
    np.testing.assert_array_equal(front, j3[..., :2])
    np.testing.assert_allclose(sk.project(j3, 360.0), front, atol=1e-5)
    back = sk.project(j3, 180.0)
    # Seen from behind, the dancer's left shoulder is on the image's left at frame 0.
    assert front[0, J["LShoulder"], 0] > front[0, J["RShoulder"], 0]
    assert back[0, J["LShoulder"], 0] < back[0, J["RShoulder"], 0]
    np.testing.assert_array_equal(back[..., 1], front[..., 1])  # yaw never changes heights
    side = sk.project(j3, 90.0)
    # A quarter turn shows the depth: at frame 0 the shoulders (which span x) nearly coincide in x.
    assert abs(side[0, J["LShoulder"], 0] - side[0, J["RShoulder"], 0]) < 0.3 * abs(
        front[0, J["LShoulder"], 0] - front[0, J["RShoulder"], 0]
    )


# ---------------------------------------------------------------------------------------- model space


def test_normalize_denormalize_round_trip(aist, motorica):
    p2 = -aist["keypoints"][:, [list(aist["joint_names"]).index(n) for n in sk.COCO17_NAMES]]  # y up
    p2, _, _ = sk.from_coco(p2)
    j3, _, _ = sk.convert(motorica["keypoints"], motorica["joint_names"])
    for p in (p2, sk.project(j3)):
        normed, params = sk.normalize(p)
        assert normed.shape == p.shape and normed.dtype == np.float32
        assert sk.torso_length(normed) == pytest.approx(1.0, rel=1e-5)
        back = sk.denormalize(normed, params)
        np.testing.assert_allclose(back, p, atol=1e-5 * params.scale * 10)
        again = sk.NormParams.from_dict(params.to_dict())
        np.testing.assert_allclose(sk.denormalize(normed, again), back, atol=1e-6 * params.scale)
        # Travel is removed: the model-space hips stay within about a torso of the origin.
        hips = normed[:, J["MidHip"]]
        assert np.abs(hips).max() < 1.5
        assert np.ptp(p[:, J["MidHip"], 0]) / params.scale > np.ptp(hips[:, 0])


def test_denormalize_without_params_gives_a_standard_size():
    rng = np.random.default_rng(0)
    normed = rng.normal(size=(10, 21, 2)).astype(np.float32)
    normed[:, J["MidHip"]] = 0
    normed[:, J["Neck"]] = (0, 1)
    poses = sk.denormalize(normed)
    assert sk.torso_length(poses) == pytest.approx(sk.STANDARD_TORSO)
    np.testing.assert_allclose(poses[:, J["MidHip"]], [[0, sk.STANDARD_ROOT_HEIGHT]] * 10, atol=1e-6)


def test_bone_lengths_of_converted_mocap_are_stable(motorica):
    j3, _, _ = sk.convert(motorica["keypoints"], motorica["joint_names"], motorica["confidence"])
    lengths = sk.bone_lengths(j3)
    assert lengths.shape == (len(j3), len(sk.BONES))
    variation = lengths.std(0) / lengths.mean(0)
    names = [f"{sk.JOINTS[a]}-{sk.JOINTS[b]}" for a, b in sk.BONES]
    # Rigid mocap bones and the estimated hands/ears/nose: constant. Not rigid in the source itself:
    # neck-shoulder (the clavicle joint moves) and neck-hips (three spine joints bend).
    loose = {"Neck-RShoulder": 0.05, "Neck-LShoulder": 0.05, "Neck-MidHip": 0.01}
    for name, v in zip(names, variation):
        limit = loose.get(name, 1e-3)
        assert v < limit, (name, v)


# ------------------------------------------------------------------------------------- gaps, resampling


def _ramp(T: int, fps: float) -> np.ndarray:
    t = np.arange(T) / fps
    base = np.stack([np.cos(np.arange(21)), np.sin(np.arange(21))], -1)
    return (base[None] + np.stack([2.0 * t, -0.5 * t], -1)[:, None, :]).astype(np.float32)


def test_interpolate_gaps_fills_short_gaps_exactly_and_keeps_long_ones():
    p = _ramp(200, 30.0)
    conf = np.ones((200, 21), np.float32)
    holes = p.copy()
    holes[50:55, 3] = np.nan  # 5 frames: filled
    conf[100:110, 4] = 0  # 10 frames confidence 0: filled
    holes[120:170, 5] = np.nan  # 50 frames: too long
    holes[:3, 6] = np.nan  # at the start: no frame before it
    filled, c = sk.interpolate_gaps(holes, conf, max_gap_frames=15)
    np.testing.assert_allclose(filled[50:55, 3], p[50:55, 3], atol=1e-5)
    np.testing.assert_allclose(filled[100:110, 4], p[100:110, 4], atol=1e-5)
    assert np.isnan(filled[120:170, 5]).all() and np.isnan(filled[:3, 6]).all()
    assert (c[50:55, 3] == 0).all() and (c[100:110, 4] == 0).all()  # filled, not measured
    again, _ = sk.interpolate_gaps(filled, c, max_gap_frames=15)
    np.testing.assert_array_equal(np.isnan(again), np.isnan(filled))
    complete = sk.fill_missing(again, c)
    assert np.isfinite(complete).all()
    np.testing.assert_allclose(complete, p, atol=1e-4)  # the ramp moves all joints alike: offsets are exact


@pytest.mark.parametrize("fps_in", [60.0, 25.0, 24.0, 50.0])
def test_resample_reproduces_linear_motion(fps_in):
    T = 101
    p = _ramp(T, fps_in)
    out = sk.resample(p, fps_in, 30.0)
    duration = (T - 1) / fps_in
    assert len(out) == int(np.floor(duration * 30 + 1e-6)) + 1
    np.testing.assert_allclose(out, _ramp(len(out), 30.0), atol=1e-5)
    assert sk.resample(p, 30.0, 30.0).shape == p.shape
