"""`smgdiff serve`: one pyzmq poll loop for the three transports (ZeroMQ, plain TCP, WebSocket),
a session per client, and every control that is due in a tick played through the model as one
batch.

A tick: wait for input (not at all while requests wait), read what arrived, then answer each
connection's requests in the order they came, up to its next control; the controls so reached,
one per session, are one round: one `Engine.step_many` call, in which each plays until it would
need a second generation (a longer control goes on in the next rounds, its reply sent when it
is all played). One round per tick, so a session that sent many controls, or long ones, gets
one generation's worth per tick, as every other session does, and the loop reads again between
rounds: a flood waits its turn instead of holding everyone's.
A connection keeps at most MAX_WAITING requests waiting; one more is answered at once with
`rate_limited` and not played (protocol/PROTOCOL.md section 7). At most `max_pending` TCP and
WebSocket connections may be open without a session: one more closes the one that has waited
longest. An address that sent wrong tokens is refused for a while (TokenFailures). Lines the log
writes per message (errors) and per connection or session (connected, opened, ended, dropped)
go through a LineBudget each, so no flood fills the disk, and a flood of bad messages does not
hide the sessions' lines.
Nothing a client sends can stop the loop: each request is answered (or refused) on its own.
"""
import hmac
import logging
import secrets
import signal
import threading
import time
from collections import Counter, deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zmq

from .. import __version__
from ..control.controller import Control as Input
from ..control.controller import Controller, Engine, FrameChunk
from ..control.feel import ControlFeel
from ..errors import UserError
from .protocol import (ERROR_CODES, IDLE_TIMEOUT_S, MAX_FRAMES_PER_CONTROL, MAX_MESSAGE_BYTES, MAX_PENDING,
                       MAX_SESSIONS, TOKEN_BURST, TOKEN_RETRY_S, VERSION, Bye, Config, Configured, Control, Error,
                       Frames, FramingError, Hello, Limits, Message, ModelIds, Ping, Pong, ProtocolError, Ready, Reset, Timings, Trajectory,
                       build_welcome, encode_message, major, parse_client)
from .transport import QUEUE_FULL, Event, Peer, TcpEndpoint, ZmqEndpoint, is_loopback
from .websocket import WebSocketEndpoint
from .workers import WorkerPool, step_each

log = logging.getLogger("smgdiff.server")

SERVER_NAME = f"smgdiff-rt {__version__}"
READ_BUDGET = 4096       # reads per socket per tick, so a flood cannot hold back the replies
MAX_WAITING = 64         # requests a connection may have waiting for their replies
MAX_WAIT_S = 0.25        # the loop wakes at least this often (stop signals, idle timeouts)


@dataclass
class ServerSettings:
    host: str = "127.0.0.1"
    port: int = 5555                 # ZeroMQ; 0 picks a free port
    tcp_port: int = 5556             # plain TCP; 0 picks a free port
    ws_port: int = 5557              # WebSocket and the web page; 0 picks a free port
    origins: tuple = ()              # page origins allowed besides the server's own
    page: Path | None = None         # folder served over HTTP on the WebSocket port
    token: str | None = None
    max_sessions: int = MAX_SESSIONS
    max_pending: int = MAX_PENDING
    idle_timeout_s: float = IDLE_TIMEOUT_S
    token_retry_s: float = TOKEN_RETRY_S
    max_message_bytes: int = MAX_MESSAGE_BYTES
    stats_every_s: float = 10.0
    spread_regenerations: bool = False   # give new sessions regeneration phases (Server.free_phase)

    def validate(self):
        if not is_loopback(self.host) and not self.token:
            raise UserError(f"--host {self.host} listens beyond this machine: give --token SECRET (or set "
                            "SMGDIFF_TOKEN) so only clients that send it in hello get a session")
        for name in ("max_sessions", "max_pending", "max_message_bytes"):
            if getattr(self, name) < 1:
                raise UserError(f"--{name.replace('_', '-')} must be at least 1, got {getattr(self, name)}")
        if not self.idle_timeout_s > 0:
            raise UserError(f"--idle-timeout must be positive, got {self.idle_timeout_s}")
        if not self.token_retry_s > 0:
            raise UserError(f"--token-retry must be positive, got {self.token_retry_s}")
        for origin in self.origins:
            if not origin.startswith(("http://", "https://")) or origin.endswith("/"):
                raise UserError(f"--origin {origin!r} must be a page's origin as a browser sends it: scheme, "
                                "host and port, with no path (e.g. http://localhost:8000)")


