"""`choreo live`'s outputs: OSC bundles, the page server's WebSocket and HTTP, and the page in a real browser.

The browser test runs Debian's headless ``chromium`` (skipped when it is not installed): it loads the page
from :class:`choreo.live.serve.PageServer`, gets a dance at 30 frames/s from the test's thread, must say
(in its stats messages) that it received at least 29 frames a second, must draw the figure in the
renderer's bone colours, and must send a control back. The browser helpers are
``scripts/live_page_screenshot.py``'s, which makes ``docs/live-page.png`` the same way.
"""

from __future__ import annotations

import importlib.util
import json
import os
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from choreo.errors import ChoreoError
from choreo.live.frames import LiveFrame
from choreo.skeleton.layout import BONES, JOINTS

pytest.importorskip("websockets")
pytest.importorskip("pythonosc")

from choreo.live.osc import OscSender, parse_target  # noqa: E402
from choreo.live.serve import PageServer, is_public, parse_control  # noqa: E402

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "live_page_screenshot.py"
STYLES = ["house", "locking", "popping"]


def _script():
    spec = importlib.util.spec_from_file_location("live_page_screenshot", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


SHOT = _script()


def _status(k: int, **changes) -> dict:
    status = {"tempo": 123.5, "locked": k % 3 != 0, "latency_ms": 7.25, "style": "locking", "strength": 1.0,
              "mix": "", "beat": k % 4 == 0}  # fmt: skip
    status.update(changes)
    return status


def _frames(n: int = 5) -> list[LiveFrame]:
    poses = SHOT.swing_dance(n / 30, travel=0.5)
    return [LiveFrame(k, k / 30, poses[k], _status(k)) for k in range(n)]


def _wait(condition, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.02)


# ---------------------------------------------------------------------------------------------- OSC
def test_osc_bundles_round_trip_through_a_python_osc_server():
    from pythonosc.dispatcher import Dispatcher
    from pythonosc.osc_server import ThreadingOSCUDPServer

    received: list[tuple[str, tuple]] = []
    dispatcher = Dispatcher()
    dispatcher.set_default_handler(lambda address, *args: received.append((address, args)))
    server = ThreadingOSCUDPServer(("127.0.0.1", 0), dispatcher)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    frames = _frames(4)
    try:
        with OscSender("127.0.0.1", server.server_address[1]) as sender:
            for k, frame in enumerate(frames, 1):  # one at a time: each bundle's messages stay together
                sender.send(frame)
                _wait(lambda: sum(a == "/choreo/locked" for a, _ in received) == k, 10, f"bundle {k}")
            assert sender.sent == 4 and sender.dropped == 0
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)

    per_frame = 1 + 1 + len(JOINTS) + 1 + 1  # frame, pose, joints, tempo, locked (+ beat on beat frames)
    assert len(received) == 4 * per_frame + sum(f.status["beat"] for f in frames)
    # One bundle per frame, its messages in order: split them at each /choreo/frame.
    bundles: list[dict] = []
    for address, args in received:
        if address == "/choreo/frame":
            bundles.append({})
        bundles[-1][address] = args
    for frame, got in zip(frames, bundles):
        pose = frame.pose.astype(np.float32)
        assert got["/choreo/frame"][0] == frame.index and isinstance(got["/choreo/frame"][0], int)
        assert got["/choreo/frame"][1] == pytest.approx(frame.time, abs=1e-6)
        np.testing.assert_array_equal(np.float32(got["/choreo/pose"]), pose.reshape(-1))  # float32 exactly
        for j, name in enumerate(JOINTS):
            np.testing.assert_array_equal(np.float32(got[f"/choreo/joint/{name}"]), pose[j])
        assert got["/choreo/tempo"] == (pytest.approx(123.5),)
        assert got["/choreo/locked"] == (int(frame.status["locked"]),)
        assert ("/choreo/beat" in got) == frame.status["beat"]
        if frame.status["beat"]:
            assert got["/choreo/beat"] == (1,)
    assert [a for a, _ in received[:2 + len(JOINTS)]] == ["/choreo/frame", "/choreo/pose", *(f"/choreo/joint/{n}" for n in JOINTS)]


