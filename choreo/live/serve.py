"""The live web page: a canvas that draws the dancer as it dances, fed over a WebSocket.

:class:`PageServer` runs the ``websockets`` library's asyncio server in a thread of its own; one port
serves the page (HTTP GET ``/``, from ``process_request``) and the WebSocket (``/ws``). JSON messages:
server -> page ``{"type": "hello", "joints", "bones", "styles"}`` on connect, then ``{"type": "frame",
"i", "t", "pose": [[x, y] x 21] (4 decimals, null for a missing joint), "status"}`` (a page that reads
slower than frames come gets the latest only: dropped, never queued); page -> server a control
(``{"style": "locking"}``, ``{"strength": 0.7}``, ``{"mix": "..."}``: :func:`parse_control`, then
``on_control``) and every second ``{"type": "stats", "frames", "fps", "elapsed"}`` (``client_stats``).
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import json
import logging
import math
import threading
import time
from collections import deque
from importlib import resources
from typing import Callable, Optional, Sequence

import numpy as np

from ..errors import ChoreoError, OutputError
from ..skeleton.layout import BONES, JOINTS
from .frames import LiveFrame

MISSING_WEBSOCKETS = "choreo live --serve needs the 'websockets' package: pip install 'choreo[live]'"
HANDOFF = 8  # frames that may wait for the server's thread (a longer stall keeps the newest)

_LOG = logging.getLogger(__name__)
_LOG.addHandler(logging.NullHandler())  # the library's handshake errors never reach stderr by themselves


def is_public(host: Optional[str]) -> bool:
    """False for a loopback host (``127.0.0.1``, ``::1``, ``localhost``), True for anything else, including
    ``0.0.0.0`` and ``""`` (every interface): the page can then be opened from other machines."""
    h = (host or "").strip().strip("[]").lower()
    try:
        return not (h == "localhost" or h.endswith(".localhost") or ipaddress.ip_address(h).is_loopback)
    except ValueError:
        return True


def _value(v):
    """A status value as JSON takes it: bools and strings as they are, numbers as finite floats or null."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, float, np.integer, np.floating)):
        f = float(v)
        return round(f, 4) if math.isfinite(f) else None
    return None if v is None else str(v)


def frame_message(frame: LiveFrame) -> str:
    """The JSON text of one frame message."""
    pose = np.round(np.asarray(frame.pose, np.float64).reshape(len(JOINTS), 2), 4)
    if np.isfinite(pose).all():
        points = pose.tolist()
    else:
        points = [[x, y] if math.isfinite(x) and math.isfinite(y) else None for x, y in pose.tolist()]
    status = {str(k): _value(v) for k, v in dict(frame.status).items()}
    message = {"type": "frame", "i": int(frame.index), "t": _value(float(frame.time)), "pose": points, "status": status}
    return json.dumps(message, separators=(",", ":"), allow_nan=False)


def parse_control(data, styles: Sequence[str] = ()) -> dict:
    """The valid controls of a page message: ``style`` (a str; one of ``styles`` when that is not empty),
    ``strength`` (a number from 0 to 10), ``mix`` (a str of up to 500 characters, "" for none). Anything
    else is left out."""
    if not isinstance(data, dict):
        return {}
    out = {}
    style = data.get("style")
    if isinstance(style, str) and 0 < len(style.strip()) <= 100 and (not styles or style.strip() in styles):
        out["style"] = style.strip()
    strength = data.get("strength")
    if isinstance(strength, (int, float)) and not isinstance(strength, bool) and 0 <= strength <= 10:
        out["strength"] = float(strength)  # (NaN fails the comparison)
    mix = data.get("mix")
    if isinstance(mix, str) and len(mix) <= 500:
        out["mix"] = mix.strip()
    return out


class _Client:
    """One connected page: the latest frame message not yet sent to it, and an event to wake its writer."""

    def __init__(self, ws):
        self.ws = ws
        self.latest: Optional[str] = None
        self.wake = asyncio.Event()
        self.name = ":".join(str(v) for v in (ws.remote_address or ("?",))[:2])  # "host:port"


