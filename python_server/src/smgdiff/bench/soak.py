"""`smgdiff bench soak`: a real server under many clients for minutes, as a long play test would
use it: does it stay up, answer every message, and hold its memory and descriptors steady?

Each client is a thread with its own session, on ZeroMQ, TCP and WebSocket in turn, playing 30
one-frame controls a second, turning and switching skill every SKILL_SECONDS. About every
RECONNECT_S it drops its connection without `bye` (a network blip) and resumes the session from a
new one (`Client.reconnect`), checking that the player goes on from the next frame; about every
BAD_EVERY_S it sends one of BAD_MESSAGES and checks the error code that answers it. The report:
control round trips (p50, p99, max), errors by code (those the bad messages asked for, and any
other), resumes, the server process's resident memory and open descriptors at the start (all
clients playing) and at the end (before they leave), and the tracebacks in its log.
"""
import json
import math
import os
import random
import signal
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UserError
from ..motion.clip import FPS
from ..server.client import Client, ClientError
from ..server.process import ServerProcess
from ..server.protocol import Error, encode
from ..skills import SKILLS
from ..timing import load_average, machine, summarise

SKILL_SECONDS = 2.0
RECONNECT_S = 20.0      # mean seconds between a client's dropped connections (default)
BAD_EVERY_S = 7.0       # mean seconds between a client's bad messages (default)
TRANSPORTS = ("zmq", "tcp", "ws")
SETTLE_S = 5.0          # after every client has its session, before the start figures are read
OPEN_TIMEOUT_S = 300.0  # for every client to open its session
# A few messages a real client gets wrong, and the error code each must get.
BAD_MESSAGES = [
    (b"\xc1", "bad_msgpack"),
    (encode({"type": "teleport", "seq": 1}), "unknown_type"),
    (encode({"type": "control", "seq": 2, "time": 0.0, "direction": [0.0, 1.0], "intensity": 0.5,
             "skill": "fly", "frames": 1}), "unknown_skill"),
    (encode({"type": "control", "seq": 3, "time": 0.0, "direction": [0.0, 1.0], "intensity": 0.5,
             "skill": "dribble", "frames": 1000}), "bad_message"),
    (encode({"type": "config", "seq": 4, "feel": {"turn_rate": 1e300}}), "bad_config"),
]


@dataclass
class SoakLog:
    """What one client saw."""
    round_trip_ms: list = field(default_factory=list)
    asked: Counter = field(default_factory=Counter)       # error codes the bad messages got, as asked
    other_errors: Counter = field(default_factory=Counter)  # any other error code, or a wrong one
    resumed: int = 0
    resume_failed: Counter = field(default_factory=Counter)
    jumps: int = 0                                         # a resumed player that did not go on
    failures: list = field(default_factory=list)


def server_resources(pid: int) -> dict:
    """The process's resident memory (MiB) and open descriptors, from /proc."""
    proc = Path(f"/proc/{pid}")
    if not proc.is_dir():
        return {"rss_mib": None, "fds": None}
    rss_kib = next((int(line.split()[1]) for line in (proc / "status").read_text().splitlines()
                    if line.startswith("VmRSS:")), None)
    return {"rss_mib": None if rss_kib is None else round(rss_kib / 1024, 1), "fds": len(os.listdir(proc / "fd"))}