def test_osc_target_and_its_errors():
    assert parse_target("127.0.0.1:9000") == ("127.0.0.1", 9000)
    assert parse_target("localhost:57120") == ("localhost", 57120)
    assert parse_target("[::1]:9000") == ("::1", 9000)
    for bad in ("9000", "host:", ":9000", "host:0", "host:70000", "host:port", "::1:9000"):
        with pytest.raises(ChoreoError) as err:
            parse_target(bad)
        assert "\n" not in str(err.value) and "HOST:PORT" in str(err.value)
    with pytest.raises(ChoreoError):
        OscSender("no-such-host.invalid", 9000)
    with OscSender("127.0.0.1", 9, prefix="/dancer/") as sender:
        assert sender.bundle(_frames(1)[0]).content(0).address == "/dancer/frame"


def test_a_missing_package_is_one_line(monkeypatch):
    import choreo.live.osc as osc
    import choreo.live.serve as serve

    for name in ("websockets", "websockets.asyncio", "websockets.asyncio.server", "pythonosc"):
        monkeypatch.setitem(sys.modules, name, None)  # import raises ImportError
    with pytest.raises(ChoreoError, match=r"^choreo live --serve needs the 'websockets' package: pip install 'choreo\[live\]'$"):
        serve.PageServer(port=0)
    with pytest.raises(ChoreoError, match=r"^choreo live --osc needs the 'python-osc' package"):
        osc.OscSender("127.0.0.1", 9000)


# ----------------------------------------------------------------------------------------- WebSocket
def test_is_public_and_control_validation():
    assert not any(is_public(h) for h in ("127.0.0.1", "localhost", "::1", "[::1]", "127.0.1.1"))
    assert all(is_public(h) for h in ("0.0.0.0", "", "::", "192.168.1.20", "example.org"))
    assert parse_control({"style": "locking", "strength": 0.7, "mix": " a:1 ", "bogus": 1}, STYLES) == {
        "style": "locking", "strength": 0.7, "mix": "a:1"}
    bad = [{"style": "ballet"}, {"style": 3}, {"strength": "0.5"}, {"strength": True}, {"strength": -1},
           {"strength": float("nan")}, {"mix": ["a"]}, {"mix": "x" * 501}, [1, 2], "text", None]  # fmt: skip
    assert all(parse_control(b, STYLES) == {} for b in bad)


