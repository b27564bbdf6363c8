"""A screenshot of the live page (`choreo live --serve`) in headless Chromium: docs/live-page.png.

    python scripts/live_page_screenshot.py [--out docs/live-page.png] [--size 1280x720] [--synthetic]
    python scripts/live_page_screenshot.py --live examples/song.wav --style locking --seconds 12   (docs/live-page.png)

It serves the page with :class:`choreo.live.serve.PageServer`, opens it in Debian's headless
``chromium``, sends it a dance at 30 frames/s for a few seconds (the default model's locking dance of
the bundled example song, seed 0; ``--synthetic``: a standing dancer swinging its arms, no model needed)
and captures the page through the DevTools protocol (``Page.captureScreenshot``). ``--live SONG`` runs the
real ``choreo live SONG --serve`` instead and captures its page after ``--seconds`` of dancing.
``tests/test_live_outputs.py`` drives the browser with the same helpers: :class:`HeadlessChromium`,
:func:`swing_dance` and :func:`play`.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path
from typing import Optional

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FPS = 30


def find_chromium() -> Optional[str]:
    """Debian's ``chromium`` (or ``chromium-browser``) on PATH, or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


class HeadlessChromium:
    """A headless Chromium on ``url`` in a process group of its own, driven over the DevTools protocol.

    ``with HeadlessChromium(url) as browser: browser.evaluate("1 + 1"); png = browser.screenshot()``.
    Closing kills the whole process group (browser, renderers, zygotes, crash handler) and removes the
    temporary profile."""

    def __init__(self, url: str, size: tuple[int, int] = (960, 600), binary: Optional[str] = None, timeout: float = 30):
        binary = binary or find_chromium()
        if binary is None:
            raise RuntimeError("chromium is not installed (Debian: apt-get install chromium)")
        self.profile = tempfile.mkdtemp(prefix="choreo-chromium-")
        flags = [
            "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
            "--no-default-browser-check", "--disable-extensions", "--disable-background-networking",
            "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
            "--disable-backgrounding-occluded-windows", "--disable-component-update", "--mute-audio",
            "--hide-scrollbars", "--force-device-scale-factor=1", f"--window-size={size[0]},{size[1]}",
            "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0", f"--user-data-dir={self.profile}",
        ]  # fmt: skip
        self.process = subprocess.Popen([binary, *flags, url], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                        stderr=subprocess.DEVNULL, start_new_session=True)  # fmt: skip
        self._ws = None
        self._id = 0
        self._stack = contextlib.ExitStack()
        try:
            self._connect(timeout)
            # The viewport is exactly `size` (a headless window's own size leaves room for absent browser UI).
            self.call("Emulation.setDeviceMetricsOverride", width=size[0], height=size[1], deviceScaleFactor=1,
                      mobile=False)  # fmt: skip
        except BaseException:
            self.close()
            raise

    def _connect(self, timeout: float) -> None:
        from websockets.sync.client import connect

        port_file = Path(self.profile) / "DevToolsActivePort"
        deadline = time.monotonic() + timeout
        while True:
            if self.process.poll() is not None:
                raise RuntimeError(f"chromium exited at start with code {self.process.returncode}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"chromium did not open its DevTools port within {timeout:.0f} s")
            lines = port_file.read_text().split() if port_file.exists() else []
            if lines:
                try:
                    with urllib.request.urlopen(f"http://127.0.0.1:{lines[0]}/json/list", timeout=5) as r:
                        pages = [t for t in json.load(r) if t.get("type") == "page"]
                except OSError:
                    pages = []
                if pages:
                    break
            time.sleep(0.1)
        self._ws = self._stack.enter_context(connect(pages[0]["webSocketDebuggerUrl"], max_size=None, open_timeout=timeout))

    def call(self, method: str, timeout: float = 30, **params) -> dict:
        """One DevTools command; its result (events that arrive meanwhile are dropped)."""
        self._id += 1
        self._ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        deadline = time.monotonic() + timeout
        while True:
            reply = json.loads(self._ws.recv(timeout=max(deadline - time.monotonic(), 0.01)))
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})

    def evaluate(self, expression: str):
        """The value of a JavaScript expression in the page (JSON-serialisable values)."""
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression}: {result['exceptionDetails'].get('text')}")
        return result["result"].get("value")

    def screenshot(self) -> bytes:
        """The page as PNG bytes."""
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])

    def close(self) -> None:
        try:
            self._stack.close()
        except Exception:  # noqa: BLE001 - the browser is killed next anyway
            pass
        self._ws = None
        try:  # the group, even when the launcher itself has ended: its children may not have
            os.killpg(self.process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.process.wait(timeout=10)
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self) -> "HeadlessChromium":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# A standing pose in model space (y up, torso = neck to mid-hip = 1, hips at 0, 0), the proportions of a
# real coach clip's dancer; the dancer's right is on the viewer's left.
_STAND = {
    "Nose": (0.0, 1.2), "Neck": (0.0, 1.0), "MidHip": (0.0, 0.0), "REar": (-0.12, 1.3), "LEar": (0.12, 1.3),
    "RShoulder": (-0.27, 0.98), "RHip": (-0.16, 0.0), "RKnee": (-0.19, -0.66), "RAnkle": (-0.19, -1.3),
    "RToe": (-0.28, -1.42),
}  # fmt: skip


