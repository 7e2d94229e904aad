"""A small Python client for the server, over either transport (used by `smgdiff replay` and tests).

    with Client.connect("zmq://127.0.0.1:5555") as client:     # or tcp://127.0.0.1:5556, ws://127.0.0.1:5557
        welcome = client.hello(seed=7)
        frames = client.control((0.0, 1.0), 0.8, "dribble")   # numpy arrays: frames.root, ...
        client.reconnect()        # after a dropped connection: a new one, the same session
        client.bye()

Requests wait for their reply; an `error` reply raises ClientError. `send` and `receive` are
there for pipelining and for sending what a well-behaved client would not.
"""
import socket
import time
from collections import deque
from contextlib import ExitStack

import zmq
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect as websocket_connect

from .. import __version__
from .protocol import (VERSION, Bye, Config, Configured, Control, Error, Frames, FrameReader, Hello, Message, Ping,
                       Pong, Ready, Reset, Welcome, encode_message, frame, parse_server)

CLIENT_NAME = f"smgdiff-python {__version__}"
MAX_REPLY_BYTES = 64 << 20     # server messages have no protocol limit; this only stops a runaway


class ClientError(Exception):
    """The server's `error` reply: code and message as it sent them."""

    def __init__(self, code: str, message: str, seq: int | None = None, fatal: bool = False):
        super().__init__(f"{code}: {message}")
        self.code, self.message, self.seq, self.fatal = code, message, seq, fatal


class ServerClosed(ConnectionError):
    """The server closed the connection."""


class ZmqTransport:
    def __init__(self, host: str, port: int):
        self.socket = zmq.Context.instance().socket(zmq.DEALER)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.connect(f"tcp://{host}:{port}")

    def send(self, payload: bytes) -> None:
        self.socket.send(payload)

    def receive(self, timeout_s: float) -> bytes:
        if not self.socket.poll(timeout_s * 1000):
            raise TimeoutError(f"no reply from the server within {timeout_s:g} s")
        return self.socket.recv()

    def close(self) -> None:
        self.socket.close()


class TcpTransport:
    def __init__(self, host: str, port: int, timeout_s: float):
        self.socket = socket.create_connection((host, port), timeout=timeout_s)
        self.socket.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.reader = FrameReader(MAX_REPLY_BYTES)
        self.received: deque[bytes] = deque()

    def send(self, payload: bytes) -> None:
        self.send_bytes(frame(payload))

    def send_bytes(self, data: bytes) -> None:
        """Raw bytes onto the stream, framed or not."""
        self.socket.sendall(data)

    def receive(self, timeout_s: float) -> bytes:
        self.socket.settimeout(timeout_s)
        while not self.received:
            try:
                data = self.socket.recv(1 << 16)
            except socket.timeout:
                raise TimeoutError(f"no reply from the server within {timeout_s:g} s") from None
            except ConnectionResetError:
                raise ServerClosed("the server closed the connection (reset)") from None
            if not data:
                raise ServerClosed("the server closed the connection")
            self.received.extend(self.reader.feed(data))
        return self.received.popleft()

    def close(self) -> None:
        self.socket.close()


class WebSocketTransport:
    """One binary WebSocket message per protocol message. `origin` is the Origin header to send
    (none by default, as a program that is not a page)."""

    def __init__(self, host: str, port: int, timeout_s: float, origin: str | None = None):
        # Entered as a context: websockets 17 warns when a connection is opened otherwise.
        self.stack = ExitStack()
        self.socket = self.stack.enter_context(websocket_connect(
            f"ws://{host}:{port}/", origin=origin, open_timeout=timeout_s, max_size=MAX_REPLY_BYTES, compression=None))

    def send(self, payload: bytes) -> None:
        self.socket.send(payload)

    def receive(self, timeout_s: float) -> bytes:
        try:
            message = self.socket.recv(timeout=timeout_s)
        except ConnectionClosed:
            raise ServerClosed("the server closed the connection") from None
        if isinstance(message, str):
            raise ConnectionError("the server sent a text WebSocket message; protocol messages are binary")
        return message

    def close(self) -> None:
        self.stack.close()


TRANSPORTS = {"zmq": "ZeroMQ", "tcp": "plain TCP", "ws": "WebSocket"}


def open_transport(address: str, timeout_s: float):
    scheme, _, rest = address.partition("://")
    host, _, port = rest.rstrip("/").rpartition(":")
    if scheme not in TRANSPORTS or not host or not port.isdigit():
        raise ValueError(f"server address {address!r} must be zmq://HOST:PORT (ZeroMQ), tcp://HOST:PORT "
                         "(plain TCP) or ws://HOST:PORT (WebSocket), e.g. zmq://127.0.0.1:5555")
    if scheme == "zmq":
        return ZmqTransport(host, int(port))
    if scheme == "tcp":
        return TcpTransport(host, int(port), timeout_s)
    return WebSocketTransport(host, int(port), timeout_s)


