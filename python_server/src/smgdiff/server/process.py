"""`smgdiff serve` as a child process on free ports: for the server benchmark and the tests."""
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from ..errors import UserError

# The server's start-up log line.
READY = re.compile(r"serving on zeromq port (\d+) and tcp port (\d+) and websocket port (\d+)")
# Its statistics line's timings (server.Stats.log_period).
STATS = re.compile(r"last \d+ s: .*?batch step (?P<step>p50 [\d.]+ ms p99 [\d.]+ ms|-), "
                   r"tick (?P<tick>p50 [\d.]+ ms p99 [\d.]+ ms|-);")
PERCENTILES = re.compile(r"p50 ([\d.]+) ms p99 ([\d.]+) ms")
STARTUP_S = 180.0


class ServerProcess:
    """Starts `smgdiff serve --model MODEL --port 0 --tcp-port 0 --ws-port 0 OPTIONS...` with its log in
    `log_path` and waits until it listens; `ports` then holds {"zmq": port, "tcp": port, "ws": port}."""

    def __init__(self, model_dir, log_path, *options: str, threads: int = 1, startup_s: float = STARTUP_S):
        self.log_path = Path(log_path)
        with open(self.log_path, "w") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "smgdiff", "serve", "--model", str(model_dir), "--port", "0", "--tcp-port",
                 "0", "--ws-port", "0", "--threads", str(threads), *options],
                stdout=log, stderr=subprocess.STDOUT, env={**os.environ, "OMP_NUM_THREADS": str(threads)})
        deadline = time.monotonic() + startup_s
        while not (ready := READY.search(self.log())):
            if self.process.poll() is not None or time.monotonic() > deadline:
                self.process.kill()
                self.process.wait()
                raise UserError(f"the server did not start:\n{self.log()}")
            time.sleep(0.1)
        self.ports = {"zmq": int(ready[1]), "tcp": int(ready[2]), "ws": int(ready[3])}

    def log(self) -> str:
        return self.log_path.read_text()

    def address(self, transport: str) -> str:
        return f"{transport}://127.0.0.1:{self.ports[transport]}"

    def statistics(self, timeout_s: float = 30.0) -> dict:
        """Asks the server for its statistics line now (SIGUSR1), which also starts a new period;
        returns {"step": (p50, p99), "tick": (p50, p99)} in ms since the last ask (None: none)."""
        seen = len(STATS.findall(self.log()))
        self.process.send_signal(signal.SIGUSR1)
        deadline = time.monotonic() + timeout_s
        while len(lines := list(STATS.finditer(self.log()))) <= seen:
            if self.process.poll() is not None or time.monotonic() > deadline:
                raise UserError(f"the server did not log its statistics when asked:\n{self.log()[-2000:]}")
            time.sleep(0.05)
        figures = {}
        for name in ("step", "tick"):
            found = PERCENTILES.fullmatch(lines[-1][name])
            figures[name] = (float(found[1]), float(found[2])) if found else None
        return figures

    def stop(self, number: int, timeout_s: float = 30.0) -> int:
        """Sends signal `number`, waits (killing it after `timeout_s`); returns the exit code."""
        if self.process.poll() is None:
            self.process.send_signal(number)
            try:
                self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
        return self.process.wait()
