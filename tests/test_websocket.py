"""The WebSocket transport on a real server process: the protocol's vectors over every transport,
what only WebSocket has (binary and text messages, message sizes, the Origin check, the page on
the same port), and its options."""
import json
import signal
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from server_process import WAIT_S, ServerProcess
from smgdiff.cli import main
from smgdiff.errors import UserError
from smgdiff.server.client import Client, ServerClosed, WebSocketTransport
from smgdiff.server.protocol import Error, encode, parse_server
from smgdiff.server.server import ServerSettings
from smgdiff.server.transport import ZMQ_HARD_LIMIT_FACTOR
from smgdiff.server.websocket import origin_allowed, own_origins

VECTORS = Path(__file__).parents[1] / "protocol" / "vectors"
LIMIT = 4096
EXTRA_ORIGIN = "http://localhost:8000"


@pytest.fixture(scope="module")
def server(tiny_model_dir, tmp_path_factory):
    process = ServerProcess(tiny_model_dir, tmp_path_factory.mktemp("ws") / "serve.log",
                            "--max-message-bytes", str(LIMIT), "--origin", EXTRA_ORIGIN)
    yield process
    log = process.stop(signal.SIGTERM)
    assert "Traceback" not in log


def vector(name: str) -> bytes:
    return bytes.fromhex(json.loads((VECTORS / f"{name}.json").read_text())["msgpack_hex"])


# Each client vector in an order a session can play, with the reply it must get.
SESSION_VECTORS = [("hello", "welcome", None), ("control", "frames", 41), ("config", "configured", 42),
                   ("reset", "ready", 43), ("ping", "pong", 44), ("bye", "bye", None)]


@pytest.mark.parametrize("transport", ["zmq", "tcp", "ws"])
@pytest.mark.parametrize("hello", ["hello", "hello-minimal"])
def test_the_client_vectors_bytes_play_a_session_over_every_transport(server, transport, hello):
    with server.connect(transport) as client:
        for name, reply_type, seq in [(hello, "welcome", None), *SESSION_VECTORS[1:]]:
            client.transport.send(vector(name))
            reply = client.receive()
            assert reply.TYPE == reply_type, (name, reply)
            assert getattr(reply, "seq", None) == seq
            if name == "hello":   # the vector's feel changes are the session's
                assert reply.feel["apply_frames"] == 12 and reply.feel["speeds"]["dribble"] == [1.0, 5.0]
            if name == "config":
                assert reply.feel["hfte_bias"] == 0.6 and reply.feel["speeds"]["move"] == [1.5, 7.5]


def test_a_message_over_the_limit_is_refused_and_the_session_goes_on(server):
    with server.session("ws") as client:
        client.transport.send(encode({"type": "ping", "seq": 1, "time": 0.0, "pad": "x" * LIMIT}))
        reply = client.receive()
        assert isinstance(reply, Error) and (reply.code, reply.fatal) == ("too_large", False)
        assert client.control((0.0, 1.0), 0.5, "dribble").start_frame == 0


def test_a_message_over_the_hard_limit_closes_the_connection(server):
    with server.session("ws") as client:
        client.transport.send(b"\x00" * (ZMQ_HARD_LIMIT_FACTOR * LIMIT + 1))
        with pytest.raises(ServerClosed):
            client.receive(timeout_s=WAIT_S)
        assert client.transport.socket.close_code == 1009   # "message too big", the library's own close
    with server.session("ws") as other:
        assert other.control((0.0, 1.0), 0.5, "dribble").count == 1


def test_a_text_message_is_refused_and_the_session_goes_on(server):
    with server.session("ws") as client:
        client.transport.socket.send('{"type": "ping", "seq": 3, "time": 0}')
        reply = client.receive()
        assert isinstance(reply, Error) and (reply.code, reply.fatal) == ("bad_message", False)
        assert "binary" in reply.message
        assert client.ping().seq is not None


def test_closing_the_websocket_leaves_its_session_to_be_resumed(server):
    client = server.session("ws")
    session = client.welcome.session
    client.close()
    with client:
        welcome = client.reconnect(server.address("zmq"))
        assert welcome.resumed and welcome.session == session
        client.bye()


def origin_client(server, origin):
    return Client(WebSocketTransport("127.0.0.1", server.ports["ws"], WAIT_S, origin=origin), WAIT_S)


@pytest.mark.parametrize("host", ["127.0.0.1", "localhost", "[::1]"])
def test_the_servers_own_page_and_the_given_origins_may_connect(server, host):
    for origin in (f"http://{host}:{server.ports['ws']}", EXTRA_ORIGIN):
        with origin_client(server, origin) as client:
            assert client.hello().session


@pytest.mark.parametrize("origin", ["http://evil.example", "http://127.0.0.1:1", "null",
                                    "https://localhost:8000"])
def test_a_foreign_origin_is_refused_with_403_and_a_log_line(server, origin):
    with pytest.raises(InvalidStatus) as refused:
        origin_client(server, origin)
    assert refused.value.response.status_code == 403
    assert f"refused a WebSocket from Origin {origin} " in server.log()


def get(server, path: str):
    return urllib.request.urlopen(f"http://127.0.0.1:{server.ports['ws']}{path}", timeout=WAIT_S)


def test_the_page_is_served_on_the_websocket_port(server):
    from smgdiff.web import PAGE

    with get(server, "/") as page:
        assert page.headers["Content-Type"] == "text/html"
        assert page.read() == (PAGE / "index.html").read_bytes()
    for path in ("/no-such-file.js", "/../server.py", "/%2e%2e/websocket.py"):
        with pytest.raises(urllib.error.HTTPError) as missing:
            get(server, path)
        assert missing.value.code == 404


def test_a_plain_websocket_client_without_origin_connects(server):
    with connect(f"ws://127.0.0.1:{server.ports['ws']}/") as websocket:
        websocket.send(encode({"type": "ping", "seq": 5, "time": 1.0}))
        assert parse_server(websocket.recv(timeout=WAIT_S)).seq == 5


def test_an_origin_option_must_be_an_origin():
    for origin in ("localhost:8000", "http://localhost:8000/", "*"):
        with pytest.raises(UserError, match="--origin"):
            ServerSettings(origins=(origin,)).validate()


def test_serve_says_when_the_websocket_port_is_taken(server, tiny_model_dir, capsys):
    assert main(["serve", "--model", str(tiny_model_dir), "--port", "0", "--tcp-port", "0",
                 "--ws-port", str(server.ports["ws"])]) == 2
    error = capsys.readouterr().err
    assert "--ws-port" in error and "address already in use" in error.lower()


def test_on_a_wildcard_address_the_page_is_its_host_and_on_loopback_only_the_list():
    loopback = own_origins("127.0.0.1", 5557)
    assert origin_allowed(None, loopback, "127.0.0.1", "127.0.0.1:5557")
    assert origin_allowed("http://localhost:5557", loopback, "127.0.0.1", "localhost:5557")
    # A rebound DNS name reaches 127.0.0.1 with a matching Host header: still refused.
    assert not origin_allowed("http://evil.example:5557", loopback, "127.0.0.1", "evil.example:5557")
    wide = own_origins("0.0.0.0", 5557)
    assert origin_allowed("http://192.0.2.7:5557", wide, "0.0.0.0", "192.0.2.7:5557")
    assert not origin_allowed("http://evil.example", wide, "0.0.0.0", "192.0.2.7:5557")
