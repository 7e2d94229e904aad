"""The server's listening sockets, behind one interface: whole messages in, whole messages out.

ZeroMQ: a ROUTER; each client is a DEALER, one msgpack message per ZeroMQ frame.
Plain TCP: the system's own sockets, without blocking, behind one selector whose descriptor the
server's ZeroMQ poller watches; a FrameReader per connection cuts reads into messages, and
each connection's unsent bytes wait in its own buffer. (A ZeroMQ STREAM socket served TCP
before: it cannot close a connection whose send queue is full, so a client that stopped
reading was left half-open for good.)
Every socket is read and written without blocking: a client that stops reading its replies
fills its queue, and `send` says so (QUEUE_FULL) instead of stalling everyone else.
`close_peer(peer, farewell)` sends one last message past a full queue (the fatal error that
says why the server ended the session), then closes.
"""
import ipaddress
import itertools
import logging
import selectors
import socket
import time
from dataclasses import dataclass, field

import zmq

from .protocol import FrameReader, FramingError, ProtocolError, frame

log = logging.getLogger("smgdiff.server")

# ZeroMQ itself drops a connection whose message exceeds this many times the message limit,
# so a hostile peer cannot make libzmq allocate without bound; smaller oversized messages are
# read, refused with `too_large`, and the connection goes on.
ZMQ_HARD_LIMIT_FACTOR = 16
SEND_QUEUE_MESSAGES = 1000      # per ZeroMQ peer; a client that lets more pile up is not reading
SEND_BUFFER_BYTES = 1 << 20     # per TCP connection, beyond the system's buffer; likewise
SOCKET_SEND_BUFFER = 256 << 10  # the system's send buffer per TCP connection (fixed: no autotuning to MBs)
CLOSE_LINGER_MS = 200           # at shutdown, time to flush the last replies
CLOSE_GRACE_S = 30.0            # a closing connection's last replies wait this long to be read
DRAIN_S = 2.0                   # after the last byte out, how long the client's own close is awaited
READ_BYTES = 1 << 16            # one read per TCP connection per tick: every connection its turn
LISTEN_BACKLOG = 128
QUEUE_FULL = "its send queue is full (the client is not reading its replies)"


@dataclass(frozen=True)
class Peer:
    transport: str      # "zmq", "tcp" or "ws"
    identity: bytes     # ZeroMQ routing id of the DEALER, or the TCP or WebSocket connection's number


@dataclass
class Event:
    """What a transport saw: "opened", "closed", "message" (payload) or "refused" (error)."""
    kind: str
    peer: Peer
    address: str = ""
    payload: bytes = b""
    error: ProtocolError | None = None


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def bind_address(host: str, port: int) -> str:
    """A ZeroMQ tcp:// endpoint; port 0 asks the system for a free one."""
    host = "127.0.0.1" if host == "localhost" else host
    if ":" in host:
        host = f"[{host}]"
    return f"tcp://{host}:{port or '*'}"


def _peer_address(part: zmq.Frame) -> str:
    try:
        return part.get("Peer-Address")
    except zmq.ZMQError:
        return "?"