class PageServer:
    """The live page and its WebSocket on :attr:`url` (``port`` 0: a free one, in :attr:`port` after start).

    ``start()`` serves from a thread with its own asyncio loop; ``send(frame)``, from any thread, returns at
    once; ``stop()`` closes the connections, the port and the thread. ``on_control(dict)`` is called in the
    server's thread with each valid control (:func:`parse_control`); an exception in it is only logged."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, styles: Sequence[str] = (),
                 on_control: Optional[Callable[[dict], None]] = None):  # fmt: skip
        try:
            from websockets.asyncio.server import serve
            from websockets.exceptions import ConnectionClosed
        except ImportError:
            raise ChoreoError(MISSING_WEBSOCKETS) from None
        self._serve, self._closed = serve, ConnectionClosed
        self.host, self.port = host, int(port)
        self.styles, self.on_control = [str(s) for s in styles], on_control
        self._page = resources.files(__package__).joinpath("page.html").read_bytes().decode("utf-8")
        hello = {"type": "hello", "joints": list(JOINTS), "bones": [list(b) for b in BONES], "styles": self.styles}
        self._hello = json.dumps(hello, separators=(",", ":"))
        self._lock = threading.Lock()
        self._pending: deque = deque(maxlen=HANDOFF)  # frames given to send(), not yet published, oldest first
        self._scheduled = False
        self._last_message: Optional[str] = None
        self._clients: dict = {}  # connection -> _Client; touched in the server's thread only
        self._stats: dict[str, dict] = {}
        self._loop = self._server = self._thread = None  # while serving: its loop, server and thread

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("", "0.0.0.0") else "::1" if self.host == "::" else self.host
        return f"http://{f'[{host}]' if ':' in host else host}:{self.port}/"

    @property
    def client_count(self) -> int:  # pages connected now
        return len(self._clients)

    @property
    def client_stats(self) -> dict[str, dict]:
        """What each page said it received, by its address: ``{"frames", "fps", "elapsed", "time"}``
        (``time``: ``time.monotonic()`` of the report; a page that left keeps its last one)."""
        with self._lock:
            return {name: dict(stats) for name, stats in self._stats.items()}

    def __enter__(self) -> "PageServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self) -> "PageServer":
        if self._thread is not None:
            return self
        ready, failed = threading.Event(), []  # failed: the exception of a server that could not start
        self._pending.clear()
        self._scheduled = False
        self._thread = threading.Thread(target=self._run, args=(ready, failed), name="choreo-live-page", daemon=True)
        self._thread.start()
        ready.wait()
        if failed:
            self._thread.join()
            self._thread, exc = None, failed[0]
            why = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
            raise OutputError(f"cannot serve the live page on {self.host}:{self.port}: {why}")
        return self

    def _run(self, ready: threading.Event, failed: list) -> None:
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        try:
            self._server = loop.run_until_complete(self._open())
            self.port = self._server.sockets[0].getsockname()[1]
            self._loop = loop
        except BaseException as exc:  # e.g. the port is taken
            failed.append(exc)
        ready.set()
        if failed:
            return loop.close()
        try:
            loop.run_forever()
        finally:
            tasks = asyncio.all_tasks(loop)
            for task in tasks:
                task.cancel()
            loop.run_until_complete(asyncio.gather(*tasks, return_exceptions=True))
            loop.run_until_complete(loop.shutdown_asyncgens())
            loop.close()

    async def _open(self):
        return await self._serve(self._handler, self.host, self.port, process_request=self._http, compression=None,
                                 max_size=2**16, close_timeout=1, logger=_LOG)  # fmt: skip

    def stop(self) -> None:
        """Close every connection, the port and the thread (safe to call twice)."""
        thread, loop = self._thread, self._loop
        if thread is None or loop is None:
            return
        with contextlib.suppress(Exception):  # stop as far as it goes
            asyncio.run_coroutine_threadsafe(self._shutdown(), loop).result(timeout=5)
        loop.call_soon_threadsafe(loop.stop)
        thread.join(timeout=5)
        self._thread = self._loop = self._server = None

    async def _shutdown(self) -> None:
        self._server.close()  # closes the connections too (code 1001, going away)
        await asyncio.wait_for(self._server.wait_closed(), timeout=3)

    def send(self, frame: LiveFrame) -> None:
        """Hand a frame to every connected page; returns at once (nothing before ``start()``/after ``stop()``).
        A page still taking the previous frame gets only the latest when it is ready: frames drop, never
        queue. Frames reach the server's thread in order, so a page that keeps up gets every one."""
        if (loop := self._loop) is None:
            return
        with self._lock:
            self._pending.append(frame)
            if self._scheduled:
                return
            self._scheduled = True
        try:
            loop.call_soon_threadsafe(self._publish)
        except RuntimeError:  # the loop has just closed
            pass

    def _publish(self) -> None:
        with self._lock:
            frame = self._pending.popleft()
            more = self._scheduled = bool(self._pending)
        try:
            message = frame_message(frame)
        except Exception:  # noqa: BLE001 - a malformed frame is dropped, the server goes on
            _LOG.warning("a live frame could not be encoded", exc_info=True)
            message = None
        if message is not None:
            self._last_message = message
            for client in self._clients.values():
                client.latest = message
                client.wake.set()
        if more:  # the next one after the writers woken here have sent this one (call_soon keeps the order)
            self._loop.call_soon(self._publish)

    def _http(self, connection, request):
        """``process_request``: the page for ``/``, the WebSocket handshake for ``/ws``, else 404."""
        path = request.path.split("?", 1)[0]
        if path == "/ws":
            return None
        if path in ("/", "/index.html"):
            response = connection.respond(200, self._page)
            del response.headers["Content-Type"]
            response.headers["Content-Type"] = "text/html; charset=utf-8"
            response.headers["Cache-Control"] = "no-store"
            return response
        return connection.respond(404, "Not found: the page is at / and its WebSocket at /ws\n")

    async def _handler(self, ws) -> None:
        client = _Client(ws)
        writer = asyncio.create_task(self._writer(client))  # it sends once woken: after the hello
        try:
            await ws.send(self._hello)
            self._clients[ws] = client
            if self._last_message is not None:  # the latest frame at once, for a dance that has paused
                client.latest = self._last_message
                client.wake.set()
            async for message in ws:
                self._receive(client, message)
        except self._closed:
            pass
        finally:
            self._clients.pop(ws, None)
            writer.cancel()

    async def _writer(self, client: _Client) -> None:
        try:
            while True:
                await client.wake.wait()
                client.wake.clear()
                message, client.latest = client.latest, None  # set together with the wake-up: never None here
                await client.ws.send(message)  # waits while the client's buffer is full: frames drop meanwhile
        except self._closed:
            pass

    def _receive(self, client: _Client, message) -> None:
        try:
            data = json.loads(message)
        except (ValueError, TypeError):
            return
        if not isinstance(data, dict):
            return
        if data.get("type") == "stats":
            stats = {k: data.get(k) for k in ("frames", "fps", "elapsed")}
            if all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in stats.values()):
                stats["time"] = time.monotonic()
                with self._lock:
                    self._stats[client.name] = stats
            return
        control = parse_control(data, self.styles)
        if control and self.on_control is not None:
            try:
                self.on_control(control)
            except Exception:  # noqa: BLE001 - the caller's bug must not end the server
                _LOG.warning("on_control failed for %r", control, exc_info=True)
