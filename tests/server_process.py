"""A real `smgdiff serve` process on free ports for the tests that talk to one."""
import os
import signal
import subprocess
import sys
import time

import pytest

from smgdiff.bench.server import READY
from smgdiff.server.client import Client

WAIT_S = 20.0         # a reply on this busy machine comes well within this


class ServerProcess:
    """`smgdiff serve` on free ports, its log in a file."""

    def __init__(self, model_dir, log_path, *options):
        self.log_path = log_path
        with open(log_path, "w") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "smgdiff", "serve", "--model", str(model_dir), "--port", "0", "--tcp-port",
                 "0", "--threads", "1", *options],
                stdout=log, stderr=subprocess.STDOUT, env={**os.environ, "OMP_NUM_THREADS": "1"})
        deadline = time.monotonic() + 120
        while not (ready := READY.search(self.log())):
            if self.process.poll() is not None or time.monotonic() > deadline:
                self.process.kill()
                pytest.fail(f"the server did not start:\n{self.log()}")
            time.sleep(0.1)
        self.ports = {"zmq": int(ready[1]), "tcp": int(ready[2])}

    def log(self) -> str:
        return self.log_path.read_text()

    def connect(self, transport: str) -> Client:
        return Client.connect(f"{transport}://127.0.0.1:{self.ports[transport]}", timeout_s=WAIT_S)

    def session(self, transport: str, **hello) -> Client:
        client = self.connect(transport)
        client.hello(**hello)
        return client

    def stop(self, number: int) -> str:
        """Stops it with signal `number`; returns the log after checking it stopped cleanly."""
        self.process.send_signal(number)
        assert self.process.wait(timeout=30) == 0
        log = self.log()
        assert f"{signal.Signals(number).name} received: stopping" in log and "stopped; served" in log
        return log
