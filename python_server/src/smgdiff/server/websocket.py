"""The WebSocket transport: protocol 1.x messages as binary WebSocket messages, and the web page.

The `websockets` library does the HTTP handshake and the framing on an asyncio loop in a thread
of its own. That thread and the server's poll loop talk over a ZeroMQ inproc PAIR: the thread
forwards what each connection opens, sends and closes, and the poll loop wakes on it as it does
on its other sockets; replies go the other way with `call_soon_threadsafe` into a queue per
connection. The server loop, its sessions and its batching stay as they are.

Before a WebSocket handshake the `Origin` header is checked: a page anywhere on the web can
open a WebSocket to localhost, so only the server's own page and the origins given with
`--origin` may connect (a client that sends no Origin, which no browser does, is no page).
A refused origin gets HTTP 403 and a log line. Plain HTTP GETs are answered with the files of
the page folder, so the page and the socket share one origin.
"""
import asyncio
import concurrent.futures
import http
import itertools
import logging
import mimetypes
import threading
from pathlib import Path

import zmq
import zmq.asyncio
from websockets.asyncio.server import serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Response

from .protocol import ProtocolError
from .transport import (CLOSE_GRACE_S, CLOSE_LINGER_MS, QUEUE_FULL, SEND_QUEUE_MESSAGES, ZMQ_HARD_LIMIT_FACTOR, Event,
                        Peer, is_loopback)

log = logging.getLogger("smgdiff.server")
logging.getLogger("websockets").setLevel(logging.WARNING)   # its per-connection lines repeat ours

START_S = 10.0                  # the thread must be listening within this
CONTENT_TYPES = {".js": "text/javascript", ".html": "text/html", ".css": "text/css", ".json": "application/json",
                 ".png": "image/png", ".jsonl": "application/x-ndjson"}


WILDCARDS = {"0.0.0.0", "::"}


def own_origins(host: str, port: int) -> set[str]:
    """The origins of the page this endpoint serves: what a browser that loaded it sends."""
    hosts = {"127.0.0.1", "localhost", "[::1]"} if is_loopback(host) else {f"[{host}]" if ":" in host else host}
    return {f"http://{name}:{port}" for name in hosts}


def origin_allowed(origin: str | None, allowed: set[str], bound_to: str, host_header: str | None) -> bool:
    """No Origin (not a browser), one of `allowed`, or, on a wildcard address, the page's own
    origin as the Host header names it: the server's address as the browser reached it, which
    cannot be known in advance (the token, required off loopback, guards that case). On loopback
    the Host header is not trusted: a rebound DNS name would pass it."""
    if origin is None or origin in allowed:
        return True
    return bound_to in WILDCARDS and host_header is not None and origin == f"http://{host_header}"


def read_page(folder: Path | None) -> dict[str, tuple[bytes, str]]:
    """URL path -> (body, content type) for every file under `folder`, read once at start: the
    page is small, and a fixed table cannot be led outside the folder."""
    if folder is None:
        return {}
    files = {}
    for path in sorted(folder.rglob("*")):
        if path.is_file() and not path.name.startswith(".") and "__pycache__" not in path.parts:
            kind = CONTENT_TYPES.get(path.suffix) or mimetypes.guess_type(path.name)[0] or "text/plain"
            files["/" + path.relative_to(folder).as_posix()] = (path.read_bytes(), kind)
    if "/index.html" in files:
        files["/"] = files["/index.html"]
    return files


class Outbox:
    """One WebSocket connection on the thread's side: its replies, sent in order by one task."""

    def __init__(self, websocket):
        self.websocket = websocket
        self.queue: asyncio.Queue = asyncio.Queue()


