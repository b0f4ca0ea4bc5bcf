"""The camera's video interface: each eye, and both side by side, as an MJPEG stream over HTTP
(``multipart/x-mixed-replace``, what IP cameras serve and what ``cv2.VideoCapture`` and
browsers read), a snapshot of each, and the calibration as JSON. The wire format is
docs/protocols.md §15.

Paths (GET or HEAD; anything else 404 or 405): ``/left.mjpg``, ``/right.mjpg``,
``/pair.mjpg`` (left | right in one image: a plain ``VideoCapture`` always gets a matched
pair), ``/left.jpg``, ``/right.jpg``, ``/pair.jpg`` (the latest frame once),
``/calibration.json``, and ``/`` (a page showing the three streams).

Every part of a stream, and every snapshot, carries the frame's ``X-Frame-Sequence`` (frame k
of the run: its pose is the truth at the k-th frame deadline) and ``X-Model-Time-Ns`` (the
pose's model time), so that a reader that parses the multipart stream can match the two eyes.

Isolation: the renderer only publishes frames (:meth:`FrameHub.publish`, never blocking);
each client has a thread of its own that waits for the next frame and sends the newest, and
its socket's send buffer holds about one part (not the megabytes Linux would grow it to), so
a slow client skips frames (counted) instead of reading old ones; one that does not read at
all is dropped after ``send_timeout_s``. JPEG encoding happens once per frame and kind (left,
right, pair), by the renderer for the kinds that have clients, else on demand; so does the
rendering itself: a frame that no client waits for and the log does not take is published
deferred (:meth:`Frame.deferred`) and rendered only if a snapshot or a late client asks for it.
"""

from __future__ import annotations

import contextlib
import http.server
import json
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Final

import cv2
import numpy as np
from numpy.typing import NDArray

#: the streams and snapshots
KINDS: Final = ("left", "right", "pair")
BOUNDARY: Final = "hilbridgeframe"
CONTENT_TYPE: Final = f"multipart/x-mixed-replace; boundary={BOUNDARY}"
SEQUENCE_HEADER: Final = "X-Frame-Sequence"
MODEL_TIME_HEADER: Final = "X-Model-Time-Ns"
#: the accept loop's select timeout (s): a fallback only, close() wakes it by connecting
_ACCEPT_POLL_S: Final = 2.0
#: the smallest send buffer a stream's socket gets (bytes; see _Handler._bound_send_buffer)
_MIN_SEND_BUFFER: Final = 16 * 1024


U8 = NDArray[np.uint8]


class Frame:
    """One stereo frame: both eyes' pixels, their JPEGs made once on first use. A *deferred*
    frame (:meth:`deferred`) has only its pose's render: the pixels are made when something
    first asks for them (a client, a snapshot, the log), so a frame nobody takes costs
    nothing; a frame's pixels depend only on its pose, sequence number and seed, so they are
    the same whenever they are made."""

    __slots__ = ("_jpeg", "_left", "_lock", "_render", "_right", "quality", "seq", "t_ns")

    def __init__(self, seq: int, t_ns: int, left: U8, right: U8, quality: int) -> None:
        self.seq, self.t_ns = seq, t_ns
        self._left, self._right = left, right
        self._render: Callable[[], tuple[U8, U8]] | None = None
        self.quality = quality
        self._jpeg: dict[str, bytes] = {}
        self._lock = threading.Lock()

    @classmethod
    def deferred(
        cls, seq: int, t_ns: int, render: Callable[[], tuple[U8, U8]], quality: int
    ) -> Frame:
        """A frame whose pixels ``render()`` makes on first use (once, whichever thread
        asks first)."""
        empty = np.empty((0, 0), dtype=np.uint8)
        frame = cls(seq, t_ns, empty, empty, quality)
        frame._render = render
        return frame

    @property
    def rendered(self) -> bool:
        """Whether the pixels are made."""
        return self._render is None

    def pixels(self) -> tuple[U8, U8]:
        """Both eyes' pixels, rendered now if they are not yet."""
        if self._render is not None:
            with self._lock:
                if self._render is not None:
                    self._left, self._right = self._render()
                    self._render = None
        return self._left, self._right

    @property
    def left(self) -> U8:
        return self.pixels()[0]

    @property
    def right(self) -> U8:
        return self.pixels()[1]

    def jpeg(self, kind: str) -> bytes:
        """The JPEG of ``kind`` (left, right or pair), encoded on the first call."""
        data = self._jpeg.get(kind)
        if data is None:
            left, right = self.pixels()
            with self._lock:
                data = self._jpeg.get(kind)
                if data is None:
                    image = {"left": left, "right": right}.get(kind)
                    if image is None:
                        image = np.hstack((left, right))
                    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
                    if not ok:  # pragma: no cover - libjpeg does not fail on 8-bit images
                        raise RuntimeError("JPEG encoding failed")
                    data = buf.tobytes()
                    self._jpeg[kind] = data
        return data