class ZmqEndpoint:
    """The ROUTER socket. `socket` is what the server's poller watches."""
    transport = "zmq"
    connected = False   # a peer is an identity, not a connection: nothing to close

    def __init__(self, context: zmq.Context, host: str, port: int, max_message_bytes: int,
                 close_grace_s: float = CLOSE_GRACE_S):
        self.max_message_bytes, self.close_grace_s = max_message_bytes, close_grace_s
        # Last messages waiting for room in a full queue: identity -> (payload, give up at).
        self.farewells: dict[bytes, tuple[bytes, float]] = {}
        self.socket = context.socket(zmq.ROUTER)
        self.socket.setsockopt(zmq.LINGER, CLOSE_LINGER_MS)
        self.socket.setsockopt(zmq.SNDHWM, SEND_QUEUE_MESSAGES)
        # Unroutable replies (a peer that has gone) raise instead of vanishing silently.
        self.socket.setsockopt(zmq.ROUTER_MANDATORY, 1)
        self.socket.setsockopt(zmq.MAXMSGSIZE, ZMQ_HARD_LIMIT_FACTOR * max_message_bytes)
        if ":" in host:
            self.socket.setsockopt(zmq.IPV6, 1)
        try:
            self.socket.bind(bind_address(host, port))
        except zmq.ZMQError:
            self.socket.close()   # an open socket would hold the context's term() forever
            raise
        self.port = int(self.socket.getsockopt_string(zmq.LAST_ENDPOINT).rsplit(":", 1)[1])

    def receive(self, budget: int) -> list[Event]:
        """Events from at most `budget` reads, without waiting."""
        self._send_farewells()
        events = []
        for _ in range(budget):
            try:
                parts = self.socket.recv_multipart(zmq.NOBLOCK, copy=False)
            except zmq.Again:
                break
            events.extend(self.events_of(Peer(self.transport, parts[0].bytes), parts[1:]))
        return events

    def send(self, peer: Peer, payload: bytes) -> str | None:
        """Queues one message for `peer`; returns why it could not (QUEUE_FULL: not now), or None."""
        if peer.identity in self.farewells:   # nothing overtakes a last message
            return QUEUE_FULL
        try:
            self.socket.send_multipart([peer.identity, payload], zmq.NOBLOCK)
        except zmq.Again:
            return QUEUE_FULL
        except zmq.ZMQError as error:
            if error.errno == zmq.EHOSTUNREACH:
                return "it is gone"
            raise
        return None

    def close_peer(self, peer: Peer, farewell: bytes | None = None) -> None:
        """A ZeroMQ peer has no connection to close; `farewell` is sent as soon as its queue has
        room (for up to close_grace_s)."""
        if farewell is not None:
            self.farewells[peer.identity] = (farewell, time.monotonic() + self.close_grace_s)
            self._send_farewells()

    def _send_farewells(self) -> None:
        now = time.monotonic()
        for identity, (payload, give_up) in list(self.farewells.items()):
            try:
                self.socket.send_multipart([identity, payload], zmq.NOBLOCK)
            except zmq.Again:
                if now < give_up:
                    continue
            except zmq.ZMQError as error:
                if error.errno != zmq.EHOSTUNREACH:
                    raise
            del self.farewells[identity]

    def close(self) -> None:
        self.socket.close()

    def events_of(self, peer, parts):
        address = _peer_address(parts[0]) if parts else "?"
        if len(parts) != 1:
            return [Event("refused", peer, address, error=ProtocolError(
                "bad_message", f"send each message as exactly one ZeroMQ frame (no empty delimiter "
                f"frame; a DEALER, not a REQ, socket); got {len(parts)} frames"))]
        size = len(parts[0])
        if size > self.max_message_bytes:
            return [Event("refused", peer, address, error=ProtocolError(
                "too_large", f"a message of {size} bytes is over the limit of {self.max_message_bytes} "
                "bytes; it was dropped"))]
        return [Event("message", peer, address, payload=parts[0].bytes)]


