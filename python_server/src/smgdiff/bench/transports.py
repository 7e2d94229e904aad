"""`smgdiff bench transports`: what each transport adds to a round trip, without the model.

One client per transport, one after another, sends `ping` and waits for its `pong`, over and
over: the round trip is the client's socket, the transport, the server's poll loop and back, and
nothing else (a ping never reaches the model). The WebSocket row therefore shows what its bridge
(the library's thread and the ZeroMQ inproc pair into the loop) costs beside ZeroMQ and TCP.
"""
import signal
import tempfile
import time
from pathlib import Path

from ..server.client import TRANSPORTS, Client
from ..server.process import ServerProcess
from ..timing import load_average, machine, summarise

ROW = "{:<10}  {:>6}  {:>8}  {:>8}  {:>8}"


def run_transport_bench(model: Path, pings: int, warmup: int = 50, out=print) -> dict:
    """Print one row per transport; returns {transport: round trip figures in ms}."""
    out(f"smgdiff bench transports: {pings} pings per transport, one client at a time, back to back")
    out(f"machine  {machine()}")
    log_dir = tempfile.TemporaryDirectory(prefix="smgdiff-bench-transports-")
    server = ServerProcess(model, Path(log_dir.name) / "serve.log", "--stats-every", "3600")
    results = {}
    try:
        out("\n" + ROW.format("transport", "pings", "p50 ms", "p99 ms", "max ms"))
        for transport in TRANSPORTS:
            with Client.connect(server.address(transport), timeout_s=30.0) as client:
                times = []
                for i in range(warmup + pings):
                    sent = time.perf_counter()
                    client.ping(time=float(i))
                    if i >= warmup:
                        times.append((time.perf_counter() - sent) * 1000.0)
            figures = results[transport] = summarise(times)
            out(ROW.format(transport, pings, f"{figures['p50']:.3f}", f"{figures['p99']:.3f}", f"{figures['max']:.3f}"))
    finally:
        server.stop(signal.SIGTERM)
        log_dir.cleanup()
    out(f"\n({load_average()} at end)")
    return results