def swing_dance(seconds: float, bpm: float = 120.0, travel: float = 0.0) -> np.ndarray:
    """``(T, 21, 2)`` float32 at 30 fps: a dancer bouncing on every beat and swinging its arms over
    two beats (one up while the other comes down), swaying the hips; ``travel`` torso lengths side to
    side every 8 bars."""
    from choreo.skeleton.layout import JOINT_INDEX as J, NUM_JOINTS

    t = np.arange(int(round(seconds * FPS))) / FPS
    beat = 2 * np.pi * t * bpm / 60
    poses = np.zeros((len(t), NUM_JOINTS, 2))
    for name, (x, y) in _STAND.items():
        poses[:, J[name]] = (x, y)
        if name[0] == "R":
            poses[:, J["L" + name[1:]]] = (-x, y)
    drop = 0.07 * (1 - np.cos(beat)) / 2  # the knees bend on each beat
    upper = [J[n] for n in ("Nose", "Neck", "MidHip", "REar", "LEar", "RShoulder", "LShoulder", "RHip", "LHip")]
    poses[:, upper, 1] -= drop[:, None]
    poses[:, upper, 0] += 0.08 * np.sin(beat / 2)[:, None]
    for knee, out in ((J["RKnee"], -1), (J["LKnee"], 1)):
        poses[:, knee, 0] += out * 0.6 * drop + 0.04 * np.sin(beat / 2)
        poses[:, knee, 1] -= 0.5 * drop
    for side, out, phase in (("R", -1, 0.0), ("L", 1, np.pi)):
        lift = (1 - np.cos(beat / 2 + phase)) / 2  # 0 .. 1 over two beats
        a = 0.25 + 2.2 * lift  # the upper arm from hanging (0) to above the shoulder
        b = a + 0.3 + 0.5 * lift  # the forearm bends further out
        shoulder = poses[:, J[side + "Shoulder"]]
        elbow = shoulder + 0.55 * np.stack([out * np.sin(a), -np.cos(a)], -1)
        wrist = elbow + 0.48 * np.stack([out * np.sin(b), -np.cos(b)], -1)
        poses[:, J[side + "Elbow"]], poses[:, J[side + "Wrist"]] = elbow, wrist
        poses[:, J[side + "Hand"]] = wrist + 0.15 * np.stack([out * np.sin(b), -np.cos(b)], -1)
    poses[..., 0] += travel * np.sin(2 * np.pi * t * bpm / 60 / 32)[:, None]
    return poses.astype(np.float32)