def test_page_server_serves_the_page_frames_and_controls():
    controls: list[dict] = []

    def on_control(control):
        controls.append(control)
        if "mix" in control:
            raise RuntimeError("a bug in the caller's callback")  # logged, the server goes on

    from websockets.sync.client import connect

    threads_before = threading.active_count()
    server = PageServer(port=0, styles=STYLES, on_control=on_control)
    server.send(_frames(1)[0])  # before start: nothing happens
    server.start()
    try:
        assert server.port > 0 and server.url == f"http://127.0.0.1:{server.port}/"
        with urllib.request.urlopen(server.url, timeout=10) as r:
            assert r.status == 200 and r.headers["Content-Type"].startswith("text/html")
            page = r.read().decode()
        assert "<canvas" in page and "/ws" in page
        assert not any(ref in page for ref in ("http://", "https://", "<script src", "<link", "@import"))  # offline
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(server.url + "missing", timeout=10)
        assert err.value.code == 404

        frames = _frames(5)
        with connect(f"ws://127.0.0.1:{server.port}/ws", open_timeout=10) as ws:
            hello = json.loads(ws.recv(timeout=10))
            assert hello == {"type": "hello", "joints": list(JOINTS), "bones": [list(b) for b in BONES], "styles": STYLES}
            _wait(lambda: server.client_count == 1, 10, "the client to be registered")
            got = []
            for frame in frames:  # one at a time: a reader that keeps up gets every frame
                server.send(frame)
                got.append(json.loads(ws.recv(timeout=10)))
            for frame, msg in zip(frames, got):
                assert msg["type"] == "frame" and msg["i"] == frame.index and msg["t"] == round(frame.time, 4)
                assert np.abs(np.array(msg["pose"]) - frame.pose).max() <= 5e-5 + 1e-7
                assert msg["pose"] == np.round(frame.pose.astype(np.float64), 4).tolist()
                assert msg["status"] == frame.status
            # A burst faster than the reader: the latest frame arrives, older ones may be dropped.
            burst = [LiveFrame(100 + k, 4 + k / 30, frames[0].pose, _status(k)) for k in range(200)]
            start = time.perf_counter()
            for frame in burst:
                server.send(frame)
            assert time.perf_counter() - start < 0.2  # send() only hands the frame over (measured: ~5 µs each)
            last = None
            while last is None or last["i"] != 299:
                last = json.loads(ws.recv(timeout=10))
            # A missing joint goes as null; garbage and bad controls do not end the connection.
            nan_pose = frames[0].pose.copy()
            nan_pose[3] = np.nan
            server.send(LiveFrame(300, 10.0, nan_pose, _status(0, tempo=float("nan"))))
            msg = json.loads(ws.recv(timeout=10))
            assert msg["pose"][3] is None and msg["status"]["tempo"] is None
            for garbage in ("not json", "[1, 2]", '{"strength": "loud"}', b"\x00\xff", '{"style": "ballet"}'):
                ws.send(garbage)
            ws.send(json.dumps({"strength": 0.5}))
            ws.send(json.dumps({"mix": "locking:0.5,house:0.5"}))  # on_control raises: logged only
            ws.send(json.dumps({"style": "house", "extra": [1]}))
            ws.send(json.dumps({"type": "stats", "frames": 42, "fps": 29.9, "elapsed": 1.4}))
            _wait(lambda: len(controls) == 3, 10, "the controls")
            assert controls == [{"strength": 0.5}, {"mix": "locking:0.5,house:0.5"}, {"style": "house"}]
            _wait(lambda: server.client_stats, 10, "the stats")
            (stats,) = server.client_stats.values()
            assert (stats["frames"], stats["fps"], stats["elapsed"]) == (42, 29.9, 1.4)
            server.send(frames[1])
            assert json.loads(ws.recv(timeout=10))["i"] == 1  # still serving
        # A second client gets the hello and then the latest frame at once.
        with connect(f"ws://127.0.0.1:{server.port}/ws", open_timeout=10) as ws:
            assert json.loads(ws.recv(timeout=10))["type"] == "hello"
            assert json.loads(ws.recv(timeout=10))["i"] == 1
    finally:
        server.stop()
    server.stop()  # twice is fine
    assert threading.active_count() == threads_before
    with pytest.raises(OSError):  # the port is closed
        urllib.request.urlopen(f"http://127.0.0.1:{server.port}/", timeout=5)


def test_a_taken_port_is_one_line():
    with PageServer(port=0) as first:
        with pytest.raises(ChoreoError, match=f"cannot serve the live page on 127.0.0.1:{first.port}: "):
            PageServer(port=first.port).start()


# ------------------------------------------------------------------------------------------- browser
def _group_alive(pgid: int) -> list[int]:
    """Processes (not zombies) still in process group ``pgid``."""
    alive = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2 :].split()
            if int(fields[2]) == pgid and fields[0] != "Z":
                alive.append(int(entry))
    return alive


@pytest.fixture()
def _chromium_tmpdir(monkeypatch):
    """A $TMPDIR of the test's own for chromium, removed after it: chromium leaves its org.chromium.Chromium.*
    folder (the singleton socket) in $TMPDIR. Short, beside the user's: a socket's path has at most 107 bytes."""
    import shutil
    import tempfile

    folder = tempfile.mkdtemp(prefix="choreo-test-")
    monkeypatch.setenv("TMPDIR", folder)
    yield
    shutil.rmtree(folder, ignore_errors=True)