@dataclass
class StreamStats:
    """Per kind: clients now and in all, parts sent, frames a slow client skipped, clients
    dropped because they stopped reading."""

    clients: int = 0
    connections: int = 0
    parts: int = 0
    skipped: int = 0
    timeouts: int = 0


@dataclass
class _HubState:
    frame: Frame | None = None
    closed: bool = False
    stats: dict[str, StreamStats] = field(default_factory=lambda: {k: StreamStats() for k in KINDS})


class FrameHub:
    """The latest frame, for the clients' threads to wait on."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._state = _HubState()

    @property
    def stats(self) -> dict[str, StreamStats]:
        return self._state.stats

    def wanted(self) -> list[str]:
        """The kinds that have a client now (the renderer encodes them at once)."""
        return [k for k, s in self._state.stats.items() if s.clients > 0]

    def publish(self, frame: Frame) -> None:
        with self._cond:
            self._state.frame = frame
            self._cond.notify_all()

    def latest(self) -> Frame | None:
        return self._state.frame

    def wait_newer(self, seq: int, timeout_s: float) -> Frame | None:
        """The latest frame if it is newer than ``seq``, waiting up to ``timeout_s``; None if
        there is none by then or the hub is closed."""
        with self._cond:
            ok = self._cond.wait_for(
                lambda: (
                    self._state.closed
                    or (self._state.frame is not None and self._state.frame.seq > seq)
                ),
                timeout_s,
            )
            if not ok or self._state.closed:
                return None
            return self._state.frame

    def close(self) -> None:
        with self._cond:
            self._state.closed = True
            self._cond.notify_all()

    @property
    def closed(self) -> bool:
        return self._state.closed


INDEX_HTML: Final = """<!doctype html>
<html><head><meta charset="utf-8"><title>hilbridge stereo camera</title></head>
<body style="background:#222;color:#ddd;font-family:sans-serif">
<h1>hilbridge stereo camera</h1>
<p>left | right, %(width)d&times;%(height)d per eye at %(rate)g Hz
(<a href="/calibration.json" style="color:#9cf">calibration</a>)</p>
<p><img src="/pair.mjpg" alt="left | right"></p>
<p><img src="/left.mjpg" alt="left"> <img src="/right.mjpg" alt="right"></p>
</body></html>
"""


class _Handler(http.server.BaseHTTPRequestHandler):
    server: _Server
    protocol_version = "HTTP/1.0"  # one request per connection; a stream ends with it

    def log_message(self, format: str, *args: Any) -> None:
        """Quiet: the worker's stderr is read only when it dies."""

    def do_HEAD(self) -> None:
        self._serve(head=True)

    def do_GET(self) -> None:
        self._serve(head=False)

    def _serve(self, head: bool) -> None:
        path = self.path.split("?", 1)[0]
        srv = self.server
        if path in ("/", "/index.html"):
            self._static(srv.index_html.encode(), "text/html; charset=utf-8", head)
        elif path == "/calibration.json":
            self._static(srv.calibration_json, "application/json", head)
        elif path.endswith(".jpg") and path[1:-4] in KINDS:
            self._snapshot(path[1:-4], head)
        elif path.endswith(".mjpg") and path[1:-5] in KINDS:
            self._stream(path[1:-5], head)
        else:
            self.send_error(
                404,
                "not found",
                f"paths: /, /calibration.json, /{{{','.join(KINDS)}}}.mjpg and .jpg",
            )

    def _static(self, body: bytes, content_type: str, head: bool) -> None:
        self.send_response(200)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        if not head:
            self.wfile.write(body)

    def _frame_headers(self, frame: Frame) -> None:
        self.send_header(SEQUENCE_HEADER, str(frame.seq))
        self.send_header(MODEL_TIME_HEADER, str(frame.t_ns))

    def _snapshot(self, kind: str, head: bool) -> None:
        frame = self.server.hub.latest() or self.server.hub.wait_newer(-1, 5.0)
        if frame is None:
            self.send_error(503, "no frame yet")
            return
        body = frame.jpeg(kind)
        self.send_response(200)
        self.send_header("Content-Type", "image/jpeg")
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self._frame_headers(frame)
        self.end_headers()
        if not head:
            self.wfile.write(body)

    def _stream(self, kind: str, head: bool) -> None:
        hub = self.server.hub
        self.connection.settimeout(self.server.send_timeout_s)
        self.send_response(200)
        self.send_header("Content-Type", CONTENT_TYPE)
        self.send_header("Cache-Control", "no-store")
        self.send_header("Pragma", "no-cache")
        self.send_header("Connection", "close")
        self.end_headers()
        if head:
            return
        stats = hub.stats[kind]
        stats.clients += 1
        stats.connections += 1
        self.server.active.add(self.connection)
        last = -1
        try:
            while not hub.closed:
                frame = hub.wait_newer(last, 0.5)
                if frame is None:
                    continue
                if last >= 0:
                    stats.skipped += frame.seq - last - 1
                body = frame.jpeg(kind)
                head_bytes = (
                    f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                    f"Content-Length: {len(body)}\r\n{SEQUENCE_HEADER}: {frame.seq}\r\n"
                    f"{MODEL_TIME_HEADER}: {frame.t_ns}\r\n\r\n"
                ).encode("ascii")
                if last < 0:
                    self._bound_send_buffer(len(head_bytes) + len(body))
                self.wfile.write(head_bytes + body + b"\r\n")
                self.wfile.flush()
                stats.parts += 1
                last = frame.seq
        except TimeoutError:  # it stopped reading: dropped, its thread freed
            stats.timeouts += 1
        except (OSError, ValueError):  # it went away (or the server closed its socket)
            pass
        finally:
            stats.clients -= 1
            self.server.active.discard(self.connection)

    def _bound_send_buffer(self, part_bytes: int) -> None:
        """Hold about one part in the kernel for this client: Linux grows a socket's send
        buffer up to megabytes (tcp_wmem), where a slow client would read frames seconds old
        instead of skipping to the newest; a fixed SO_SNDBUF (the kernel doubles it for its
        bookkeeping, socket(7)) also turns its autotuning off."""
        with contextlib.suppress(OSError):
            self.connection.setsockopt(
                socket.SOL_SOCKET, socket.SO_SNDBUF, max(_MIN_SEND_BUFFER, part_bytes)
            )


