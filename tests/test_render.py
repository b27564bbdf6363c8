"""Rendering: an MP4 with the right frames, fps, duration and audio, and the limb colours where the joints are."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np
import pytest
from typer.testing import CliRunner

import choreo.video as render
from choreo.video import draw, encode, soundtrack
from choreo import skeleton as sk
from choreo.cli import app
from choreo.errors import AudioError, MotionError, OutputError
from choreo.motion_io import read_motion

J = sk.JOINT_INDEX
runner = CliRunner()
FRAMES = 45


@pytest.fixture(scope="module")
def dance(shared_data) -> np.ndarray:
    """45 frames of a real mocap dance (y up, metres), from frame 600 where the arms move."""
    return read_motion(shared_data / "coach-v1/hiphop/motorica-hiphop-d02.npz").poses[600 : 600 + FRAMES]


@pytest.fixture(scope="module")
def song(shared_data) -> Path:
    return shared_data / "music/choice-drum-bass.ogg"


def _probe(path: Path) -> dict:
    """Streams of a media file as ffmpeg sees them: {"video": line, "audio": line or None, "duration": s}."""
    info = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True).stderr
    video = re.search(r"Stream #\S+.*Video: (.*)", info)
    audio = re.search(r"Stream #\S+.*Audio: (.*)", info)
    h, m, s = re.search(r"Duration: (\d+):(\d+):([\d.]+)", info).groups()
    return {"video": video.group(1) if video else None, "audio": audio.group(1) if audio else None,
            "duration": int(h) * 3600 + int(m) * 60 + float(s)}  # fmt: skip


def _frames(path: Path) -> list[np.ndarray]:
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    return [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]


def _audio_seconds(path: Path) -> float:
    """Length of the audio stream alone (decoded)."""
    info = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path), "-map", "0:a", "-f", "null", "-"],
        capture_output=True, text=True,
    ).stderr  # fmt: skip
    h, m, s = re.findall(r"time=(\d+):(\d+):([\d.]+)", info)[-1]
    return int(h) * 3600 + int(m) * 60 + float(s)


def test_video_has_the_frames_fps_duration_and_the_music(dance, song, tmp_path):
    seen = []
    out = render.render_video(dance, tmp_path / "dance.mp4", music=song, progress=lambda d, t: seen.append((d, t)))
    assert out == tmp_path / "dance.mp4" and out.is_file()
    assert not list(tmp_path.glob(".*part*"))  # the atomic temp file is gone
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == FRAMES
    assert seconds == pytest.approx(FRAMES / 30, abs=0.04)
    probe = _probe(out)
    assert "h264" in probe["video"] and "yuv420p" in probe["video"] and "640x480" in probe["video"]
    assert re.search(r"\b30 fps\b", probe["video"])
    assert probe["audio"] is not None and "aac" in probe["audio"]
    assert _audio_seconds(out) == pytest.approx(FRAMES / 30, abs=0.06)  # the 25 s song is trimmed to the dance
    assert seen[-1] == (FRAMES, FRAMES)


def test_limb_colours_are_where_the_joints_are(dance, tmp_path):
    out = render.render_video(dance, tmp_path / "colours.mp4")
    assert _probe(out)["audio"] is None
    frames = _frames(out)
    assert len(frames) == FRAMES
    pixels = render.fit_frame(dance, (640, 480)).to_pixels(dance)
    palette = {**render.DEFAULT_COLORS, "background": render.DEFAULT_BACKGROUND}
    names = list(palette)
    colours = np.array([palette[n] for n in names], dtype=np.float64)
    expected = {"LElbow": "left", "LKnee": "left", "LAnkle": "left", "RElbow": "right", "RKnee": "right",
                "RAnkle": "right", "MidHip": "center"}  # fmt: skip
    hits, total = 0, 0
    for t in range(0, FRAMES, 4):
        for joint, role in expected.items():
            x, y = np.round(pixels[t, J[joint]]).astype(int)
            patch = frames[t][y - 1 : y + 2, x - 1 : x + 2].reshape(-1, 3).astype(np.float64)
            nearest = names[int(np.argmin(np.linalg.norm(colours - patch.mean(0), axis=1)))]
            hits += nearest == role
            total += 1
    assert hits / total >= 0.9, f"{hits}/{total} joints drawn in their limb colour"
    # Far from the dancer the frame is background.
    corner = frames[0][:20, :20].reshape(-1, 3).mean(0)
    assert np.abs(corner - render.DEFAULT_BACKGROUND).max() < 8


def test_one_scale_for_the_whole_clip(dance):
    """The figure does not pulse: the pixel torso length follows the real one with one factor."""
    fit = render.fit_frame(dance, (640, 480))
    px = fit.to_pixels(dance)
    torso_px = np.linalg.norm(px[:, J["Neck"]] - px[:, J["MidHip"]], axis=-1)
    torso = np.linalg.norm(dance[:, J["Neck"]] - dance[:, J["MidHip"]], axis=-1)
    np.testing.assert_allclose(torso_px / torso, fit.scale, rtol=1e-5)
    assert (px[..., 0] >= 0).all() and (px[..., 0] < 640).all() and (px[..., 1] >= 0).all() and (px[..., 1] < 480).all()


def test_contact_sheet_and_overwrite_protection(dance, tmp_path):
    sheet = render.render_sheet(dance, tmp_path / "sheet.png", n=8)
    image = cv2.imread(str(sheet))
    assert image.shape == (2 * 240, 6 * 200, 3)
    cells = [image[r * 240 : (r + 1) * 240, c * 200 : (c + 1) * 200] for r in range(2) for c in range(6)]
    drawn = [(np.abs(cell[30:-5, 5:-5].astype(int) - render.DEFAULT_BACKGROUND[::-1]).max(-1) > 60).sum() for cell in cells]
    assert all(d > 100 for d in drawn[:8]) and all(d == 0 for d in drawn[8:])  # 8 figures, 4 empty cells
    with pytest.raises(OutputError, match="already exists"):
        render.render_sheet(dance, sheet)
    with pytest.raises(OutputError, match="already exists"):
        render.render_video(dance, _touch(tmp_path / "x.mp4"))
    render.render_video(dance[:5], tmp_path / "x.mp4", force=True)
    assert imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "x.mp4"))[0] == 5


def _touch(path: Path) -> Path:
    path.write_bytes(b"")
    return path


def test_bad_render_inputs(dance, tmp_path):
    with pytest.raises(MotionError, match=r"\(T, 21, 2\)"):
        render.render_video(np.zeros((10, 17, 2)), tmp_path / "a.mp4")
    with pytest.raises(MotionError, match="NaN"):
        render.render_video(np.full((10, 21, 2), np.nan), tmp_path / "a.mp4")
    with pytest.raises(OutputError, match="even"):
        render.render_video(dance, tmp_path / "a.mp4", size=(641, 480))
    with pytest.raises(AudioError, match="no such music"):
        render.render_video(dance, tmp_path / "a.mp4", music=tmp_path / "missing.mp3")
    (tmp_path / "noise.mp3").write_bytes(b"\x00not audio" * 100)
    with pytest.raises(AudioError, match="noise.mp3: cannot use as music"):
        render.render_video(dance, tmp_path / "a.mp4", music=tmp_path / "noise.mp3")
    assert not (tmp_path / "a.mp4").exists()
    # NaN joints in some frames are simply not drawn.
    holes = dance.copy()
    holes[:, J["LHand"]] = np.nan
    assert render.render_frame(holes, 0).shape == (480, 640, 3)
    assert render.parse_color("#FF8800") == (255, 136, 0) == render.parse_color("255, 136, 0")


def test_cli_renders_a_generated_dance_with_its_sidecar_song(dance, song, tmp_path):
    normed, _ = sk.normalize(dance)
    npy = tmp_path / "song.locking.npy"
    np.save(npy, normed)
    npy.with_suffix(".json").write_text(json.dumps({"song": str(song), "style": "locking"}))
    video, sheet = tmp_path / "out" / "dance.mp4", tmp_path / "out" / "dance.png"
    result = runner.invoke(app, ["render", str(npy), "-o", str(video), "--sheet", str(sheet), "--size", "320x240"])
    assert result.exit_code == 0, result.output
    assert "music:" in result.output and str(video) in result.output
    probe = _probe(video)
    assert "320x240" in probe["video"] and probe["audio"] is not None
    assert cv2.imread(str(sheet)) is not None
    again = runner.invoke(app, ["render", str(npy), "-o", str(video), "-q"])
    assert again.exit_code == 1 and "already exists" in again.output and len(again.output.strip().splitlines()) == 1
    silent = runner.invoke(app, ["render", str(npy), "-o", str(video), "-q", "--force", "--no-music", "--fps", "15"])
    assert silent.exit_code == 0, silent.output
    assert _probe(video)["audio"] is None
    assert imageio_ffmpeg.count_frames_and_secs(str(video))[0] == (FRAMES - 1) // 2 + 1  # resampled to 15 fps
    bad = runner.invoke(app, ["render", str(npy), "-o", str(tmp_path / "b.mp4"), "--size", "big"])
    assert bad.exit_code == 1 and "--size 'big'" in bad.output


def test_cli_bad_option_values_are_one_line_and_write_nothing(dance, tmp_path):
    npy = tmp_path / "dance.npy"
    np.save(npy, sk.normalize(dance)[0])
    video = tmp_path / "out" / "dance.mp4"
    for args, words in (
        (["--music-offset", "nan"], "--music-offset"),
        (["--line-width", "0"], "--line-width"),
        (["--source-fps", "0"], "--source-fps"),
        (["--fps", "0"], "--fps"),
        (["--size", "0x0"], "0x0"),
    ):
        result = runner.invoke(app, ["render", str(npy), "-o", str(video), "-q", *args])
        lines = [line for line in result.output.splitlines() if line.strip()]
        assert result.exit_code == 1 and len(lines) == 1 and words in lines[0], (args, result.output)
        assert not (tmp_path / "out").exists(), args


def test_cli_a_dance_made_from_music_features_renders_silent_and_says_so(dance, tmp_path):
    """`choreo generate x.music.npz` names the features file as the song: it is not audio to mux."""
    npy = tmp_path / "x.popping.npy"
    np.save(npy, sk.normalize(dance)[0])
    (tmp_path / "x.music.npz").write_bytes(b"features, not audio")
    npy.with_suffix(".json").write_text(json.dumps({"song": str(tmp_path / "x.music.npz")}))
    video = tmp_path / "x.mp4"
    result = runner.invoke(app, ["render", str(npy), "-o", str(video), "--size", "160x120"])
    assert result.exit_code == 0, result.output
    assert "music features" in result.output and "--music" in result.output
    assert _probe(video)["audio"] is None


def test_follow_keeps_a_travelling_dancer_large(shared_data, tmp_path):
    """A ballroom clip travels across the floor: fitted whole it is small, followed it fills the frame."""
    poses = read_motion(shared_data / "coach-v1/rumba/dwm-rumba-05.npz").poses
    whole = render.fit_frame(poses, (640, 480))
    followed = render.fit_frame(draw._following(poses, 30.0, True), (640, 480))
    assert followed.head_radius_px > 2 * whole.head_radius_px  # pixels per torso length
    sheet = render.render_sheet(poses, tmp_path / "followed.png", n=6, follow=True)
    assert cv2.imread(str(sheet)).shape == (240, 1200, 3)


def test_sigterm_during_render_leaves_no_temp_file(tmp_path):
    """Issue 13 item 14: `choreo render` stopped with SIGTERM cleans its .part.mp4 as on Ctrl-C."""
    import os
    import subprocess
    import sys

    rng = np.random.default_rng(0)
    poses = (rng.normal(0, 0.3, (1, 21, 2)) + np.cumsum(rng.normal(0, 0.01, (20000, 21, 2)), axis=0)).astype(np.float32)
    dance = tmp_path / "long.npy"
    np.save(dance, poses)
    out = tmp_path / "out"
    out.mkdir()
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    proc = subprocess.Popen([sys.executable, "-m", "choreo.cli", "render", str(dance), "-o", str(out / "long.mp4"), "-q"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    terminate_while_rendering(proc, out)
    assert list(out.iterdir()) == []


def terminate_while_rendering(proc, out: Path, signum=None) -> None:
    """SIGTERM (or ``signum``) ``proc`` once its video's temp file is in ``out``; it must clean up, say so in
    one line and end by that signal (so a shell running it stops too)."""
    import signal
    import time

    signum = signum or signal.SIGTERM

    deadline = time.monotonic() + 120
    while not list(out.rglob(".*.part.mp4")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    assert list(out.rglob(".*.part.mp4")), "the video was never started"  # in the dance set's staging folder
    time.sleep(0.3)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == -signum, err
    assert ("terminated" if signum == signal.SIGTERM else "the terminal closed") in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err


def test_fast_preview_is_a_bigger_file_of_the_same_frames(tmp_path):
    """`choreo render --fast` uses x264's ultrafast preset: the same frame count, a larger file."""
    import imageio.v3 as iio
    from typer.testing import CliRunner

    from choreo.cli import app

    t = np.arange(150) / 30.0
    poses = np.zeros((150, 21, 2), np.float32)
    poses[:, :, 1] = np.linspace(-1.5, 1.2, 21)[None]
    poses[:, :, 0] = 0.3 * np.sin(2 * np.pi * t)[:, None] * np.linspace(0, 1, 21)[None]
    np.save(tmp_path / "d.npy", poses)
    runner = CliRunner()
    for name, extra in (("slow.mp4", []), ("fast.mp4", ["--fast"])):
        result = runner.invoke(app, ["render", str(tmp_path / "d.npy"), "-o", str(tmp_path / name), "--no-music", "-q", *extra])
        assert result.exit_code == 0, result.output
    frames = [len(iio.imread(tmp_path / n, index=None)) for n in ("slow.mp4", "fast.mp4")]
    assert frames == [150, 150]
    assert (tmp_path / "fast.mp4").stat().st_size > (tmp_path / "slow.mp4").stat().st_size