@pytest.mark.slow
def test_the_page_in_headless_chromium(tmp_path, _chromium_tmpdir):
    if SHOT.find_chromium() is None:
        pytest.skip("chromium is not installed (Debian: apt-get install chromium): the live page's browser test skips")
    import cv2

    controls: list[dict] = []
    poses = SHOT.swing_dance(5.0, travel=0.5)
    with PageServer(port=0, styles=STYLES, on_control=controls.append) as server:
        browser = SHOT.HeadlessChromium(server.url, (960, 600))
        try:
            _wait(lambda: server.client_count == 1, 30, "the page to connect")
            reports: list[dict] = []

            def watch(k):  # between frames: keep every new stats report, with when it came
                for stats in server.client_stats.values():
                    if not reports or stats["time"] != reports[-1]["time"]:
                        reports.append(stats)

            started = time.monotonic()
            took = SHOT.play(server, poses, on_tick=watch)
            ended = time.monotonic()
            assert took < len(poses) / 30 + 0.5, f"the test could not send at 30 frames/s ({took:.2f} s)"

            def counted():
                return max((stats["frames"] for stats in server.client_stats.values()), default=0)

            deadline = time.monotonic() + 5
            while counted() < len(poses) and time.monotonic() < deadline:
                time.sleep(0.05)
            # A page that keeps up gets every frame; a stall of the machine longer than the hand-off queue
            # (8 frames) could drop some.
            assert counted() >= 0.97 * len(poses), (server.client_stats, len(poses))
            # The reports whose whole second lay inside the dance: their frames over their page time.
            inside = [r for r in reports if started + 1.1 < r["time"] <= ended]
            assert len(inside) >= 2, reports
            rate = (inside[-1]["frames"] - inside[0]["frames"]) / (inside[-1]["elapsed"] - inside[0]["elapsed"])
            assert rate >= 29, (rate, reports)

            text = browser.evaluate("document.getElementById('text').textContent")
            assert "120.0 BPM" in text and "locked" in text and "locking" in text, text
            assert browser.evaluate("[...document.getElementById('style').options].map(o => o.value)") == STYLES
            browser.evaluate("(() => { const s = document.getElementById('style'); s.value = 'popping';"
                             " s.dispatchEvent(new Event('change')); })()")  # fmt: skip
            browser.evaluate("(() => { const s = document.getElementById('strength'); s.value = '0.7';"
                             " s.dispatchEvent(new Event('input')); })()")  # fmt: skip
            _wait(lambda: len(controls) >= 2, 10, "the page's controls")
            assert controls[:2] == [{"style": "popping"}, {"strength": 0.7}]

            png = browser.screenshot()
            panel = browser.evaluate("(() => { const r = document.getElementById('panel').getBoundingClientRect();"
                                     " return [r.left, r.top, r.right, r.bottom]; })()")  # fmt: skip
        finally:
            browser.close()
        assert not _group_alive(browser.process.pid), "chromium processes were left behind"
    path = tmp_path / "live-page.png"
    path.write_bytes(png)
    image = cv2.imread(str(path))[..., ::-1].astype(int)  # RGB
    assert image.shape[:2] == (600, 960)
    x0, y0, x1, y1 = (int(round(v)) for v in panel)
    image[max(y0 - 2, 0) : y1 + 2, max(x0 - 2, 0) : x1 + 2] = (16, 16, 24)  # the controls are not the figure

    def near(rgb):
        return np.abs(image - np.array(rgb)).max(-1) <= 40

    background = near((16, 16, 24)).mean()
    assert background > 0.9, background  # the rest is the dark background
    for role, rgb in (("left", (255, 140, 30)), ("right", (40, 150, 255)), ("centre", (235, 235, 235))):
        ys, xs = np.nonzero(near(rgb))
        assert len(ys) >= 300, (role, len(ys))
        assert np.ptp(ys) >= 150, (role, np.ptp(ys))  # a limb's length, not a stray mark
    ys, xs = np.nonzero(near((255, 140, 30)) | near((40, 150, 255)))
    assert 0.2 * 960 < xs.mean() < 0.8 * 960 and 0.2 * 600 < ys.mean() < 0.9 * 600  # in view
