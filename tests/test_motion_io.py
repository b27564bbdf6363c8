"""Readers of coach clips: the pack's npz, OpenPose folders, BVH, .npy; extraction; every bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from choreo import skeleton as sk
from choreo.cli import app
from choreo.errors import MotionError
from choreo.motion_io import (
    MOTION_FORMAT_VERSION,
    extract_motion,
    find_motion_inputs,
    parse_bvh,
    read_motion,
)

J = sk.JOINT_INDEX
runner = CliRunner()


def _coach(shared_data) -> Path:
    return shared_data / "coach-v1"


# ------------------------------------------------------------------------------------ real-data parity


def test_bvh_forward_kinematics_reproduces_the_pack(shared_data):
    """extra/bvh/<id>.bvh and <style>/<id>.npz are the same Motorica take: FK must give the same 3D joints."""
    coach = _coach(shared_data)
    # the whole take, its opening calibration T-pose included (read_motion trims it by default)
    from_bvh = read_motion(coach / "extra/bvh/motorica-popping-d01.bvh", trim_start=0, trim_end=0)
    with np.load(coach / "popping/motorica-popping-d01.npz") as z:
        keypoints, names = z["keypoints"], [str(n) for n in z["joint_names"]]
    assert from_bvh.source == "bvh" and from_bvh.fps == 30.0
    assert from_bvh.joints3d.shape == (len(keypoints), 21, 3)
    shared = [n for n in names if n in J]
    assert len(shared) >= 16
    for name in shared:
        error = np.abs(from_bvh.joints3d[:, J[name]] - keypoints[:, names.index(name)]).max()
        assert error < 1e-5, (name, error)
    # ... and the same converted clip as reading the npz itself.
    from_npz = read_motion(coach / "popping/motorica-popping-d01.npz")
    np.testing.assert_allclose(from_bvh.poses, from_npz.poses, atol=1e-5)
    np.testing.assert_array_equal(from_bvh.estimated, from_npz.estimated)


def test_openpose_folder_reproduces_the_pack(shared_data):
    coach = _coach(shared_data)
    folder = read_motion(coach / "extra/openpose/video2bvh-idol-cxk")
    pack = read_motion(coach / "idol/video2bvh-idol-cxk.npz")
    assert folder.poses.shape == pack.poses.shape == (675, 21, 2)
    assert folder.source == "openpose" and folder.name == "video2bvh-idol-cxk"
    np.testing.assert_array_equal(folder.confidence, pack.confidence)
    measured = pack.confidence > 0
    # The JSON copy is rounded to 1/1000 px; interpolated joints may differ a little more.
    assert np.abs(folder.poses - pack.poses)[measured].max() < 1e-3
    assert np.abs(folder.poses - pack.poses).max() < 2e-2
    assert (pack.confidence == 0).any()  # the clip really has gaps, filled in both
    assert np.isfinite(folder.poses).all()


@pytest.mark.parametrize(
    "rel, source, estimated",
    [
        ("hiphop/aist-hiphop-d22-mmh0.npz", "npz-2d", {"RHand", "LHand", "RToe", "LToe"}),
        ("rumba/dwm-rumba-05.npz", "npz-3d", {"Nose", "REar", "LEar", "RHand", "LHand"}),
        ("anime/mmd-anime-wavefile.npz", "npz-3d", {"Nose", "REar", "LEar"}),
        ("locking/motorica-locking-d02.npz", "npz-3d", {"Nose", "REar", "LEar"}),
        ("idol/video2bvh-idol-cxk.npz", "npz-2d", {"RHand", "LHand"}),
    ],
)
def test_every_pack_source_reads_to_21_joints(shared_data, rel, source, estimated):
    coach = _coach(shared_data)
    motion = read_motion(coach / rel)
    with np.load(coach / rel) as z:
        frames = len(z["keypoints"])
    assert motion.poses.shape == (frames, 21, 2) and motion.poses.dtype == np.float32
    assert motion.confidence.shape == (frames, 21)
    assert np.isfinite(motion.poses).all() and motion.fps == 30.0
    assert motion.source == source and motion.style == rel.split("/")[0]
    assert {sk.JOINTS[i] for i in np.flatnonzero(motion.estimated)} == estimated
    # y is up: the head is above the ankles in nearly every frame.
    assert (motion.poses[:, J["Nose"], 1] > motion.poses[:, J["LAnkle"], 1]).mean() > 0.95
    if source == "npz-3d":
        np.testing.assert_array_equal(motion.poses, sk.project(motion.joints3d))
    else:
        assert motion.joints3d is None and motion.image_size == (1920, 1080)
    if "motorica" in rel:
        assert motion.beat_times is not None and len(motion.beat_times) > 50
    if "wavefile" in rel:
        assert motion.music is not None and motion.music_offset_s == pytest.approx(-160 / 30)


def _write_openpose(folder: Path, frames: list[list[np.ndarray]]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for t, people in enumerate(frames):
        data = {"version": 1.3, "people": [{"person_id": [-1], "pose_keypoints_2d": p.reshape(-1).tolist()} for p in people]}
        (folder / f"clip_{t:012d}_keypoints.json").write_text(json.dumps(data))


def test_openpose_keeps_the_same_person_when_another_one_is_detected(shared_data, tmp_path):
    with np.load(_coach(shared_data) / "idol/video2bvh-idol-cxk.npz") as z:
        xy, conf = z["keypoints"][:40].astype(np.float64), z["confidence"][:40].astype(np.float64)
    dancer = np.concatenate([np.nan_to_num(xy), conf[..., None]], -1)
    bystander = dancer.copy()
    bystander[..., :2] = bystander[..., :2] * 0.8 + [700, 100]  # smaller, to the right
    # The people list order flips every frame: a reader that takes people[0] would jump between them.
    frames = [[dancer[t], bystander[t]] if t % 2 else [bystander[t], dancer[t]] for t in range(40)]
    frames[5] = []  # nobody detected in one frame
    _write_openpose(tmp_path / "two", frames)
    _write_openpose(tmp_path / "one", [[dancer[t]] for t in range(40)])
    two, one = read_motion(tmp_path / "two"), read_motion(tmp_path / "one")
    keep = np.ones(40, bool)
    keep[5] = False
    np.testing.assert_allclose(two.poses[keep], one.poses[keep], atol=1e-4)
    assert (two.confidence[5] == 0).all() and np.isfinite(two.poses[5]).all()  # interpolated


def test_single_openpose_json_is_a_one_frame_clip(shared_data):
    first = sorted((_coach(shared_data) / "extra/openpose/video2bvh-idol-cxk").glob("*.json"))[0]
    motion = read_motion(first)
    assert motion.poses.shape == (1, 21, 2) and np.isfinite(motion.poses).all()


# ---------------------------------------------------------------------------------------- synthetic BVH


def _bvh(frames: int, frame_time: float, speed_cm_per_s: float = 100.0) -> str:
    """A small humanoid BVH (cm): the root walks along x, everything else at rest."""

    def chain(side: str, sign: int) -> str:
        return f"""
    JOINT {side}UpLeg
    {{
      OFFSET {sign * 10} 0 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT {side}Leg
      {{
        OFFSET 0 -42 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT {side}Foot
        {{
          OFFSET 0 -42 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          End Site
          {{
            OFFSET 0 -6 14
          }}
        }}
      }}
    }}"""

    def arm(side: str, sign: int) -> str:
        return f"""
        JOINT {side}Shoulder
        {{
          OFFSET {sign * 4} 20 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          JOINT {side}Arm
          {{
            OFFSET {sign * 13} 0 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            JOINT {side}ForeArm
            {{
              OFFSET {sign * 28} 0 0
              CHANNELS 3 Zrotation Xrotation Yrotation
              JOINT {side}Hand
              {{
                OFFSET {sign * 24} 0 0
                CHANNELS 3 Zrotation Xrotation Yrotation
                End Site
                {{
                  OFFSET {sign * 8} 0 0
                }}
              }}
            }}
          }}
        }}"""

    hierarchy = f"""HIERARCHY