class SoakClient:
    """One client's loop; `log` gathers what it saw."""

    def __init__(self, address: str, index: int, clients: int, log: SoakLog, seed: int, reconnect_s: float,
                 bad_every_s: float):
        self.address, self.index, self.clients, self.log = address, index, clients, log
        self.reconnect_s, self.bad_every_s = reconnect_s, bad_every_s
        self.random = random.Random(seed * 1000 + index)
        self.next_frame = 0

    def run(self, seconds: float, ready: threading.Barrier) -> None:
        client = None
        try:
            client = self.open()
            ready.wait()
            began = due = time.perf_counter()
            reconnect_at, bad_at = self.after(self.reconnect_s), self.after(self.bad_every_s)
            while due - began < seconds:
                elapsed = due - began
                try:
                    if elapsed >= reconnect_at:
                        self.reconnect(client)
                        reconnect_at = elapsed + self.after(self.reconnect_s)
                    elif elapsed >= bad_at:
                        self.send_bad(client)
                        bad_at = elapsed + self.after(self.bad_every_s)
                    else:
                        self.control(client, elapsed)
                except (ClientError, ConnectionError, TimeoutError, OSError) as error:
                    # Counted, and the client starts again with a new session, as a game would.
                    self.log.failures.append(f"{type(error).__name__}: {error}")
                    client.close()
                    client = self.open()
                due = max(due + 1.0 / FPS, time.perf_counter())
                time.sleep(max(0.0, due - time.perf_counter()))
            client.bye()
        except Exception as error:   # reported; the other clients go on
            self.log.failures.append(f"{type(error).__name__}: {error}")
            if isinstance(ready, threading.Barrier) and not ready.broken:
                ready.abort()
        finally:
            if client is not None:
                client.close()

    def after(self, mean_s: float) -> float:
        return self.random.uniform(0.5, 1.5) * mean_s

    def open(self) -> Client:
        client = Client.connect(self.address, timeout_s=60.0)
        client.hello(seed=self.index)
        self.next_frame = 0
        return client

    def control(self, client: Client, elapsed: float) -> None:
        angle = 2 * math.pi * (elapsed / 4.0 + self.index / self.clients)
        skill = SKILLS[(int(elapsed / SKILL_SECONDS) + self.index) % len(SKILLS)]
        sent = time.perf_counter()
        frames = client.control((math.sin(angle), math.cos(angle)), 0.7, skill, time=elapsed)
        self.log.round_trip_ms.append((time.perf_counter() - sent) * 1000.0)
        if frames.start_frame != self.next_frame:
            self.log.jumps += 1
        self.next_frame = frames.start_frame + frames.count

    def reconnect(self, client: Client) -> None:
        welcome = client.reconnect()
        if welcome.resumed:
            self.log.resumed += 1
        else:
            self.log.resume_failed[welcome.resume_failed or "?"] += 1
            self.next_frame = 0

    def send_bad(self, client: Client) -> None:
        payload, code = self.random.choice(BAD_MESSAGES)
        client.transport.send(payload)
        reply = client.receive()
        if isinstance(reply, Error) and reply.code == code:
            self.log.asked[code] += 1
        else:
            self.log.other_errors[reply.code if isinstance(reply, Error) else f"no error but {reply.TYPE}"] += 1


def run_soak_bench(model: Path, clients: int, minutes: float, threads: int, report_every_s: float = 30.0,
                   seed: int = 0, reconnect_s: float = RECONNECT_S, bad_every_s: float = BAD_EVERY_S,
                   out=print) -> dict:
    """Run the soak, print progress and the report; returns the report as a dict."""
    seconds = 60.0 * minutes
    out(f"smgdiff bench soak: {clients} clients for {minutes:g} min on {', '.join(TRANSPORTS)} in turn; each plays "
        f"30 controls/s, switches skill every {SKILL_SECONDS:g} s, drops and resumes its connection about every "
        f"{reconnect_s:g} s and sends a bad message about every {bad_every_s:g} s")
    out(f"machine  {machine()}")
    out(f"server   --model {model}, {threads} torch thread(s)")
    log_dir = tempfile.TemporaryDirectory(prefix="smgdiff-bench-soak-")
    server = ServerProcess(model, Path(log_dir.name) / "serve.log", "--max-sessions", str(2 * clients + 8),
                           "--stats-every", "60", threads=threads)
    pid = server.process.pid
    logs = [SoakLog() for _ in range(clients)]
    try:
        ready = threading.Barrier(clients + 1)
        workers = [threading.Thread(target=SoakClient(server.address(TRANSPORTS[i % len(TRANSPORTS)]), i, clients,
                                                      logs[i], seed, reconnect_s, bad_every_s).run,
                                   args=(seconds, ready), daemon=True)
                   for i in range(clients)]
        for worker in workers:
            worker.start()
        try:
            ready.wait(timeout=OPEN_TIMEOUT_S)
        except threading.BrokenBarrierError:
            failures = [f for log in logs for f in log.failures if not f.startswith("BrokenBarrierError")]
            raise UserError("the clients could not all open a session: "
                            + (failures[0] if failures else f"not within {OPEN_TIMEOUT_S:g} s")) from None
        began = time.monotonic()
        time.sleep(min(SETTLE_S, seconds / 2))
        start = server_resources(pid)
        out(f"start    {clients} sessions playing: server resident memory {start['rss_mib']} MiB, "
            f"{start['fds']} open descriptors")
        next_report, end = began + report_every_s, began + seconds
        while any(worker.is_alive() for worker in workers) and time.monotonic() < end - 1.0:
            time.sleep(max(0.05, min(next_report, end - 1.0) - time.monotonic()))
            if time.monotonic() >= next_report:
                out(progress_line(time.monotonic() - began, seconds, logs, server_resources(pid)))
                next_report += report_every_s
        finish = server_resources(pid)   # the clients' last second: still all playing
        for worker in workers:
            worker.join()
        left = server_resources(pid)
    finally:
        server.stop(signal.SIGTERM)
        tracebacks = server.log().count("Traceback")
        log_dir.cleanup()
    report = soak_report(clients, minutes, logs, start, finish, left, tracebacks)
    print_report(report, out)
    return report