RECONNECT_ATTEMPTS = 5
RECONNECT_WAIT_S = 0.2     # between attempts, while the server has not yet seen the old connection go


class Client:
    def __init__(self, transport, timeout_s: float = 10.0, address: str | None = None):
        self.transport, self.timeout_s, self.address = transport, timeout_s, address
        self.welcome: Welcome | None = None
        self._hello: dict = {}
        self._seq = 0

    @staticmethod
    def connect(address: str, timeout_s: float = 10.0) -> "Client":
        return Client(open_transport(address, timeout_s), timeout_s, address)

    def next_seq(self, seq: int | None = None) -> int:
        """`seq` if given (a replay numbers its own), else the next of this client's count."""
        if seq is not None:
            return seq
        seq, self._seq = self._seq, (self._seq + 1) % 2**32
        return seq

    def send(self, message: Message) -> None:
        self.transport.send(encode_message(message))

    def receive(self, timeout_s: float | None = None) -> Message:
        """The next server message, `error` included (it is returned, not raised)."""
        return parse_server(self.transport.receive(self.timeout_s if timeout_s is None else timeout_s))

    def request(self, message: Message) -> Message:
        self.send(message)
        reply = self.receive()
        if isinstance(reply, Error):
            raise ClientError(reply.code, reply.message, reply.seq, reply.fatal)
        sent, answered = getattr(message, "seq", None), getattr(reply, "seq", None)
        if sent is not None and answered != sent:
            raise ClientError("out_of_order", f"the reply to seq {sent} carries seq {answered}", answered)
        return reply

    def hello(self, seed: int = 0, feel: dict | None = None, token: str | None = None, resume: str | None = None,
              client: str = CLIENT_NAME, version: str = VERSION) -> Welcome:
        self.welcome = self.request(Hello(version=version, client=client, token=token, seed=seed, feel=feel,
                                          resume=resume))
        self._hello = {"seed": seed, "feel": feel, "token": token, "client": client, "version": version}
        return self.welcome

    def reconnect(self, address: str | None = None, attempts: int = RECONNECT_ATTEMPTS,
                  wait_s: float = RECONNECT_WAIT_S) -> Welcome:
        """After a dropped connection (or to move to another transport, `address`): closes this
        connection without bye, opens a new one and resumes the session with `hello.resume`
        (PROTOCOL.md section 5). When the server has not yet seen the old connection close
        (`resume_failed` "in_use"), the new session it opened instead is ended and the resume
        tried again, up to `attempts` times. Returns the welcome: `resumed` says whether the
        player goes on where it was; if not, `resume_failed` says why and this is a new session."""
        if self.welcome is None:
            raise ValueError("reconnect resumes a session: say hello first")
        if attempts < 1 or not (address or self.address):
            raise ValueError("reconnect needs attempts >= 1 and the server's address (Client.connect keeps it)")
        session, self.address = self.welcome.session, address or self.address
        for attempt in range(attempts):
            self.transport.close()
            self.transport = open_transport(self.address, self.timeout_s)
            welcome = self.hello(**self._hello, resume=session)
            if welcome.resumed or welcome.resume_failed != "in_use" or attempt == attempts - 1:
                return welcome
            self.bye()
            time.sleep(wait_s)

    def control_message(self, direction, intensity: float, skill: str, frames: int = 1, time: float = 0.0,
                        seq: int | None = None, new_ball: bool = False) -> Control:
        """`new_ball`: a new ball at the player's feet before these frames (protocol 1.2)."""
        return Control(seq=self.next_seq(seq), time=time, direction=tuple(direction), intensity=intensity,
                       skill=skill, frames=frames, new_ball=True if new_ball else None)

    def control(self, direction, intensity: float, skill: str, frames: int = 1, time: float = 0.0,
                seq: int | None = None, new_ball: bool = False) -> Frames:
        return self.request(self.control_message(direction, intensity, skill, frames, time, seq, new_ball))

    def config(self, changes: dict, seq: int | None = None) -> dict:
        """Changes the session's ControlFeel; returns the whole new feel."""
        reply: Configured = self.request(Config(seq=self.next_seq(seq), feel=changes))
        return reply.feel

    def reset(self, seed: int | None = None, seq: int | None = None) -> int:
        """Back to frame 0; returns the session's seed."""
        reply: Ready = self.request(Reset(seq=self.next_seq(seq), seed=seed))
        return reply.seed

    def ping(self, time: float = 0.0, seq: int | None = None) -> Pong:
        return self.request(Ping(seq=self.next_seq(seq), time=time))

    def bye(self) -> None:
        self.request(Bye())

    def close(self) -> None:
        self.transport.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