def play(server, poses: np.ndarray, bpm: float = 120.0, style: str = "locking", on_tick=None) -> float:
    """Send ``poses`` to ``server`` at 30 frames/s on a steady clock, with a status of a locked dance
    at ``bpm`` (a beat every 60 / bpm s); ``on_tick(k)`` runs after each frame. Returns the seconds taken."""
    from choreo.live.frames import LiveFrame

    start = time.perf_counter()
    period = 60.0 / bpm
    for k, pose in enumerate(poses):
        wait = start + k / FPS - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
        t = k / FPS
        status = {"tempo": bpm, "locked": k > FPS, "latency_ms": 4.0 + (k % 7) * 0.5, "style": style,
                  "strength": 1.0, "mix": "", "beat": (t % period) < 1 / FPS}  # fmt: skip
        server.send(LiveFrame(k, t, pose, status))
        if on_tick is not None:
            on_tick(k)
    return time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "live-page.png")
    parser.add_argument("--size", default="1280x720")
    parser.add_argument("--seconds", type=float, default=4.1, help="how long to dance before the screenshot")
    parser.add_argument("--start", type=float, default=8.0, help="where in the dance to begin, in seconds")
    parser.add_argument("--synthetic", action="store_true", help="a swinging standing dancer instead of a model's dance")
    parser.add_argument("--live", type=Path, metavar="SONG", help="run `choreo live SONG --serve` itself (the real thing, "
                        "in real time) and capture its page after --seconds")
    parser.add_argument("--style", default="locking")
    args = parser.parse_args(argv)
    if args.live is not None:
        return _live(args)
    from choreo.live.serve import PageServer

    size = tuple(int(v) for v in args.size.lower().split("x"))
    styles = sorted(p.stem for p in (ROOT / "models" / "styles" / "graph-v2").glob("*.json")) or ["locking"]
    seconds = args.seconds + 1.5  # the dance goes on while the screenshot is taken
    bpm = 120.0
    if args.synthetic:
        poses = swing_dance(seconds, bpm)
    else:
        import choreo

        dance = choreo.generate(ROOT / "examples" / "song.wav", style="locking", seed=0)
        first = int(args.start * FPS)
        poses = dance.poses[first : first + int(seconds * FPS)]
        bpm = float(dance.metadata.get("tempo_bpm") or bpm)
    with PageServer(port=0, styles=styles) as server, HeadlessChromium(server.url, size) as browser:
        deadline = time.monotonic() + 30
        while server.client_count == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        dancer = threading.Thread(target=play, args=(server, poses, bpm))
        dancer.start()
        time.sleep(args.seconds)
        png = browser.screenshot()
        dancer.join()
    return _write_png(args.out, png)


def _write_png(out: Path, png: bytes) -> int:
    """``png`` to ``out`` atomically (a temp file beside it, then a rename); its path on stdout."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    tmp.write_bytes(png)
    os.replace(tmp, out)
    print(out)
    return 0


def _live(args) -> int:
    """The page of a real `choreo live SONG --serve` run, captured after ``args.seconds`` of dancing."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    size = tuple(int(v) for v in args.size.lower().split("x"))
    cmd = [sys.executable, "-m", "choreo.cli", "live", str(args.live), "--style", args.style, "--seed", "0", "--serve",
           "--port", str(port), "--no-play", "-q"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        url = f"http://127.0.0.1:{port}/"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            with contextlib.suppress(OSError), urllib.request.urlopen(url, timeout=1):
                break
            if proc.poll() is not None:
                raise SystemExit(f"choreo live ended: {proc.stderr.read().decode()[-500:]}")
            time.sleep(0.2)
        with HeadlessChromium(url, size) as browser:
            time.sleep(args.seconds)
            png = browser.screenshot()
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGINT)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(10)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    return _write_png(args.out, png)


if __name__ == "__main__":
    sys.exit(main())
