"""The server's limits on what a client can make it hold or write (issue 24, item 5), against a
real `smgdiff serve` on real sockets: connections that never say hello are capped, wrong tokens
from one address are throttled, the log of a flood is bounded, and every feel value outside its
documented range is refused; the Python client's reconnect, and `smgdiff bench soak`."""
import json
import math
import re
import signal
import time

import pytest

from server_process import WAIT_S, ServerProcess, closed_by_server
from smgdiff.cli import main
from smgdiff.control.feel import feel_schema
from smgdiff.server.client import ClientError
from smgdiff.server.protocol import Config, Configured, Error, Welcome, encode
from smgdiff.server.server import TOKEN_BURST, TOKEN_RETRY_S, TokenFailures

TOKEN = "the-right-token"
MAX_PENDING = 4


def stopped(process) -> str:
    log = process.stop(signal.SIGTERM)
    assert "Traceback" not in log
    return log


@pytest.fixture(scope="module")
def guarded_server(tiny_model_dir, tmp_path_factory):
    """A server that needs a token, with room for MAX_PENDING connections without a session and
    a statistics line every second."""
    process = ServerProcess(tiny_model_dir, tmp_path_factory.mktemp("guarded") / "serve.log", "--token", TOKEN,
                            "--max-pending", str(MAX_PENDING), "--stats-every", "1")
    yield process
    stopped(process)


def wait_until(condition, what: str, timeout_s: float = WAIT_S):
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.05)


# -- connections that never say hello ---------------------------------------------------------------

def test_connections_without_hello_are_capped_and_the_longest_waiting_goes(guarded_server):
    server = guarded_server
    with server.session("tcp", token=TOKEN) as playing:
        silent = [server.connect(transport) for transport in ("tcp", "ws", "tcp", "ws")]
        for client in silent:   # a ping needs no session: after it the server has seen the connection
            assert client.ping().seq is not None
        newest = server.connect("tcp")
        reply = silent[0].receive()
        assert isinstance(reply, Error) and (reply.code, reply.fatal) == ("server_full", True), reply
        assert f"{MAX_PENDING} connections were open without a session" in reply.message
        assert closed_by_server(silent[0])
        for client in silent[1:]:
            with pytest.raises(TimeoutError):
                client.receive(timeout_s=0.3)
        # the newest can still say hello; a connection with a session is never counted
        assert isinstance(newest.hello(token=TOKEN), Welcome)
        assert playing.ping().seq is not None
        for client in (*silent[1:], newest):
            client.close()


# -- wrong tokens --------------------------------------------------------------------------------------

def test_wrong_tokens_from_one_address_are_throttled_on_every_transport(guarded_server):
    server = guarded_server
    for attempt in range(TOKEN_BURST):
        with server.connect("tcp" if attempt % 2 else "ws") as client:
            with pytest.raises(ClientError) as refused:
                client.hello(token=f"guess-{attempt}")
            assert (refused.value.code, refused.value.fatal) == ("unauthorized", True)
    # The next hello from this address, even with the right token, waits: on another transport too.
    with server.connect("zmq") as client:
        with pytest.raises(ClientError) as throttled:
            client.hello(token=TOKEN)
        assert (throttled.value.code, throttled.value.fatal) == ("rate_limited", False)
        wait = float(re.search(r"try again in ([\d.]+) s", throttled.value.message)[1])
        assert "too many wrong tokens from 127.0.0.1" in throttled.value.message and 0 < wait <= TOKEN_RETRY_S
        time.sleep(wait + 0.2)
        assert isinstance(client.hello(token=TOKEN), Welcome), "after the wait the right token opens a session"
        client.bye()


@pytest.mark.parametrize("seconds", ["0", "-1"])
def test_serve_refuses_a_token_retry_that_is_not_positive(tiny_model_dir, seconds, capsys):
    assert main(["serve", "--model", str(tiny_model_dir), "--token", TOKEN, "--token-retry", seconds]) == 2
    assert f"--token-retry must be positive, got {float(seconds)}" in capsys.readouterr().err