def _full_redraw_i420(pixels, size, head_radius, lw=3) -> list[np.ndarray]:
    """What every frame was before the incremental drawing: a fresh canvas, draw_frame, a whole-frame I420."""
    w, h = size
    out = []
    for t in range(len(pixels)):
        canvas = np.empty((h, w, 3), np.uint8)
        canvas[:] = render.DEFAULT_BACKGROUND[::-1]
        render.draw_frame(canvas, pixels[t], None, lw, head_radius)
        out.append(cv2.cvtColor(canvas, cv2.COLOR_BGR2YUV_I420).reshape(-1))
    return out


def test_incremental_frames_are_the_bytes_of_a_full_redraw(dance):
    """_video_frames redraws only the box around the figure; the frames must be byte-identical to drawing
    and converting every whole frame, also with joints missing, the head missing, a frame with no joint,
    and a figure that leaves the frame (a travelling dancer, or a fit from another clip)."""
    size = (320, 240)
    fit = render.fit_frame(dance, size)
    pixels = fit.to_pixels(dance).copy()
    pixels[5:9, J["LWrist"]] = np.nan  # a missing hand
    pixels[12, :] = np.nan  # a frame with nothing to draw
    pixels[13:15, [J["Nose"], J["REar"], J["LEar"]]] = np.nan  # no head
    pixels[20:30] += np.linspace(0, 260, 10)[:, None, None]  # walks out of the frame to the right
    pixels[30:33] -= 400  # entirely outside (up-left)
    expected = _full_redraw_i420(pixels, size, fit.head_radius_px)
    got = [f.copy() for f in draw._video_frames(pixels, size, draw._colors(None), render.DEFAULT_BACKGROUND, 3, fit.head_radius_px)]
    assert len(got) == len(expected) == FRAMES
    bad = [t for t in range(FRAMES) if not np.array_equal(got[t], expected[t])]
    assert bad == []


