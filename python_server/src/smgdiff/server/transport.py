"""The server's two listening sockets, behind one interface: whole messages in, whole messages out.

ZeroMQ: a ROUTER; each client is a DEALER, one msgpack message per ZeroMQ frame.
Plain TCP: a STREAM socket; libzmq hands over raw reads (a zero-length read when a connection
opens and again when it closes), and a FrameReader per connection cuts them into messages.
Both sockets are read and written without blocking: a client that stops reading its replies
fills its queue and is dropped rather than stalling everyone else.
"""
import ipaddress
import time
from dataclasses import dataclass

import zmq

from .protocol import FrameReader, FramingError, ProtocolError, frame

# ZeroMQ itself drops a connection whose message exceeds this many times the message limit,
# so a hostile peer cannot make libzmq allocate without bound; smaller oversized messages are
# read, refused with `too_large`, and the connection goes on.
ZMQ_HARD_LIMIT_FACTOR = 16
SEND_QUEUE_MESSAGES = 1000      # per peer; a client that lets more pile up is not reading
CLOSE_LINGER_MS = 200           # at shutdown, time to flush the last replies
LATE_NOTICE_S = 10.0            # how long a close notice may trail a close the server made


@dataclass(frozen=True)
class Peer:
    transport: str      # "zmq", "tcp" or "ws"
    identity: bytes     # ZeroMQ routing id (of the DEALER, or of the TCP connection)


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


class Endpoint:
    """One bound socket. Subclasses turn its reads into Events."""
    transport = ""
    connected = False   # True where a peer is a connection: one session at most, closed with it

    def __init__(self, context: zmq.Context, socket_type: int, host: str, port: int, max_message_bytes: int):
        self.max_message_bytes = max_message_bytes
        self.socket = context.socket(socket_type)
        self.socket.setsockopt(zmq.LINGER, CLOSE_LINGER_MS)
        self.socket.setsockopt(zmq.SNDHWM, SEND_QUEUE_MESSAGES)
        if ":" in host:
            self.socket.setsockopt(zmq.IPV6, 1)
        self.configure()
        try:
            self.socket.bind(bind_address(host, port))
        except zmq.ZMQError:
            self.socket.close()   # an open socket would hold the context's term() forever
            raise
        self.port = int(self.socket.getsockopt_string(zmq.LAST_ENDPOINT).rsplit(":", 1)[1])

    def configure(self) -> None:
        """Socket options that must be set before binding."""

    def receive(self, budget: int) -> list[Event]:
        """Events from at most `budget` reads, without waiting."""
        events = []
        for _ in range(budget):
            try:
                parts = self.socket.recv_multipart(zmq.NOBLOCK, copy=False)
            except zmq.Again:
                break
            events.extend(self.events_of(Peer(self.transport, parts[0].bytes), parts[1:]))
        return events

    def events_of(self, peer: Peer, parts: list) -> list[Event]:
        raise NotImplementedError

    def send(self, peer: Peer, payload: bytes) -> str | None:
        """Queues one message for `peer`; returns why it could not, or None."""
        try:
            self.socket.send_multipart([peer.identity, self.wire_bytes(payload)], zmq.NOBLOCK)
        except zmq.Again:
            return "its send queue is full (the client is not reading its replies)"
        except zmq.ZMQError as error:
            if error.errno == zmq.EHOSTUNREACH:
                return "it is gone"
            raise
        return None

    def wire_bytes(self, payload: bytes) -> bytes:
        return payload

    def close_peer(self, peer: Peer) -> None:
        """Ends the connection of `peer`, where the transport has one."""

    def close(self) -> None:
        self.socket.close()


class ZmqEndpoint(Endpoint):
    transport = "zmq"

    def __init__(self, context, host, port, max_message_bytes):
        super().__init__(context, zmq.ROUTER, host, port, max_message_bytes)

    def configure(self):
        # Unroutable replies (a peer that has gone) raise instead of vanishing silently.
        self.socket.setsockopt(zmq.ROUTER_MANDATORY, 1)
        self.socket.setsockopt(zmq.MAXMSGSIZE, ZMQ_HARD_LIMIT_FACTOR * self.max_message_bytes)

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


class TcpEndpoint(Endpoint):
    transport = "tcp"
    connected = True

    def __init__(self, context, host, port, max_message_bytes):
        self.readers: dict[bytes, FrameReader] = {}
        # Connections the server closed, with when: if the client closed its end at the same
        # moment, libzmq may still deliver its close notice, which must not read as a new
        # connection. Notices come within moments, so old entries are forgotten.
        self.closed_by_server: dict[bytes, float] = {}
        super().__init__(context, zmq.STREAM, host, port, max_message_bytes)

    def events_of(self, peer, parts):
        data = parts[0]
        address = _peer_address(data)
        if len(data) == 0:   # libzmq's notice: a connection opened, or closed
            if peer.identity in self.readers:
                del self.readers[peer.identity]
                return [Event("closed", peer, address)]
            if self.closed_by_server.pop(peer.identity, None) is not None:
                return []
            self.readers[peer.identity] = FrameReader(self.max_message_bytes)
            return [Event("opened", peer, address)]
        reader = self.readers.get(peer.identity)
        if reader is None or reader.broken:   # bytes after a framing error, before the close
            return []
        try:
            payloads = reader.feed(data.bytes)
        except FramingError as error:
            return [Event("refused", peer, address, error=error)]
        return [Event("message", peer, address, payload=payload) for payload in payloads]

    def wire_bytes(self, payload):
        return frame(payload)

    def close_peer(self, peer):
        # A zero-length message closes the connection once what was queued before it is sent.
        if self.readers.pop(peer.identity, None) is None:
            return
        now = time.monotonic()
        self.closed_by_server[peer.identity] = now
        for identity, closed in list(self.closed_by_server.items()):   # oldest first
            if now - closed < LATE_NOTICE_S:
                break
            del self.closed_by_server[identity]
        try:
            self.socket.send_multipart([peer.identity, b""], zmq.NOBLOCK)
        except zmq.ZMQError:
            pass   # already gone, or its queue is full: libzmq drops the connection either way