class WebSocketEndpoint:
    """The server loop's side. `socket` is what its poller watches; `receive`, `send`,
    `close_peer` and `close` are the same interface as the ZeroMQ and TCP endpoints."""
    transport = "ws"
    connected = True    # one connection, one session: closing either ends the other

    def __init__(self, context: zmq.Context, host: str, port: int, max_message_bytes: int,
                 close_grace_s: float = CLOSE_GRACE_S, origins: tuple[str, ...] = (), page: Path | None = None):
        self.max_message_bytes, self.close_grace_s = max_message_bytes, close_grace_s
        self.host = "127.0.0.1" if host == "localhost" else host
        self.extra_origins = set(origins)
        self.page = read_page(page)
        address = f"inproc://smgdiff-websocket-{id(self):x}"
        self.socket = context.socket(zmq.PAIR)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.bind(address)
        self.peers: dict[bytes, str] = {}       # open connections the server knows -> address
        # Replies handed to the thread and not yet written, per connection: the poll loop's view
        # of each send queue, so a client that stops reading is dropped as on the other transports.
        self.unsent: dict[bytes, int] = {}
        self.lock = threading.Lock()
        self.loop = asyncio.new_event_loop()
        self.outboxes: dict[bytes, Outbox] = {}   # the thread's own table
        self.ids = itertools.count(1)
        started: concurrent.futures.Future = concurrent.futures.Future()
        self.thread = threading.Thread(target=self._run, args=(context, address, port, started),
                                       name="websocket", daemon=True)
        self.thread.start()
        try:
            self.port = started.result(START_S)
        except BaseException:
            self.thread.join(START_S)
            self.socket.close()
            raise
        self.origins = own_origins(self.host, self.port) | self.extra_origins

    # -- the server loop's side ------------------------------------------------------------------

    def receive(self, budget: int) -> list[Event]:
        events = []
        for _ in range(budget):
            try:
                identity, kind, data = self.socket.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                break
            event = self.event_of(identity, kind, data)
            if event is not None:
                events.append(event)
        return events

    def event_of(self, identity: bytes, kind: bytes, data: bytes) -> Event | None:
        peer = Peer(self.transport, identity)
        if kind == b"opened":
            self.peers[identity] = data.decode()
            return Event("opened", peer, self.peers[identity])
        address = self.peers.get(identity)
        if address is None:   # closed by the server already: what it sent after is dropped
            return None
        if kind == b"closed":
            del self.peers[identity]
            return Event("closed", peer, address)
        if kind == b"text":
            return Event("refused", peer, address, error=ProtocolError(
                "bad_message", "send each message as one binary WebSocket message holding msgpack, not as text"))
        if len(data) > self.max_message_bytes:
            return Event("refused", peer, address, error=ProtocolError(
                "too_large", f"a message of {len(data)} bytes is over the limit of {self.max_message_bytes} "
                "bytes; it was dropped"))
        return Event("message", peer, address, payload=data)

    def send(self, peer: Peer, payload: bytes) -> str | None:
        if peer.identity not in self.peers:
            return "it is gone"
        with self.lock:
            if self.unsent.get(peer.identity, 0) >= SEND_QUEUE_MESSAGES:
                return QUEUE_FULL
            self.unsent[peer.identity] = self.unsent.get(peer.identity, 0) + 1
        self.loop.call_soon_threadsafe(self._deliver, peer.identity, payload)
        return None

    def close_peer(self, peer: Peer, farewell: bytes | None = None) -> None:
        """Closes the connection once the replies queued before (and `farewell`, past a full
        queue) are sent; one whose client does not read them is cut after close_grace_s."""
        if self.peers.pop(peer.identity, None) is not None:
            for payload in (farewell, None) if farewell is not None else (None,):
                self.loop.call_soon_threadsafe(self._deliver, peer.identity, payload)
            self.loop.call_soon_threadsafe(self.loop.call_later, self.close_grace_s, self._abort, peer.identity)

    def close(self) -> None:
        if self.thread.is_alive():
            self.loop.call_soon_threadsafe(self.stop.set)
            self.thread.join()
        self.socket.close()

    # -- the thread's side -----------------------------------------------------------------------

    def _run(self, context: zmq.Context, address: str, port: int, started) -> None:
        asyncio.set_event_loop(self.loop)
        try:
            self.loop.run_until_complete(self._serve(context, address, port, started))
        except BaseException as error:
            if not started.done():
                started.set_exception(error)
            else:
                log.exception("the WebSocket transport failed")
        finally:
            self.loop.close()

    async def _serve(self, context, address, port, started) -> None:
        self.stop = asyncio.Event()
        self.events = zmq.asyncio.Context(context).socket(zmq.PAIR)
        self.events.setsockopt(zmq.LINGER, 0)
        self.events.connect(address)
        try:
            # Messages up to 16 times the limit are read and refused with too_large (the
            # connection goes on: WebSocket keeps message boundaries); larger ones make the
            # library close the connection (1009) before it holds them, as ZeroMQ does.
            async with serve(self._connection, self.host, port, process_request=self._http,
                             max_size=ZMQ_HARD_LIMIT_FACTOR * self.max_message_bytes, compression=None) as server:
                started.set_result(server.sockets[0].getsockname()[1])
                await self.stop.wait()
                await self._flush(CLOSE_LINGER_MS / 1000)
        finally:
            self.events.close()

    async def _flush(self, timeout_s: float) -> None:
        """At shutdown: time for the last replies to go out."""
        pending = [outbox.queue.join() for outbox in self.outboxes.values()]
        if pending:
            await asyncio.wait([asyncio.ensure_future(waiting) for waiting in pending], timeout=timeout_s)

    def _http(self, connection, request):
        """Before the handshake: serve the page to a plain GET, refuse a foreign Origin."""
        if request.headers.get("Upgrade", "").lower() != "websocket":
            body, kind = self.page.get(request.path.split("?", 1)[0], (None, None))
            if body is None:
                return connection.respond(http.HTTPStatus.NOT_FOUND, f"no such file: {request.path}\n")
            headers = Headers([("Content-Type", kind), ("Content-Length", str(len(body))),
                               ("Cache-Control", "no-cache")])
            return Response(200, "OK", headers, body)
        origin = request.headers.get("Origin")
        if not origin_allowed(origin, self.origins, self.host, request.headers.get("Host")):
            host, port = connection.remote_address[:2]
            log.warning("ws %s:%s: refused a WebSocket from Origin %s (allowed: %s; more with --origin)",
                        host, port, origin, ", ".join(sorted(self.origins)))
            return connection.respond(http.HTTPStatus.FORBIDDEN, f"Origin {origin} may not connect to this "
                                      "server; start it with --origin to allow it\n")
        return None

    async def _connection(self, websocket) -> None:
        identity = next(self.ids).to_bytes(8, "big")
        host, port = websocket.remote_address[:2]
        outbox = self.outboxes[identity] = Outbox(websocket)
        writer = asyncio.ensure_future(self._write(identity, outbox))
        await self.events.send_multipart([identity, b"opened", f"{host}:{port}".encode()])
        try:
            async for message in websocket:
                kind = b"text" if isinstance(message, str) else b"message"
                await self.events.send_multipart([identity, kind, message.encode() if kind == b"text" else message])
        except ConnectionClosed:
            pass
        finally:
            if not writer.done():
                writer.cancel()
            del self.outboxes[identity]
            with self.lock:
                self.unsent.pop(identity, None)
            await self.events.send_multipart([identity, b"closed", b""])

    def _abort(self, identity: bytes) -> None:
        outbox = self.outboxes.get(identity)
        if outbox is not None:
            log.warning("ws [%s] closed before its last replies were read (waited %g s)", identity.hex(),
                        self.close_grace_s)
            outbox.websocket.transport.abort()

    def _deliver(self, identity: bytes, payload: bytes | None) -> None:
        outbox = self.outboxes.get(identity)
        if outbox is not None:
            outbox.queue.put_nowait(payload)
        elif payload is not None:
            with self.lock:
                self.unsent.pop(identity, None)

    async def _write(self, identity: bytes, outbox: Outbox) -> None:
        """Sends the connection's replies in order; None closes it after those before."""
        while True:
            payload = await outbox.queue.get()
            try:
                if payload is None:
                    await outbox.websocket.close()
                    return
                await outbox.websocket.send(payload)
                with self.lock:
                    if identity in self.unsent:
                        self.unsent[identity] -= 1
            except ConnectionClosed:
                return
            finally:
                outbox.queue.task_done()