def test_token_failures_hold_back_only_the_address_that_failed():
    failures = TokenFailures(retry_s=60.0, burst=2)
    assert failures.wait_s("10.0.0.1") == 0.0
    failures.failed("10.0.0.1")
    assert failures.wait_s("10.0.0.1") == 0.0
    failures.failed("10.0.0.1")
    assert 59.0 < failures.wait_s("10.0.0.1") <= 60.0
    assert failures.wait_s("10.0.0.2") == 0.0, "another address is not held back"


def test_the_addresses_kept_are_bounded():
    failures = TokenFailures(retry_s=60.0, burst=1, max_addresses=100)
    for index in range(1000):
        failures.failed(f"10.0.{index // 256}.{index % 256}")
    assert len(failures.left) == 100
    assert failures.wait_s("10.0.3.231") > 0 and failures.wait_s("10.0.0.0") == 0.0, "the newest are kept"


# -- the log of a flood ----------------------------------------------------------------------------------

def test_a_flood_of_connections_and_bad_messages_cannot_flood_the_log(guarded_server):
    server, count = guarded_server, 300
    before, began = server.log(), time.monotonic()
    for _ in range(count):
        client = server.connect("tcp")
        client.transport.send(encode({"type": "no-such-type"}))
        assert isinstance(client.receive(), Error)
        client.close()
    wait_until(lambda: "more lines left out of the log" in server.log()[len(before):],
               "the server never said how many lines it left out")
    elapsed, written = time.monotonic() - began, server.log()[len(before):]
    # each connection makes 3 lines (connected, the error, dropped) without a budget; the errors'
    # budget and the connections' are each a burst of 100 lines, then 20 a second
    lines = written.count(" connected\n") + written.count("unknown_type") + written.count(" dropped (")
    assert lines <= 200 + 40 * elapsed + 5 and lines < 3 * count, f"{lines} lines for {count} connections in {elapsed:.1f} s"
    assert int(re.search(r"(\d+) more lines left out of the log", written)[1]) > 0
    with server.session("tcp", token=TOKEN) as client:
        assert client.ping().seq is not None, "the server serves on"


# -- every feel field in its range -----------------------------------------------------------------------

OUT_OF_RANGE = [{"turn_rate": 1e300}, {"intensity_deadzone": -1e300}, {"regenerate_angle": -1},
                {"apply_frames": 4.5}, {"apply_frames": 1000}, {"speeds": {"dribble": [1.0, 1e300]}},
                {"speeds": {"move": [-1.0, 2.0]}}, {"skill_switch": "later"}, {"acceleration": "fast"},
                {"hfte_bias": True}]


def test_every_feel_field_has_a_range_in_the_schema():
    for entry in feel_schema():
        assert ("min" in entry and entry["min"] <= entry["max"]) or "options" in entry, entry
        default = entry["default"]
        values = [v for pair in default.values() for v in pair] if entry["type"] == "speeds" else [default]
        assert all(isinstance(v, str) or entry["min"] <= v <= entry["max"] for v in values), entry


@pytest.mark.parametrize("change", OUT_OF_RANGE, ids=lambda change: repr(change)[:40])
def test_a_feel_value_outside_its_range_is_bad_config_and_changes_nothing(guarded_server, change):
    server = guarded_server
    with server.session("tcp", token=TOKEN) as client:
        before = client.welcome.feel
        client.send(Config(seq=9, feel=change))
        reply = client.receive()
        assert isinstance(reply, Error) and (reply.code, reply.seq, reply.fatal) == ("bad_config", 9, False), reply
        assert next(iter(change)) in reply.message
        assert client.config({}) == before, "the feel is unchanged"
        with server.connect("tcp") as other:
            with pytest.raises(ClientError) as refused:
                other.hello(token=TOKEN, feel=change)
            assert refused.value.code == "bad_config"


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_a_non_finite_feel_value_is_bad_message_as_every_non_finite_number(guarded_server, value):
    with guarded_server.session("tcp", token=TOKEN) as client:
        client.transport.send(encode({"type": "config", "seq": 4, "feel": {"turn_rate": value}}))
        reply = client.receive()
        assert isinstance(reply, Error) and (reply.code, reply.seq, reply.fatal) == ("bad_message", 4, False), reply
        assert "finite" in reply.message
        assert isinstance(client.request(Config(seq=5, feel={"turn_rate": 5.0})), Configured)
        assert client.config({})["turn_rate"] == 5.0