@dataclass
class Session:
    id: str
    client: str
    controller: Controller
    opened: float
    connection: "Connection | None" = None
    controls: int = 0
    detached: float | None = None    # when its connection closed; resumable until the idle timeout
    unplayable_logged: bool = False


@dataclass
class Connection:
    """A ZeroMQ identity or a TCP connection, with its requests not yet answered."""
    peer: Peer
    address: str
    last_seen: float
    session: Session | None = None
    queue: deque = field(default_factory=deque)     # (arrival time, Message or ProtocolError)
    turn: "Turn | None" = None                      # the control being played, round by round
    open: bool = True

    @property
    def host(self) -> str:
        """The client's address without its port (a ZeroMQ peer's address has none)."""
        return self.address if self.peer.transport == "zmq" else self.address.rsplit(":", 1)[0]

    @property
    def name(self) -> str:
        session = f" session {self.session.id[:8]}" if self.session else ""
        return f"{self.peer.transport} {self.address} [{self.peer.identity.hex()}]{session}"


@dataclass
class Turn:
    """A control being played: over several rounds when its frames need more than
    GENERATIONS_PER_ROUND generations; its reply goes when all are played."""
    arrival: float
    control: Control
    left: int                                        # frames still to play
    chunks: list = field(default_factory=list)       # FrameChunks played so far
    in_flight: bool = False                          # with a worker (--workers N), its answer not yet back


def percentiles(values: list[float]) -> str:
    if not values:
        return "-"
    p50, p99 = np.percentile(values, [50, 99])
    return f"p50 {p50:.1f} ms p99 {p99:.1f} ms"


@dataclass
class Stats:
    started: float = field(default_factory=time.monotonic)
    sessions: int = 0
    controls: int = 0
    frames: int = 0
    errors: Counter = field(default_factory=Counter)
    # Since the last periodic log line:
    batches: list = field(default_factory=list)      # sessions per step_many call
    reply_ms: list = field(default_factory=list)     # control arrival -> its frames sent
    step_ms: list = field(default_factory=list)      # one step_many call
    # One pass of the loop that did something, from the end of its wait for input to its last
    # reply sent (the wait itself left out): what a reply can be held up by.
    tick_ms: list = field(default_factory=list)
    last_log: float = field(default_factory=time.monotonic)

    def log_period(self, now: float, sessions: int, connections: int, always: bool = False) -> None:
        if self.batches or always:
            log.info("last %.0f s: %d controls in %d batches (mean %.1f sessions), reply %s, batch step %s, "
                     "tick %s; %d sessions, %d connections", now - self.last_log, sum(self.batches),
                     len(self.batches), np.mean(self.batches) if self.batches else 0.0, percentiles(self.reply_ms),
                     percentiles(self.step_ms), percentiles(self.tick_ms), sessions, connections)
        self.batches, self.reply_ms, self.step_ms, self.tick_ms, self.last_log = [], [], [], [], now

    def error_counts(self) -> str:
        return ", ".join(f"{code} {count}" for code, count in sorted(self.errors.items())) or "none"

    def summary(self) -> str:
        errors = self.error_counts()
        return (f"served {time.monotonic() - self.started:.0f} s: {self.sessions} sessions, {self.controls} "
                f"controls, {self.frames} frames; errors: {errors}")


class LineBudget:
    """At most `per_second` log lines a second on average (bursts of `burst`): a flood of bad
    messages or of connections is answered in full but cannot fill the disk with its log; what
    was left out is counted in the periodic statistics line."""

    def __init__(self, per_second: float = 20.0, burst: float = 100.0):
        self.per_second, self.burst = per_second, burst
        self.tokens, self.last, self.suppressed = burst, time.monotonic(), 0

    def take(self) -> bool:
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self.last) * self.per_second)
        self.last = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        self.suppressed += 1
        return False


