"""The live dance as OSC over UDP (python-osc), for TouchDesigner, Resolume, Max, VJ tools.

Each frame is one OSC bundle (time tag "immediately") holding these messages (``/choreo`` is the
default prefix; ``OscSender(prefix=...)`` changes it):

=============================  =====================  ==================================================
address                        arguments              meaning
=============================  =====================  ==================================================
``/choreo/frame``              int index, float time  frame number (30 a second) and its time in seconds
``/choreo/pose``               42 floats              x0 y0 x1 y1 ... x20 y20: the 21 joints in JOINTS order
``/choreo/joint/<JointName>``  float x, float y       one per joint, e.g. ``/choreo/joint/LWrist``
``/choreo/beat``               int 1                  only in a frame that falls on a beat
``/choreo/tempo``              float BPM              the tracked tempo (0 before there is one)
``/choreo/locked``             int 0 or 1             1 while the beat tracker is locked on
=============================  =====================  ==================================================

Coordinates are choreo's model space: y up, in torso lengths (neck to mid-hip = 1), x to the viewer's
right, the dancer's travel included (the hips stay near 0, 0 when the dancer does not travel). Joint
names (OpenPose's, L/R are the dancer's own): Nose, Neck, RShoulder, RElbow, RWrist, LShoulder, LElbow,
LWrist, MidHip, RHip, RKnee, RAnkle, LHip, LKnee, LAnkle, REar, LEar, RHand, LHand, RToe, LToe. A missing
joint is sent as NaN. Floats are OSC's float32. A bundle is about 1.3 kB, 30 a second.
"""

from __future__ import annotations

import math
import socket

import numpy as np

from ..errors import ChoreoError, OutputError
from ..skeleton.layout import JOINTS
from .frames import LiveFrame

MISSING_PYTHON_OSC = "choreo live --osc needs the 'python-osc' package: pip install 'choreo[live]'"


def parse_target(value: str) -> tuple[str, int]:
    """``"HOST:PORT"`` (``"[::1]:9000"`` for an IPv6 address) -> ``(host, port)``."""
    text = str(value).strip()
    host, sep, port = text.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or not host or (":" in host and not text.startswith("[")) or not port.isdigit() or not 0 < int(port) < 65536:
        raise OutputError(f"--osc takes HOST:PORT, e.g. 127.0.0.1:9000, got {value!r}")
    return host, int(port)


class OscSender:
    """Sends each :class:`LiveFrame` as one OSC bundle to ``host:port`` over UDP (see the module's table).

    ``send`` never blocks and never raises: a datagram the network refuses is dropped and counted in
    :attr:`dropped` (:attr:`last_error` says why). ``close()`` (or ``with``) closes the socket.
    """

    def __init__(self, host: str, port: int, prefix: str = "/choreo"):
        try:
            from pythonosc import osc_bundle_builder, osc_message_builder, udp_client
        except ImportError:
            raise ChoreoError(MISSING_PYTHON_OSC) from None
        self._bundle, self._message = osc_bundle_builder, osc_message_builder
        self.host, self.port = host, int(port)
        self.prefix = "/" + prefix.strip("/") if prefix.strip("/") else ""
        try:  # resolve once: the client would look a host name up again for every datagram
            address = socket.getaddrinfo(host, self.port, type=socket.SOCK_DGRAM)[0][4][0]
            self._client = udp_client.UDPClient(address, self.port)
        except OSError as exc:
            raise OutputError(f"--osc {host}:{port}: {exc.strerror or exc}") from None
        self._joint_addresses = [f"{self.prefix}/joint/{name}" for name in JOINTS]
        self.sent = 0
        self.dropped = 0
        self.last_error: str = ""

    def __enter__(self) -> "OscSender":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._client.close()

    def bundle(self, frame: LiveFrame):
        """The python-osc bundle of one frame."""
        p = np.asarray(frame.pose, np.float64).reshape(len(JOINTS), 2).tolist()
        status = frame.status or {}
        bundle = self._bundle.OscBundleBuilder(self._bundle.IMMEDIATELY)

        def message(address: str, *args) -> None:
            m = self._message.OscMessageBuilder(address=address)
            for value in args:
                m.add_arg(value, m.ARG_TYPE_INT if isinstance(value, int) else m.ARG_TYPE_FLOAT)
            bundle.add_content(m.build())

        message(f"{self.prefix}/frame", int(frame.index), float(frame.time))
        message(f"{self.prefix}/pose", *(float(v) for xy in p for v in xy))
        for address, (x, y) in zip(self._joint_addresses, p):
            message(address, float(x), float(y))
        if status.get("beat"):
            message(f"{self.prefix}/beat", 1)
        tempo = float(status.get("tempo") or 0.0)
        message(f"{self.prefix}/tempo", tempo if math.isfinite(tempo) else 0.0)
        message(f"{self.prefix}/locked", int(bool(status.get("locked"))))
        return bundle.build()

    def send(self, frame: LiveFrame) -> None:
        """Send one frame's bundle (dropped, and counted, when the socket refuses it)."""
        try:
            self._client.send(self.bundle(frame))
            self.sent += 1
        except OSError as exc:  # BlockingIOError (buffer full), unreachable network, ...
            self.dropped += 1
            self.last_error = exc.strerror or str(exc)
