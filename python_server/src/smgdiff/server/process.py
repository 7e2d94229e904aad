"""`smgdiff serve` as a child process on free ports: for the server benchmark and the tests."""
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from ..errors import UserError

# The server's start-up log line.
READY = re.compile(r"serving on zeromq port (\d+) and tcp port (\d+) and websocket port (\d+)")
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

    def stop(self, number: int, timeout_s: float = 30.0) -> int:
        """Sends signal `number`, waits (killing it after `timeout_s`); returns the exit code."""
        if self.process.poll() is None:
            self.process.send_signal(number)
            try:
                self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
        return self.process.wait()