def progress_line(elapsed: float, seconds: float, logs: list, resources: dict) -> str:
    recent = [ms for log in logs for ms in log.round_trip_ms[-int(30 * 30):]]   # about each client's last 30 s
    figures = summarise(recent)
    errors = sum(sum(log.other_errors.values()) + len(log.failures) for log in logs)
    return (f"{elapsed / 60:5.1f} of {seconds / 60:g} min: {sum(len(log.round_trip_ms) for log in logs)} controls, "
            f"round trip p99 {figures['p99']} ms (recent), {errors} unexpected errors, "
            f"{resources['rss_mib']} MiB, {resources['fds']} descriptors")


def soak_report(clients: int, minutes: float, logs: list, start: dict, finish: dict, left: dict,
                tracebacks: int) -> dict:
    gather = lambda name: sum((getattr(log, name) for log in logs), Counter())  # noqa: E731
    round_trips = [ms for log in logs for ms in log.round_trip_ms]
    failures = [failure for log in logs for failure in log.failures]
    return {"clients": clients, "minutes": minutes, "controls": len(round_trips),
            "round_trip_ms": summarise(round_trips),
            "bad_messages_answered_as_asked": dict(sorted(gather("asked").items())),
            "unexpected_errors": dict(sorted(gather("other_errors").items())),
            "client_failures": len(failures), "first_failure": failures[0] if failures else None,
            "resumed": sum(log.resumed for log in logs),
            "resume_failed": dict(sorted(gather("resume_failed").items())),
            "frame_jumps": sum(log.jumps for log in logs),
            "server": {"start": start, "end": finish, "after_clients_left": left, "tracebacks_in_log": tracebacks},
            "load": load_average()}


def print_report(report: dict, out=print) -> None:
    trips, server = report["round_trip_ms"], report["server"]
    codes = lambda counts: ", ".join(f"{code} {n}" for code, n in counts.items()) or "none"  # noqa: E731
    out(f"\n{report['clients']} clients, {report['minutes']:g} min: {report['controls']} controls")
    out(f"round trip ms        p50 {trips['p50']}  p99 {trips['p99']}  max {trips['max']}")
    out(f"bad messages         answered with the right code: {codes(report['bad_messages_answered_as_asked'])}")
    out(f"unexpected errors    {codes(report['unexpected_errors'])}; client failures {report['client_failures']}"
        + (f" (first: {report['first_failure']})" if report["first_failure"] else ""))
    out(f"reconnects           {report['resumed']} resumed, failed: {codes(report['resume_failed'])}; "
        f"frame jumps {report['frame_jumps']}")
    out(f"server memory        {server['start']['rss_mib']} MiB at start, {server['end']['rss_mib']} MiB at end, "
        f"{server['after_clients_left']['rss_mib']} MiB after the clients left")
    out(f"server descriptors   {server['start']['fds']} at start, {server['end']['fds']} at end, "
        f"{server['after_clients_left']['fds']} after the clients left")
    out(f"server log           {server['tracebacks_in_log']} tracebacks")
    out(f"({report['load']} at end)")


def write_report(report: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