class TokenFailures:
    """Wrong tokens per client address, as a token bucket: an address may send TOKEN_BURST wrong
    ones at once, then one per `retry_s` seconds; a hello from it meanwhile is answered with
    `rate_limited` without its token being looked at. Addresses whose bucket has filled again
    are forgotten, and at most `max_addresses` are kept (the oldest go first)."""

    def __init__(self, retry_s: float, burst: int = TOKEN_BURST, max_addresses: int = 4096):
        self.retry_s, self.burst, self.max_addresses = retry_s, burst, max_addresses
        self.left: dict[str, tuple[float, float]] = {}     # address -> (attempts left, as of when)

    def _now_left(self, address: str, now: float) -> float:
        left, then = self.left.get(address, (self.burst, now))
        return min(self.burst, left + (now - then) / self.retry_s)

    def wait_s(self, address: str) -> float:
        """Seconds until `address` may try a token again (0: now)."""
        left = self._now_left(address, time.monotonic())
        return 0.0 if left >= 1.0 else (1.0 - left) * self.retry_s

    def failed(self, address: str) -> None:
        now = time.monotonic()
        left = self._now_left(address, now) - 1.0
        self.left.pop(address, None)          # re-inserted last: the dict stays oldest first
        self.left[address] = (max(left, 0.0), now)
        if len(self.left) > self.max_addresses:
            for known in [a for a in self.left if self._now_left(a, now) >= self.burst]:
                del self.left[known]
            while len(self.left) > self.max_addresses:
                del self.left[next(iter(self.left))]


def frames_message(control: Control, chunk: FrameChunk, arrival: float) -> Frames:
    return Frames(
        seq=control.seq, time=control.time, start_frame=chunk.start_frame, count=len(chunk.root),
        skill=chunk.skill, root=chunk.root, rotations=chunk.rotations, joints=chunk.joints, ball=chunk.ball,
        ball_control=chunk.ball_control, contacts=chunk.contacts, seams=tuple(chunk.seams),
        trajectory=Trajectory(**chunk.trajectory) if chunk.trajectory is not None else None,
        timings=Timings(tick_ms=(time.monotonic() - arrival) * 1000.0, model_ms=chunk.model_ms, batch=chunk.batch),
        new_balls=tuple(chunk.new_balls) or None)


def feel_change(change, seq: int | None = None):
    """Runs a ControlFeel change; its refusal becomes `bad_config` answering `seq`."""
    try:
        return change()
    except UserError as error:
        raise ProtocolError("bad_config", str(error), seq) from None