def test_x264_presets_are_checked_and_the_default_is_the_stick_tuning(dance, tmp_path):
    with pytest.raises(OutputError, match="unknown x264 preset"):
        render.render_video(dance, tmp_path / "a.mp4", preset="warp")
    assert not (tmp_path / "a.mp4").exists()
    assert encode._x264_args("stick") == ["-preset", "ultrafast", "-x264-params", render.STICK_X264]
    assert encode._x264_args("veryfast") == ["-preset", "veryfast"]
    out = render.render_video(dance, tmp_path / "b.mp4", preset="veryfast")
    assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == FRAMES


# ------------------------------------------------------------------ parts and soundtracks (issue 13 speed)


def _moving_dance(frames: int) -> np.ndarray:
    """A figure whose arms swing at 0.7 Hz and that sways, so neighbouring frames differ."""
    t = np.arange(frames) / 30.0
    poses = np.zeros((frames, 21, 2), np.float32)
    poses[:, :, 1] = np.linspace(-1.5, 1.2, 21)[None]
    poses[:, :, 0] = (0.4 * np.sin(2 * np.pi * 0.7 * t)[:, None] * np.linspace(-1, 1, 21)[None]
                      + 0.2 * np.sin(2 * np.pi * 0.13 * t)[:, None])  # fmt: skip
    return poses