class _Server(http.server.ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(
        self,
        address: tuple[str, int],
        hub: FrameHub,
        calibration: dict[str, Any],
        index_html: str,
        send_timeout_s: float,
    ) -> None:
        self.hub = hub
        self.calibration_json = json.dumps(calibration, indent=1).encode()
        self.index_html = index_html
        self.send_timeout_s = send_timeout_s
        #: the sockets of the streams being served (shut down on close)
        self.active: set[socket.socket] = set()
        family = socket.AF_INET6 if ":" in address[0] else socket.AF_INET
        self.address_family = family
        super().__init__(address, _Handler)

    def handle_error(self, request: Any, client_address: Any) -> None:
        """A client's error ends its connection; it never reaches the worker's stderr."""


class MjpegServer:
    """The HTTP server of one camera (module docstring), on its own threads.

    Raises OSError (e.g. the port is in use) from the constructor."""

    def __init__(
        self,
        hub: FrameHub,
        calibration: dict[str, Any],
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        send_timeout_s: float = 10.0,
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        k = calibration["left"]
        index = INDEX_HTML % {
            "width": k["width"],
            "height": k["height"],
            "rate": calibration.get("rate_hz", 0.0),
        }
        self.hub = hub
        self._server = _Server((host, port), hub, calibration, index, send_timeout_s)
        self.host = host
        self.port = int(self._server.server_address[1])
        self._thread = threading.Thread(
            target=self._server.serve_forever,
            # the accept loop sleeps until a client connects (close() wakes it with one of its
            # own): no timer wakes the worker 20 times a second
            kwargs={"poll_interval": _ACCEPT_POLL_S},
            name="mjpeg",
            daemon=True,
        )
        self._closed = False

    def start(self) -> None:
        self._thread.start()

    def _wake_accept_loop(self) -> None:
        """Connect to the server and hang up at once: its select returns."""
        host = {"0.0.0.0": "127.0.0.1", "::": "::1", "": "127.0.0.1"}.get(self.host, self.host)
        with contextlib.suppress(OSError), socket.create_connection((host, self.port), 0.5):
            pass

    def url(self, path: str) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/{path}"

    def close(self) -> None:
        """Stop serving: the streams end, the listening socket closes. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self.hub.close()
        if self._thread.is_alive():
            stopper = threading.Thread(target=self._server.shutdown, daemon=True)
            stopper.start()
            while stopper.is_alive():  # until the loop has seen the request after a wake
                self._wake_accept_loop()
                stopper.join(0.02)
        for conn in list(self._server.active):  # a client's thread blocked in a send ends
            with contextlib.suppress(OSError):
                conn.shutdown(socket.SHUT_RDWR)
        self._server.server_close()