ROOT Hips
{{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {{
    OFFSET 0 30 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Neck
    {{
      OFFSET 0 25 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT Head
      {{
        OFFSET 0 14 2
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {{
          OFFSET 0 10 0
        }}
      }}{arm("Left", 1)}{arm("Right", -1)}
    }}
  }}{chain("Left", 1)}{chain("Right", -1)}
}}
"""
    n_channels = 6 + 3 * (3 + 6 + 8)
    rows = []
    for f in range(frames):
        values = [0.0] * n_channels
        values[0], values[1] = speed_cm_per_s * f * frame_time, 90.0
        rows.append(" ".join(f"{v:.6f}" for v in values))
    return hierarchy + f"MOTION\nFrames: {frames}\nFrame Time: {frame_time}\n" + "\n".join(rows) + "\n"


def test_bvh_at_60fps_is_resampled_to_30(tmp_path):
    path = tmp_path / "walk60.bvh"
    path.write_text(_bvh(61, 1 / 60))
    motion = read_motion(path)
    assert len(motion.poses) == 31 and motion.fps == 30.0
    hips = motion.joints3d[:, J["MidHip"]]
    np.testing.assert_allclose(hips[:, 0], np.arange(31) / 30 * 1.0, atol=1e-5)  # 100 cm/s -> metres
    np.testing.assert_allclose(hips[:, 1], 0.9, atol=1e-6)
    # The rest pose: the hand end site is the hand, the foot end site the toe, left at +x.
    assert motion.joints3d[0, J["LHand"], 0] == pytest.approx(0.04 + 0.13 + 0.28 + 0.24 + 0.08, abs=1e-5)
    assert motion.joints3d[0, J["LToe"], 2] == pytest.approx(0.14, abs=1e-6)
    assert not motion.estimated[J["LHand"]] and motion.estimated[J["Nose"]]


def test_bvh_syntax_errors_name_the_line(tmp_path):
    text = _bvh(3, 1 / 30).splitlines()
    cases = {
        "bad_number.bvh": (8, lambda lines: lines.__setitem__(7, "    OFFSET 0 thirty 0")),
        "bad_channel.bvh": (5, lambda lines: lines.__setitem__(4, "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Wobble")),
        "short_row.bvh": (len(text) - 1, lambda lines: lines.__setitem__(len(lines) - 2, "1 2 3")),
    }
    for name, (line, edit) in cases.items():
        lines = list(text)
        edit(lines)
        (tmp_path / name).write_text("\n".join(lines) + "\n")
        with pytest.raises(MotionError, match=rf"{name}: BVH syntax error at line {line}:"):
            parse_bvh(tmp_path / name)


# -------------------------------------------------------------------------------------------- .npy


def test_npy_layouts_match_the_pack_readers(shared_data, tmp_path):
    coach = _coach(shared_data)
    with np.load(coach / "idol/video2bvh-idol-cxk.npz") as z:
        body25 = np.concatenate([np.nan_to_num(z["keypoints"]), z["confidence"][..., None]], -1)
    np.save(tmp_path / "idol.npy", body25)  # (T, 25, 3): x, y, score as OpenPose writes them
    from_npy = read_motion(tmp_path / "idol.npy", layout="body25")
    pack = read_motion(coach / "idol/video2bvh-idol-cxk.npz")
    np.testing.assert_allclose(from_npy.poses, pack.poses, atol=1e-3)
    assert read_motion(tmp_path / "idol.npy").poses.shape == pack.poses.shape  # layout guessed from 25 joints

    # choreo21 (what `choreo generate` writes) comes back unchanged.
    np.save(tmp_path / "dance.npy", pack.poses)
    np.testing.assert_array_equal(read_motion(tmp_path / "dance.npy").poses, pack.poses)


def test_short_gaps_are_filled_and_a_mostly_missing_clip_is_rejected(shared_data, tmp_path):
    poses = read_motion(_coach(shared_data) / "house/aist-house-d19-mho0.npz").poses[:90].copy()
    gappy = poses.copy()
    gappy[40:45, J["RWrist"]] = np.nan
    np.save(tmp_path / "gappy.npy", gappy)
    motion = read_motion(tmp_path / "gappy.npy")
    assert np.isfinite(motion.poses).all() and (motion.confidence[40:45, J["RWrist"]] == 0).all()
    assert np.abs(motion.poses[40:45, J["RWrist"]] - poses[40:45, J["RWrist"]]).max() < 50  # pixels, 5 frames
    mostly = poses.copy()
    mostly[np.arange(90) % 5 != 0, J["Neck"]] = np.nan
    np.save(tmp_path / "mostly_missing.npy", mostly)
    with pytest.raises(MotionError, match=r"mostly_missing.npy: 80% of the frames lack"):
        read_motion(tmp_path / "mostly_missing.npy")


# ----------------------------------------------------------------------------------- scan and extract


def test_find_motion_inputs_on_the_pack(shared_data):
    coach = _coach(shared_data)
    found = find_motion_inputs(coach)
    assert found == sorted(found)
    assert coach / "extra/openpose/video2bvh-idol-cxk" in found
    manifest = json.loads((coach / "manifest.json").read_text())
    clip_files = {coach / clip["file"] for clip in manifest["clips"]}
    assert {p for p in found if p.suffix == ".npz"} == clip_files  # every clip of the manifest, and only those
    assert len([p for p in found if p.suffix == ".bvh"]) == 5
    assert not any(p.suffix in (".json", ".mp3") for p in found)  # manifest and songs are not clips
    assert find_motion_inputs(coach / "extra/openpose/video2bvh-idol-cxk") == [coach / "extra/openpose/video2bvh-idol-cxk"]
    with pytest.raises(MotionError, match="no such file"):
        find_motion_inputs(coach / "nope")


def test_a_clip_beside_its_extraction_counts_once(shared_data, tmp_path):
    """fit-style and train list a folder: a clip whose extracted .motion.npz sits beside it (a BVH, a
    video with one clip per dancer, an OpenPose folder) counts once, as the extracted file; `extract`
    still sees both (re-extracting from the source is what --force is for)."""
    import shutil

    coach = _coach(shared_data)
    folder = tmp_path / "coach"
    folder.mkdir()
    bvh = next(iter(sorted(coach.rglob("*.bvh"))))
    shutil.copy(bvh, folder / "a.bvh")
    extract_motion(folder / "a.bvh", folder)  # -> a.motion.npz beside it
    shutil.copytree(coach / "extra/openpose/video2bvh-idol-cxk", folder / "idol")
    extract_motion(folder / "idol", folder)  # -> idol.motion.npz
    (folder / "b.mp4").write_bytes(b"")  # a video (by its name) with two extracted dancers
    for k in (1, 2):
        shutil.copy(folder / "a.motion.npz", folder / f"b.p{k}.motion.npz")
    shutil.copy(bvh, folder / "c.bvh")  # not extracted: listed
    shutil.copy(bvh, folder / "e.bvh")  # not a video: a dancer's file named e.p1 is another clip
    shutil.copy(folder / "a.motion.npz", folder / "e.p1.motion.npz")
    names = [p.name for p in find_motion_inputs(folder)]
    assert names == ["a.motion.npz", "b.p1.motion.npz", "b.p2.motion.npz", "c.bvh", "e.bvh", "e.p1.motion.npz",
                     "idol.motion.npz"]
    everything = [p.name for p in find_motion_inputs(folder, once=False)]
    assert {"a.bvh", "b.mp4", "idol"} <= set(everything)
    from choreo.api import read_clips

    clips, failures = read_clips(sorted(folder.iterdir()))  # `fit-style coach/*`: the shell lists every file
    assert [p.name for p, _ in clips] == names and failures == []


def test_extract_motion_writes_model_space_and_reads_back(shared_data, tmp_path):
    clip = _coach(shared_data) / "locking/motorica-locking-d02.npz"
    written, failures = extract_motion(clip, tmp_path / "feats")
    assert failures == [] and written == [tmp_path / "feats" / "motorica-locking-d02.motion.npz"]
    with np.load(written[0]) as z:
        data = {k: z[k] for k in z.files}
    assert int(data["format_version"]) == MOTION_FORMAT_VERSION
    assert data["poses"].shape == (2759, 21, 2) and list(data["joint_names"]) == list(sk.JOINTS)
    assert sk.torso_length(data["poses"]) == pytest.approx(1.0, rel=1e-4)
    assert data["joints3d"].shape == (2759, 21, 3) and len(data["beat_times"]) > 50
    assert str(data["style"]) == "locking" and str(data["source"]) == "npz-3d"
    original = read_motion(clip)
    np.testing.assert_allclose(read_motion(written[0]).poses, original.poses, atol=1e-5)
    with pytest.raises(Exception, match="already exists"):
        extract_motion(clip, tmp_path / "feats")
    assert extract_motion(clip, tmp_path / "feats", force=True)[0] == written


def test_extract_motion_on_a_folder_keeps_going_past_bad_clips(shared_data, tmp_path):
    poses = read_motion(_coach(shared_data) / "house/aist-house-d19-mho1.npz").poses[:60]
    folder = tmp_path / "coach"
    (folder / "sub").mkdir(parents=True)
    np.save(folder / "a.npy", poses)
    np.save(folder / "sub" / "b.npy", poses[::-1].copy())
    np.save(folder / "nan.npy", np.full((30, 21, 2), np.nan, np.float32))
    np.save(folder / "features.npy", np.zeros((30, 36), np.float32))  # not a clip: skipped, not a failure
    (folder / "notes.json").write_text('{"song": "x.mp3"}')  # not OpenPose: skipped
    written, failures = extract_motion(folder, tmp_path / "out")
    assert sorted(p.name for p in written) == ["a.motion.npz", "b.motion.npz"]
    assert len(failures) == 1 and failures[0][0].endswith("nan.npy") and "NaN" in failures[0][1]
    with pytest.raises(MotionError, match="NaN"):
        extract_motion(folder / "nan.npy", tmp_path / "out")
    (tmp_path / "empty").mkdir()
    with pytest.raises(MotionError, match="no motion clips"):
        extract_motion(tmp_path / "empty", tmp_path / "out")


# ------------------------------------------------------------------------------- bad input, via the CLI


def _bad_inputs(tmp: Path) -> dict[str, tuple[Path, list[str], str]]:
    """name -> (path, extra CLI args, text the one-line error must contain)."""
    (tmp / "clip.txt").write_text("hello")
    np.save(tmp / "features.npy", np.zeros((10, 36), np.float32))
    np.save(tmp / "nan.npy", np.full((30, 21, 2), np.nan, np.float32))
    np.save(tmp / "body25.npy", np.zeros((30, 25, 2), np.float32))
    (tmp / "broken.bvh").write_text(_bvh(3, 1 / 30).replace("OFFSET 0 -42 0", "OFFSET 0 -42", 1))
    _write_openpose(tmp / "empty_openpose", [[], [], []])
    (tmp / "other.json").write_text(json.dumps({"frames": [1, 2, 3]}))
    (tmp / "not_json.json").write_text("{people: ")
    np.savez(tmp / "other.npz", weights=np.zeros(3))
    (tmp / "text.npy").write_text("0.1 0.2 0.3\n")  # text renamed: numpy alone would blame "pickled data"
    (tmp / "text.npz").write_text("hello")
    np.save(tmp / "array.npy", np.zeros((30, 21, 2), np.float32))
    (tmp / "array.npy").rename(tmp / "array.npz")
    return {
        "unknown format": (tmp / "clip.txt", [], "unknown motion format '.txt'"),
        "wrong shape": (tmp / "features.npy", [], "shape (10, 36)"),
        "NaN-only": (tmp / "nan.npy", [], "NaN"),
        "wrong layout": (tmp / "body25.npy", ["--layout", "coco17"], "layout coco17 has 17"),
        "BVH syntax": (tmp / "broken.bvh", [], "BVH syntax error at line"),
        "no person": (tmp / "empty_openpose", [], "no person detected in any"),
        "not OpenPose": (tmp / "other.json", [], "not OpenPose output"),
        "not JSON": (tmp / "not_json.json", [], "not valid JSON"),
        "npz not a clip": (tmp / "other.npz", [], "not a coach clip"),
        "missing": (tmp / "nope.npz", [], "no such file"),
        "text as .npy": (tmp / "text.npy", [], "no NumPy header"),
        "text as .npz": (tmp / "text.npz", [], "no NumPy header"),
        ".npy renamed .npz": (tmp / "array.npz", [], "expected a .npz archive"),
    }


def test_every_bad_input_is_one_line_and_exit_1(tmp_path):
    for case, (path, extra, message) in _bad_inputs(tmp_path).items():
        out = tmp_path / f"{path.stem}.mp4"
        result = runner.invoke(app, ["render", str(path), "-o", str(out), "-q", *extra])
        lines = [line for line in result.output.splitlines() if line.strip()]
        assert result.exit_code == 1, (case, result.output)
        assert len(lines) == 1 and lines[0].startswith("error:"), (case, result.output)
        assert message in lines[0] and path.name in lines[0], (case, lines[0])
        assert "pickle" not in lines[0], (case, lines[0])  # never advise loading a file unsafely
        assert not out.exists()