def _click_song(path: Path, seconds: float, sr: int = 22050) -> np.ndarray:
    """A WAV of short clicks every 0.5 s from 0.25 s; returns the click times."""
    from choreo.synth import write_wav

    clicks = np.arange(0.25, seconds - 0.1, 0.5)
    audio = np.zeros(int(seconds * sr), np.float32)
    for c in clicks:
        i = int(round(c * sr))
        audio[i : i + 40] = np.hanning(40) * 0.9
    write_wav(path, audio, sr)
    return clicks


def _decoded_audio(path: Path, sr: int = 22050) -> np.ndarray:
    raw = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-i", str(path), "-map", "0:a:0", "-ac", "1",
                          "-ar", str(sr), "-f", "s16le", "-"], capture_output=True, check=True).stdout  # fmt: skip
    return np.frombuffer(raw, np.int16).astype(np.float32) / 32768


def _click_times(audio: np.ndarray, sr: int = 22050) -> np.ndarray:
    """Onsets of the clicks in decoded audio: the first sample of each burst above a quarter of the peak."""
    loud = np.abs(audio) > 0.25 * np.abs(audio).max()
    starts = np.flatnonzero(loud[1:] & ~loud[:-1]) + 1
    keep = np.concatenate([[True], np.diff(starts) > 0.1 * sr]) if len(starts) else starts.astype(bool)
    return starts[keep] / sr