class Server:
    def __init__(self, engine: Engine | WorkerPool, settings: ServerSettings):
        """`engine`: the models in this process, or a pool of worker processes that hold them."""
        settings.validate()
        self.engine, self.settings = engine, settings
        self.pool = engine if isinstance(engine, WorkerPool) else None
        self.context = zmq.Context()
        self.endpoints = {}
        web = {"origins": settings.origins, "page": settings.page}
        try:
            for endpoint, port, options in ((ZmqEndpoint, settings.port, {}), (TcpEndpoint, settings.tcp_port, {}),
                                            (WebSocketEndpoint, settings.ws_port, web)):
                self.endpoints[endpoint.transport] = endpoint(self.context, settings.host, port,
                                                              settings.max_message_bytes,
                                                              close_grace_s=settings.idle_timeout_s, **options)
        except (zmq.ZMQError, OSError) as error:
            self.close()
            raise UserError(f"cannot listen on {settings.host} port {port}: {error}; is another server "
                            "running there? Pick another --port / --tcp-port / --ws-port") from None
        self.poller = zmq.Poller()
        for endpoint in self.endpoints.values():
            self.poller.register(endpoint.socket, zmq.POLLIN)
        if self.pool:
            self.pool.watch(self.poller)
        self.limits = Limits(max_message_bytes=settings.max_message_bytes, max_sessions=settings.max_sessions,
                             idle_timeout_s=settings.idle_timeout_s, max_frames_per_control=MAX_FRAMES_PER_CONTROL,
                             max_waiting=MAX_WAITING)
        self.connections: dict[Peer, Connection] = {}
        self.sessions: dict[str, Session] = {}
        self.stats = Stats()
        self.stopping = False
        self.stats_asked = False     # SIGUSR1: log the statistics line now
        # Every session id ends with this run's own mark, so a resume after a restart is told
        # apart from one of a session that ended.
        self.instance = secrets.token_hex(4)
        self.error_lines, self.connection_lines = LineBudget(), LineBudget()
        self.token_failures = TokenFailures(settings.token_retry_s)
        self.handlers = {Hello: self.on_hello, Control: self.on_control, Config: self.on_config,
                         Reset: self.on_reset, Ping: self.on_ping, Bye: self.on_bye}

    @property
    def ports(self) -> dict[str, int]:
        return {transport: endpoint.port for transport, endpoint in self.endpoints.items()}

    # -- the loop -------------------------------------------------------------------------------

    def run(self, on_ready=None) -> None:
        """Serves until SIGINT or SIGTERM, then closes the sockets. `on_ready(server)` is called once
        the stop signals are handled, so whoever it tells of the server can stop it cleanly at once."""
        previous = {}
        if threading.current_thread() is threading.main_thread():
            for number in (signal.SIGINT, signal.SIGTERM):
                previous[number] = signal.signal(number, self._on_signal)
            if hasattr(signal, "SIGUSR1"):   # not on Windows
                previous[signal.SIGUSR1] = signal.signal(signal.SIGUSR1, self._on_stats_signal)
        if on_ready is not None:
            on_ready(self)
        log.info("serving on zeromq port %d and tcp port %d and websocket port %d (host %s, protocol %s, "
                 "model %s, %s)", self.ports["zmq"], self.ports["tcp"], self.ports["ws"], self.settings.host, VERSION,
                 ", ".join(self.engine.model_ids.values()), "token required" if self.settings.token else "no token")
        try:
            while not self.stopping:
                self.tick()
        finally:
            for number, handler in previous.items():
                signal.signal(number, handler)
            self.say_goodbye()
            self.close()
            log.info("stopped; %s", self.stats.summary())

    def _on_signal(self, number, _frame):
        log.info("%s received: stopping", signal.Signals(number).name)
        self.stopping = True

    def _on_stats_signal(self, _number, _frame):
        self.stats_asked = True

    def say_goodbye(self) -> None:
        """Every open session is told the server is stopping (a fatal error), then ends."""
        for connection in list(self.connections.values()):
            if connection.session is not None:
                self.refuse(connection, ProtocolError("shutting_down", "the server is shutting down; this "
                                                      "session cannot be resumed: start a new one when it is back"))
        for session in list(self.sessions.values()):   # those whose connection had gone
            self.end(session, repr(session.client), "the server stopped")

    def close(self) -> None:
        for endpoint in self.endpoints.values():
            endpoint.close()
        self.context.term()
        if self.pool:
            self.pool.close()

    def tick(self) -> None:
        waiting = any((connection.queue or connection.turn) and not (connection.turn and connection.turn.in_flight)
                      for connection in self.connections.values())
        self.poller.poll(0 if waiting else MAX_WAIT_S * 1000)
        now = woke = time.monotonic()
        events = self.from_workers() if self.pool else 0
        for endpoint in self.endpoints.values():
            for event in endpoint.receive(READ_BUDGET):
                self.on_event(event, now)
                events += 1
        played = self.answer_all()
        now = time.monotonic()
        if events or played:
            self.stats.tick_ms.append((now - woke) * 1000.0)
        self.expire_idle(now)
        if now - self.stats.last_log >= self.settings.stats_every_s or self.stats_asked:
            self.stats.log_period(now, len(self.sessions), len(self.connections), always=self.stats_asked)
            self.stats_asked = False
            left_out = self.error_lines.suppressed + self.connection_lines.suppressed
            if left_out:
                log.warning("%d more lines left out of the log in the last %.0f s (%d of errors, %d of connections "
                            "and sessions; errors so far: %s)", left_out, self.settings.stats_every_s,
                            self.error_lines.suppressed, self.connection_lines.suppressed, self.stats.error_counts())
                self.error_lines.suppressed = self.connection_lines.suppressed = 0

    # -- input ----------------------------------------------------------------------------------

    def on_event(self, event: Event, now: float) -> None:
        connection = self.connections.get(event.peer)
        if event.kind == "closed":
            if connection:
                self.drop(connection, "the client closed the connection")
            return
        if connection is None:
            connection = self.connections[event.peer] = Connection(event.peer, event.address, now)
        if event.kind == "opened":   # a ZeroMQ peer shows itself in its hello's log line instead
            self.note("%s connected", connection.name)
            self.cap_pending()
        connection.last_seen = now
        if event.kind not in ("message", "refused"):
            return
        request = self.parse(event.payload) if event.kind == "message" else event.error
        if len(connection.queue) >= MAX_WAITING and not isinstance(request, FramingError):
            self.refuse(connection, ProtocolError(
                "rate_limited", f"{MAX_WAITING} requests of this connection are waiting for their replies; this "
                f"{getattr(request, 'TYPE', 'message')} was not acted on: wait for replies before sending more",
                getattr(request, "seq", None)))
            return
        connection.queue.append((now, request))

    @staticmethod
    def parse(payload: bytes) -> Message | ProtocolError:
        try:
            return parse_client(payload)
        except ProtocolError as error:
            return error

    # -- answering, in arrival order --------------------------------------------------------------

    def answer_all(self) -> bool:
        """One round: each connection's requests up to its next control, then those controls;
        True when a control was played. A connection whose control is with a worker waits."""
        batch = []
        for connection in list(self.connections.values()):
            turn = self.answer_until_control(connection)
            if turn and not turn.in_flight:
                batch.append((connection, turn))
        if batch:
            self.play(batch)
        return bool(batch)

    def answer_until_control(self, connection: Connection) -> Turn | None:
        """Answers queued requests up to the next control of a session; returns its turn (the
        one still being played first)."""
        if connection.turn is not None:
            connection.last_seen = time.monotonic()
            return connection.turn
        while connection.open and connection.queue:
            arrival, request = connection.queue.popleft()
            # The idle clock runs while nothing waits: a session whose controls are still being
            # played in turn is not idle.
            connection.last_seen = time.monotonic()
            if isinstance(request, Control) and connection.session is not None:
                if request.new_ball:   # once, before the control's first frame
                    connection.session.controller.new_ball()
                connection.turn = Turn(arrival, request, request.frames)
                return connection.turn
            self.answer(connection, request)
        if connection.open and connection.session is None and not self.connected(connection):
            # A ZeroMQ peer without a session holds nothing; it comes back with its next message.
            del self.connections[connection.peer]
        return None

    def answer(self, connection: Connection, request) -> None:
        def reply():
            if isinstance(request, ProtocolError):
                raise request
            self.handlers[type(request)](connection, request)
        self.guarded(connection, request, reply)

    def guarded(self, connection: Connection, request: Message | ProtocolError, action) -> None:
        """Runs `action` answering `request`; whatever goes wrong is answered with an error."""
        try:
            action()
        except ProtocolError as error:
            self.refuse(connection, error)
        except Exception:
            log.exception("%s: failed answering %s", connection.name, request.TYPE)
            self.refuse(connection, ProtocolError(
                "internal", f"the server failed on this {request.TYPE} (a bug; it is logged); the session goes on",
                getattr(request, "seq", None)))

    def note(self, message: str, *args) -> None:
        """A log line about one connection or session, within their line budget."""
        if self.connection_lines.take():
            log.info(message, *args)

    def warn(self, message: str, *args) -> None:
        """A log line about an error answering one message, within the errors' line budget."""
        if self.error_lines.take():
            log.warning(message, *args)

    def cap_pending(self) -> None:
        """At most max_pending TCP and WebSocket connections without a session: beyond that, the
        one that has waited longest is closed (a client sends hello as soon as it connects, so
        the oldest is the likeliest to be one that never will)."""
        pending = [c for c in self.connections.values() if c.session is None and c.open and self.connected(c)]
        for connection in pending[:max(0, len(pending) - self.settings.max_pending)]:
            self.refuse(connection, ProtocolError(
                "server_full", f"{self.settings.max_pending} connections were open without a session; this one "
                "had waited longest for its hello and was closed: send hello as soon as the connection opens"))

    def refuse(self, connection: Connection, error: ProtocolError) -> None:
        fatal = ERROR_CODES[error.code] or isinstance(error, FramingError)
        self.warn("%s: %s%s: %s", connection.name, error.code, " (fatal)" if fatal else "", error.message)
        if error.code == "unauthorized" and self.settings.token:
            self.token_failures.failed(connection.host)
        self.stats.errors[error.code] += 1
        self.send(connection, Error.of(error, fatal))
        if fatal:
            self.finish(connection, f"fatal {error.code}")

    def send(self, connection: Connection, message: Message) -> None:
        if not connection.open:
            return
        failure = self.endpoints[connection.peer.transport].send(connection.peer, encode_message(message))
        if failure == QUEUE_FULL:
            self.abandon(connection)
        elif failure:
            self.drop(connection, f"a reply could not be sent: {failure}")

    def abandon(self, connection: Connection) -> None:
        """A client that lets its replies pile up unread is ended: its last message, past the
        full queue, is the fatal error that says so, and its connection closes after it."""
        if connection.session is None and not self.connected(connection):
            self.forget(connection)   # a ZeroMQ peer with no session: its replies are dropped until it reads
            return
        error = ProtocolError("not_reading", "the server ended this session: its replies went unread until its "
                              "send queue was full; read each reply as it comes (a client that stops reading "
                              "holds replies the server cannot send)")
        self.warn("%s: not_reading (fatal): %s", connection.name, error.message)
        self.stats.errors[error.code] += 1
        self.end_session(connection, "its replies went unread until its send queue was full")
        self.forget(connection)
        self.endpoints[connection.peer.transport].close_peer(connection.peer, encode_message(Error.of(error)))

    def session_of(self, connection: Connection, request) -> Session:
        if connection.session is None:
            raise ProtocolError("no_session", f"{request.TYPE} needs a session: send hello first", request.seq)
        return connection.session

    def on_hello(self, connection: Connection, hello: Hello) -> None:
        if major(hello.version) != major(VERSION):
            raise ProtocolError("version_mismatch", f"the client speaks protocol {hello.version}, this server "
                                f"{VERSION}; use a client for protocol {major(VERSION)}.x")
        token = self.settings.token
        wait = self.token_failures.wait_s(connection.host) if token else 0.0
        if wait:
            raise ProtocolError("rate_limited", f"too many wrong tokens from {connection.host}; this hello was "
                                f"not acted on: try again in {wait:.1f} s")
        if token and not hmac.compare_digest((hello.token or "").encode(), token.encode()):
            raise ProtocolError("unauthorized", "hello.token is missing or wrong; ask whoever runs the server "
                                "for its token")
        if connection.session is not None:
            raise ProtocolError("already_open", "this connection has a session already; send bye first")
        session, resume_failed = self.take_over(hello.resume, connection) if hello.resume else (None, None)
        resumed = session is not None
        if session is None:
            if len(self.sessions) >= self.settings.max_sessions:
                raise ProtocolError("server_full", f"all {self.settings.max_sessions} sessions are in use; "
                                    "try again later")
            feel = feel_change(lambda: ControlFeel().updated(hello.feel)) if hello.feel else None
            session_id = secrets.token_hex(16) + self.instance
            phase = self.free_phase(feel or ControlFeel()) if self.settings.spread_regenerations else 0
            controller = (self.pool.new_controller(session_id, hello.seed, feel, phase) if self.pool
                          else self.engine.new_controller(hello.seed, feel, phase))
            session = Session(session_id, hello.client, controller, time.monotonic())
            self.sessions[session.id] = session
            self.stats.sessions += 1
        session.connection, connection.session, session.detached = connection, session, None
        controller = session.controller
        self.send(connection, build_welcome(
            server=SERVER_NAME, model=ModelIds(**self.engine.model_ids), session=session.id, resumed=resumed,
            seed=controller.seed, feel=controller.feel.to_dict(), limits=self.limits, resume_failed=resume_failed))
        self.note("%s: %s for %r (seed %d, frame %d%s)%s", connection.name, "resumed" if resumed else "opened",
                 hello.client, controller.seed, controller.frame,
                 f", worker {controller.worker.index}" if self.pool else "",
                 f"; resume refused: {resume_failed}" if resume_failed else "")

    def free_phase(self, feel: ControlFeel) -> int:
        """The regeneration phase (Controller's `phase`) least used among the open sessions, lowest
        first: sessions that start together regenerate in different ticks instead of all in one,
        and a session alone on the server gets 0, playing as it always did. Off by default
        (--spread-regenerations): a session's frames then depend on the sessions open beside it."""
        used = Counter(session.controller.phase % feel.apply_frames for session in self.sessions.values())
        return min(range(feel.apply_frames), key=lambda phase: (used[phase], phase))

    def take_over(self, session_id: str, connection: Connection) -> tuple[Session | None, str | None]:
        """The session `session_id` for a reconnected client, or None and why not (RESUME_FAILURES):
        it ended (or never was), a live TCP or WebSocket connection holds it, or it is from an
        earlier run of the server. A ZeroMQ peer cannot be seen to go, so its session moves over."""
        session = self.sessions.get(session_id)
        if session is None:
            restarted = len(session_id) == 32 + len(self.instance) and not session_id.endswith(self.instance)
            return None, "server_restarted" if restarted else "ended"
        holder = session.connection
        if holder is not None and holder.open:
            if self.connected(holder):
                return None, "in_use"
            holder.session = None
        return session, None

    def on_control(self, connection: Connection, control: Control) -> None:
        self.session_of(connection, control)   # controls of sessions go to play(); this refuses

    def on_config(self, connection: Connection, config: Config) -> None:
        controller = self.session_of(connection, config).controller
        feel = feel_change(lambda: controller.configure(config.feel), config.seq)
        self.send(connection, Configured(seq=config.seq, feel=feel.to_dict()))

    def on_reset(self, connection: Connection, reset: Reset) -> None:
        controller = self.session_of(connection, reset).controller
        controller.reset(reset.seed)
        self.send(connection, Ready(seq=reset.seq, seed=controller.seed))

    def on_ping(self, connection: Connection, ping: Ping) -> None:
        self.send(connection, Pong(seq=ping.seq, time=ping.time, server_time=time.monotonic()))

    def on_bye(self, connection: Connection, bye: Bye) -> None:
        self.send(connection, Bye())
        self.finish(connection, "bye")

    # -- playing controls -----------------------------------------------------------------------

    def play(self, batch: list) -> None:
        """One round: each session's turn in `batch` through the engine at once, up to one
        generation each (with workers: sent to each session's worker, answered as they come back)."""
        requests = [(connection.session.controller,
                     Input(tuple(turn.control.direction), turn.control.intensity, turn.control.skill), turn.left)
                    for connection, turn in batch]
        if self.pool:
            for _, turn in batch:
                turn.in_flight = True
            self.pool.submit([request + (handle,) for request, handle in zip(requests, batch)])
            return
        began = time.perf_counter()
        chunks = step_each(self.engine, requests)
        self.played(list(zip(batch, chunks)), (time.perf_counter() - began) * 1000.0)

    def played(self, answers: list, step_ms: float) -> None:
        """[((connection, turn), chunk or exception)] of one step: a turn whose frames are all
        played is answered, the others play on next round."""
        self.stats.step_ms.append(step_ms)
        self.stats.batches.append(len(answers))
        for (connection, turn), chunk in answers:
            turn.in_flight = False
            if connection.turn is not turn:
                continue   # its connection went meanwhile
            if not isinstance(chunk, Exception):
                turn.chunks.append(chunk)
                turn.left -= chunk.count
                if turn.left > 0:
                    continue   # its next round plays on
                chunk = FrameChunk.joined(turn.chunks)
            connection.turn = None
            self.guarded(connection, turn.control, lambda: self.send_frames(connection, turn.arrival, turn.control, chunk))

    def from_workers(self) -> int:
        """The workers' answers that have arrived, and the sessions of any worker that died; returns
        how many answers and deaths there were."""
        events = 0
        for worker, session_ids, handles in self.pool.failed():
            events += 1
            for connection, _ in handles:
                connection.turn = None
            for session_id in session_ids:
                session = self.sessions.get(session_id)
                if session is None:
                    continue
                if session.connection is not None and session.connection.open:
                    self.refuse(session.connection, ProtocolError(
                        "worker_failed", f"the worker process that played this session (worker {worker.index}) "
                        "died, and the session's player with it; the server started the worker again: start "
                        "a new session"))
                if session.id in self.sessions:   # no connection to tell, or a ZeroMQ peer kept by refuse
                    self.end(session, repr(session.client), f"worker {worker.index} died")
        for answers, step_ms in self.pool.collect():
            events += 1
            self.played(answers, step_ms)
        return events

    def send_frames(self, connection: Connection, arrival: float, control: Control, chunk) -> None:
        if isinstance(chunk, Exception):
            raise chunk
        session = connection.session
        if session and session.controller.unplayable_generations and not session.unplayable_logged:
            session.unplayable_logged = True   # once per session: a broken model must not flood the log
            log.warning("%s: a generation was not finite (NaN or infinity from the model); it was not played: "
                        "the player holds its last good frame and the next generation tries again (the count "
                        "is in the session's end line)", connection.name)
        message = frames_message(control, chunk, arrival)
        self.send(connection, message)
        self.stats.reply_ms.append(message.timings.tick_ms)
        self.stats.controls += 1
        self.stats.frames += message.count
        if connection.session:
            connection.session.controls += 1

    # -- ending sessions and connections ----------------------------------------------------------

    def end_session(self, connection: Connection, reason: str) -> None:
        session = connection.session
        if session is not None:
            connection.session = None
            self.end(session, connection.name, reason)

    def end(self, session: Session, name: str, reason: str) -> None:
        del self.sessions[session.id]
        session.connection = None
        if self.pool:
            session.controller.close()
        unplayable = session.controller.unplayable_generations
        self.note("%s: session %s ended (%s) after %d controls, %.0f s%s", name, session.id[:8], reason,
                 session.controls, time.monotonic() - session.opened,
                 f"; {unplayable} of its generations were not finite and were not played" if unplayable else "")

    def disconnect(self, connection: Connection) -> None:
        """Forgets the connection and drops what it sent but was not answered (on TCP also its
        partial bytes, with the connection)."""
        if connection.open:
            self.forget(connection)
            self.endpoints[connection.peer.transport].close_peer(connection.peer)

    def forget(self, connection: Connection) -> None:
        connection.open = False
        connection.queue.clear()
        connection.turn = None
        self.connections.pop(connection.peer, None)

    def connected(self, connection: Connection) -> bool:
        """A TCP or WebSocket connection, as against a ZeroMQ identity (which holds no connection)."""
        return self.endpoints[connection.peer.transport].connected

    def finish(self, connection: Connection, reason: str) -> None:
        """The session ends; a TCP or WebSocket connection closes with it (a ZeroMQ peer may say
        hello again)."""
        self.end_session(connection, reason)
        if self.connected(connection):
            self.disconnect(connection)
            self.note("%s closed (%s)", connection.name, reason)

    def drop(self, connection: Connection, reason: str) -> None:
        """The peer is gone: its session waits, resumable, for the idle timeout (a network blip
        must not send the player back to the origin)."""
        session = connection.session
        self.disconnect(connection)
        self.note("%s dropped (%s)%s", connection.name, reason, f"; session {session.id[:8]} resumable for "
                 f"{self.settings.idle_timeout_s:g} s" if session else "")
        if session is not None:
            session.connection = connection.session = None
            session.detached = time.monotonic()

    def expire_idle(self, now: float) -> None:
        limit = self.settings.idle_timeout_s
        for session in [s for s in self.sessions.values() if s.detached is not None and now - s.detached > limit]:
            self.end(session, f"{session.client!r}", f"not resumed within {limit:g} s of its connection closing")
        for connection in list(self.connections.values()):
            if now - connection.last_seen > limit and (connection.session or self.connected(connection)):
                self.refuse(connection, ProtocolError("idle_timeout", f"no message for {limit:g} s; send ping "
                                                      "when there is no input to send"))