class TcpEndpoint:
    """Plain TCP on the system's sockets. `socket` (the selector) is what the server's poller
    watches: its descriptor is readable whenever one of the sockets needs attention."""
    transport = "tcp"
    connected = True    # one connection, one session at most: closing either ends the other

    def __init__(self, context: zmq.Context, host: str, port: int, max_message_bytes: int,
                 close_grace_s: float = CLOSE_GRACE_S):
        self.max_message_bytes, self.close_grace_s = max_message_bytes, close_grace_s
        host = "127.0.0.1" if host == "localhost" else host
        self.listener = socket.create_server((host, port), family=socket.AF_INET6 if ":" in host else socket.AF_INET,
                                             backlog=LISTEN_BACKLOG)
        self.listener.setblocking(False)
        self.port = self.listener.getsockname()[1]
        self.socket = selectors.DefaultSelector()
        self.socket.register(self.listener, selectors.EVENT_READ)
        self.streams: dict[bytes, _Stream] = {}
        self.lost: list[Event] = []          # connections that failed while the server wrote to them
        self.numbers = itertools.count(1)
        self.accept_paused_until = 0.0

    def receive(self, budget: int) -> list[Event]:
        """Events from the sockets that are ready: up to `budget` new connections, one read each."""
        events, self.lost = self.lost, []
        now = time.monotonic()
        for key, mask in self.socket.select(0):
            if key.fileobj is self.listener:
                events += self._accept(budget)
                continue
            stream = key.data
            if mask & selectors.EVENT_WRITE:
                self._flush(stream)
            if mask & selectors.EVENT_READ and stream.number in self.streams:
                events += self._read(stream)
        if self.accept_paused_until and now >= self.accept_paused_until:
            self.accept_paused_until = 0.0
            self.socket.register(self.listener, selectors.EVENT_READ)
        for stream in list(self.streams.values()):
            if stream.give_up_at is not None and now >= stream.give_up_at:
                if not stream.shut:
                    log.warning("tcp %s [%s] closed before its last replies were read (%d bytes waited %g s)",
                                stream.address, stream.number.hex(), len(stream.unsent), self.close_grace_s)
                self._forget(stream)
        return events

    def _accept(self, budget: int) -> list[Event]:
        events = []
        for _ in range(budget):
            try:
                connection, address = self.listener.accept()
            except BlockingIOError:
                break
            except OSError:
                # Out of descriptors (EMFILE) or the like: stop accepting for a moment, so the
                # listener's readiness does not spin the loop; those waiting stay in the backlog.
                self.socket.unregister(self.listener)
                self.accept_paused_until = time.monotonic() + 1.0
                break
            connection.setblocking(False)
            connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            connection.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SOCKET_SEND_BUFFER)
            number = next(self.numbers).to_bytes(8, "big")
            stream = self.streams[number] = _Stream(number, connection, f"{address[0]}:{address[1]}",
                                                    FrameReader(self.max_message_bytes))
            self.socket.register(connection, selectors.EVENT_READ, stream)
            events.append(Event("opened", self._peer(stream), stream.address))
        return events

    def _peer(self, stream: "_Stream") -> Peer:
        return Peer(self.transport, stream.number)

    def _read(self, stream: "_Stream") -> list[Event]:
        try:
            data = stream.socket.recv(READ_BYTES)
        except BlockingIOError:
            return []
        except OSError:
            data = b""
        if stream.closing:   # what a closing connection still sends is not read, only awaited
            if not data:
                self._forget(stream)
            return []
        if not data:
            self._forget(stream)
            return [Event("closed", self._peer(stream), stream.address)]
        if stream.reader.broken:   # bytes after a framing error, before the server closes it
            return []
        try:
            payloads = stream.reader.feed(data)
        except FramingError as error:
            return [Event("refused", self._peer(stream), stream.address, error=error)]
        return [Event("message", self._peer(stream), stream.address, payload=payload) for payload in payloads]

    def send(self, peer: Peer, payload: bytes) -> str | None:
        """Queues one message; returns why it could not (QUEUE_FULL: not now), or None."""
        stream = self.streams.get(peer.identity)
        if stream is None or stream.closing:
            return "it is gone"
        if len(stream.unsent) >= SEND_BUFFER_BYTES:
            return QUEUE_FULL
        stream.unsent += frame(payload)
        self._flush(stream)
        return None

    def close_peer(self, peer: Peer, farewell: bytes | None = None) -> None:
        """Closes the connection once what was queued (and `farewell`, past a full buffer) is
        written; one whose client does not read it is closed after close_grace_s regardless."""
        stream = self.streams.get(peer.identity)
        if stream is None or stream.closing:
            return
        if farewell is not None:
            stream.unsent += frame(farewell)
        stream.closing = True
        stream.give_up_at = time.monotonic() + self.close_grace_s
        self._flush(stream)

    def _flush(self, stream: "_Stream") -> None:
        while stream.unsent:
            try:
                sent = stream.socket.send(stream.unsent)
            except BlockingIOError:
                break
            except OSError:   # the client has gone: the next receive reports it
                self._forget(stream)
                if not stream.closing:
                    self.lost.append(Event("closed", self._peer(stream), stream.address))
                return
            del stream.unsent[:sent]
        if stream.closing and not stream.unsent and not stream.shut:
            # All written: say so (FIN), and wait a moment for the client's own close, so that
            # bytes it sent meanwhile do not turn the close into a reset that loses the last replies.
            stream.shut = True
            stream.give_up_at = time.monotonic() + DRAIN_S
            try:
                stream.socket.shutdown(socket.SHUT_WR)
            except OSError:
                self._forget(stream)
                return
        wanted = selectors.EVENT_READ | (selectors.EVENT_WRITE if stream.unsent else 0)
        if wanted != stream.events and stream.number in self.streams:
            stream.events = wanted
            self.socket.modify(stream.socket, wanted, stream)

    def _forget(self, stream: "_Stream") -> None:
        if self.streams.pop(stream.number, None) is None:
            return
        self.socket.unregister(stream.socket)
        stream.socket.close()

    def close(self) -> None:
        for stream in list(self.streams.values()):
            self._forget(stream)
        if not self.accept_paused_until:
            self.socket.unregister(self.listener)
        self.listener.close()
        self.socket.close()


@dataclass(eq=False)
class _Stream:
    """One TCP connection of the server's."""
    number: bytes
    socket: socket.socket
    address: str
    reader: FrameReader
    unsent: bytearray = field(default_factory=bytearray)
    events: int = selectors.EVENT_READ
    closing: bool = False             # the server closes it once `unsent` is written
    shut: bool = False                # written and shut down; awaiting the client's close
    give_up_at: float | None = None   # when it is closed whatever is left