def test_a_video_in_parts_has_every_frame_in_order(tmp_path):
    """encode_h264 by 2 x264 processes (render's default on 2 cores for 10 s or more), in pieces: one
    frame per dance frame, each the drawing of its own frame (not a neighbour's), across every join too."""
    frames = 330
    poses = _moving_dance(frames)
    out = render.render_video(poses, tmp_path / "parts.mp4", parts=2)
    one = render.render_video(poses, tmp_path / "one.mp4", parts=1)
    decoded, single = _frames(out), _frames(one)
    assert len(decoded) == len(single) == frames
    size = (640, 480)
    joins = render.part_bounds(frames, 2)[1:-1]
    assert len(joins) >= 3  # two large pieces, then small ones for whichever x264 is free
    for t in sorted({0, 1, 100, frames - 1, *(j + d for j in joins for d in (-1, 0, 1))}):
        expected = [render.render_frame(poses, k, size).astype(np.int16) for k in (t - 1, t, t + 1) if 0 <= k < frames]
        errors = [np.abs(decoded[t].astype(np.int16) - e).mean() for e in expected]
        own = errors[1] if t > 0 else errors[0]
        assert own == min(errors) and own < 2.0, (t, errors)
        assert np.abs(decoded[t].astype(np.int16) - single[t].astype(np.int16)).mean() < 2.0
    assert not list(tmp_path.glob(".*part*"))