# -- what PROTOCOL.md says about seams and seeds ----------------------------------------------------------

def test_trajectory_frame_is_the_session_frame_of_the_newest_seam(guarded_server):
    with guarded_server.session("tcp", token=TOKEN) as client:
        newest_seam, seen_seams = None, 0
        for index, frames in enumerate([1, 7, 20, 3, 45, 2, 30, 11] * 2):
            skill = ("dribble", "move")[index % 2]   # a new skill regenerates at once: seams inside replies
            reply = client.control((0.0, 1.0), 0.7, skill, frames=frames)
            if reply.seams:
                newest_seam = reply.start_frame + reply.seams[-1]
                seen_seams += 1
            assert reply.trajectory.frame == newest_seam, (index, reply.start_frame, reply.seams)
            assert reply.trajectory.frame <= reply.start_frame + reply.count - 1
        assert seen_seams > 4


def test_a_reset_without_a_seed_keeps_the_seed_it_has(guarded_server):
    with guarded_server.session("tcp", token=TOKEN, seed=11) as client:
        assert client.reset() == 11
        assert client.reset(seed=3) == 3
        first = client.control((1.0, 0.0), 0.9, "dribble", frames=20).root
        assert client.reset() == 3, "the last reset's seed, not hello's"
        again = client.control((1.0, 0.0), 0.9, "dribble", frames=20).root
        assert (first == again).all()


# -- the Python client's reconnect, and the soak benchmark that uses it --------------------------------------

@pytest.mark.parametrize("transport", ("zmq", "tcp", "ws"))
def test_reconnect_resumes_the_session_from_a_new_connection(guarded_server, transport):
    with guarded_server.session(transport, token=TOKEN, seed=5) as client:
        session = client.welcome.session
        first = client.control((0.0, 1.0), 0.7, "dribble", frames=6)
        welcome = client.reconnect()   # at once: the server may not have seen the old connection go yet
        assert welcome.resumed and welcome.session == session and welcome.seed == 5
        assert client.control((0.0, 1.0), 0.7, "dribble", frames=3).start_frame == first.start_frame + 6
        other = "tcp" if transport != "tcp" else "ws"
        assert client.reconnect(guarded_server.address(other)).resumed, "and onto another transport"
        assert client.control((0.0, 1.0), 0.7, "dribble").start_frame == first.start_frame + 9
        client.bye()


def test_bench_soak_runs_and_reports_every_figure(tiny_model_dir, tmp_path, capsys):
    report_path = tmp_path / "soak.json"
    assert main(["bench", "soak", "--model", str(tiny_model_dir), "--clients", "2", "--minutes", "0.1",
                 "--reconnect-every", "1", "--bad-every", "0.5", "--report-every", "2", "--threads", "1",
                 "--json", str(report_path)]) == 0
    printed = capsys.readouterr().out
    for line in ("round trip ms ", "bad messages ", "unexpected errors ", "reconnects ", "server memory ",
                 "server descriptors ", "server log ", " min: "):
        assert line in printed, line
    report = json.loads(report_path.read_text())
    assert report["clients"] == 2 and report["controls"] > 0 and report["round_trip_ms"]["p99"] > 0
    assert report["resumed"] > 0 and report["resume_failed"] == {} and report["frame_jumps"] == 0
    assert sum(report["bad_messages_answered_as_asked"].values()) > 0
    assert report["unexpected_errors"] == {} and report["client_failures"] == 0
    for moment in ("start", "end", "after_clients_left"):
        assert report["server"][moment]["rss_mib"] > 0 and report["server"][moment]["fds"] > 0
    assert report["server"]["tracebacks_in_log"] == 0


def test_bench_soak_refuses_bad_options(tiny_model_dir, capsys):
    assert main(["bench", "soak", "--model", str(tiny_model_dir), "--clients", "0"]) == 2
    assert "--clients must be at least 1" in capsys.readouterr().err