@pytest.mark.parametrize("offset", [0.0, 1.0, -0.5])
def test_soundtrack_and_parts_keep_the_music_in_sync(tmp_path, offset):
    """The song encoded beforehand (Soundtrack, as `generate --render` does) or beside the parts is where it
    is when ffmpeg encodes it with the video in one go: the clicks land within 3 ms of their times.
    (6 s: 180 frames, cut into the same six pieces as a longer video.)"""
    seconds = 6.0
    clicks = _click_song(tmp_path / "clicks.wav", seconds + 2)
    poses = _moving_dance(int(seconds * 30))
    videos = {"one": render.render_video(poses, tmp_path / "one.mp4", music=tmp_path / "clicks.wav", music_offset=offset, parts=1),
              "parts": render.render_video(poses, tmp_path / "parts.mp4", music=tmp_path / "clicks.wav", music_offset=offset, parts=2)}  # fmt: skip
    with render.Soundtrack(tmp_path / "clicks.wav", offset) as track:
        videos["soundtrack"] = render.render_video(poses, tmp_path / "track.mp4", music=track, parts=1)
        videos["soundtrack+parts"] = render.render_video(poses, tmp_path / "track-parts.mp4", music=track, parts=2)
    expected = clicks - offset
    expected = expected[(expected > 0.05) & (expected < seconds - 0.1)]
    for name, video in videos.items():
        assert _audio_seconds(video) == pytest.approx(seconds, abs=0.06), name
        found = _click_times(_decoded_audio(video))
        assert len(found) == len(expected), (name, found, expected)
        assert np.abs(found - expected).max() < 0.003, (name, np.abs(found - expected).max())


def test_soundtrack_errors_are_one_line_and_leave_nothing(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    (tmp_path / "fake.wav").write_bytes(b"not audio at all" * 100)
    with pytest.raises(AudioError, match=r"fake\.wav: cannot use as music"):
        render.Soundtrack(tmp_path / "fake.wav")
    good = tmp_path / "good.wav"
    _click_song(good, 3.0)
    # ffmpeg failing on a song it could open (here: settings it refuses): one line when the video needs it
    monkeypatch.setattr(soundtrack, "_aac", lambda stream: ["-c:a", "aac", "-b:a", "not-a-bitrate"])
    with pytest.raises(AudioError, match=r"good\.wav: cannot encode the soundtrack \(.+\)$"), render.Soundtrack(good) as track:
        render.render_video(_moving_dance(60), tmp_path / "x.mp4", music=track, parts=1)
    monkeypatch.undo()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    assert not (tmp_path / "x.mp4").exists() and not list(tmp_path.glob(".*part*"))
    assert list((tmp_path / "tmp").iterdir()) == []  # no soundtrack folder left behind
    with render.Soundtrack(good) as track, pytest.raises(OutputError, match="give the offset to the Soundtrack"):
        render.render_video(_moving_dance(60), tmp_path / "x.mp4", music=track, music_offset=1.0)


def test_a_mono_song_gets_a_mono_bitrate(tmp_path):
    """96 kb/s for mono (the encoder makes no more of it), 160 kb/s otherwise."""
    assert soundtrack._aac("pcm_s16le ([1][0][0][0] / 0x0001), 22050 Hz, mono, s16, 352 kb/s")[-1] == "96k"
    assert soundtrack._aac("vorbis, 44100 Hz, stereo, fltp, 112 kb/s")[-1] == "160k"
    _click_song(tmp_path / "mono.wav", 3.0)
    assert "mono" in render.probe_audio(tmp_path / "mono.wav")


def test_a_music_offset_past_the_song_is_one_line(tmp_path):
    """Both encoders (one x264 under 10 s, pieces from 10 s) refuse an offset past the song's end, instead
    of a silent video (before) or an ffmpeg error (the pieces)."""
    _click_song(tmp_path / "clicks.wav", 5.0)
    for frames in (60, 330):
        with pytest.raises(AudioError, match=r"clicks\.wav: the dance would start 40 s into a song of 5\.0 s: past its end"):
            render.render_video(_moving_dance(frames), tmp_path / f"x{frames}.mp4", music=tmp_path / "clicks.wav", music_offset=40)
    assert not list(tmp_path.glob("*.mp4")) and not list(tmp_path.glob(".*part*"))


def test_pieces_are_joined_from_a_temp_folder_whose_name_has_a_quote(tmp_path, monkeypatch):
    import tempfile

    odd = tmp_path / "it's here"
    odd.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(odd))
    _click_song(tmp_path / "clicks.wav", 12.0)
    out = render.render_video(_moving_dance(330), tmp_path / "q.mp4", music=tmp_path / "clicks.wav", parts=2)
    assert len(_frames(out)) == 330 and list(odd.iterdir()) == []


def test_the_auto_camera_keeps_a_travelling_dancer_large_and_a_still_one_as_it_was(dance, tmp_path):
    """A dancer crossing 8 torso lengths of floor: the fixed camera shrinks them to fit the whole path;
    the auto camera pans (lazily: still while the hips stay in its dead zone) and keeps them large, and
    the dancer stays inside the frame. A dancer who stays in place is framed exactly as before."""
    still = np.asarray(dance, np.float64)
    torso = sk.torso_length(still)
    seconds = np.arange(300) / 30.0
    base = np.concatenate([still, still[::-1]] * 4)[:300]
    travel = np.zeros_like(base)
    travel[..., 0] = (8 * torso * np.clip(seconds - 2, 0, 6) / 6)[:, None]  # 2 s still, then 6 s across
    walking = base + travel
    size = (640, 480)
    fixed = draw.fit_frame(draw._following(walking, 30.0, "fixed"), size)
    seen = draw._following(walking, 30.0, "auto")
    auto = draw.fit_frame(seen, size)
    assert auto.scale > 2.0 * fixed.scale
    camera = draw.pan_camera(walking, 30.0)
    assert np.ptp(camera[:30]) < 1e-3 * torso  # still while the hips are in the dead zone
    assert abs(camera[-1] - camera[0]) > 6 * torso  # and it panned with the dancer
    pixels = auto.to_pixels(seen)
    assert pixels[..., 0].min() >= 0 and pixels[..., 0].max() <= size[0]
    assert np.array_equal(draw._following(base, 30.0, "auto"), base)  # never left its dead zone: unchanged
    with pytest.raises(OutputError, match="camera must be one of"):
        draw._following(base, 30.0, "zoom")
    # the CLI: --camera, and --follow still works
    np.save(tmp_path / "walk.npy", walking.astype(np.float32))
    for args in (["--camera", "fixed"], ["--follow"]):
        out = tmp_path / f"walk{len(args)}.mp4"
        result = runner.invoke(app, ["render", str(tmp_path / "walk.npy"), "-o", str(out), "-q"] + args)
        assert result.exit_code == 0, result.output
