"""A real `smgdiff serve` process on free ports for the tests that talk to one."""
import signal

import pytest

from smgdiff.errors import UserError
from smgdiff.server import process
from smgdiff.server.client import Client, ServerClosed

WAIT_S = 20.0         # a reply on this busy machine comes well within this


def closed_by_server(client: Client) -> bool:
    """True when the next thing the connection brings is the server closing it (False: a message)."""
    try:
        client.receive(timeout_s=WAIT_S)
    except ServerClosed:
        return True
    return False


class ServerProcess(process.ServerProcess):
    """The package's server process, with a test's failure on a bad start and checks on stop."""

    def __init__(self, model_dir, log_path, *options):
        # One process unless a test asks for workers: the protocol's cases are the same either way
        # (tests/test_workers.py plays them through two), and a worker start costs seconds.
        if "--workers" not in options:
            options = (*options, "--workers", "1")
        try:
            super().__init__(model_dir, log_path, *options, threads=1, startup_s=120)
        except UserError as error:
            pytest.fail(str(error))

    def connect(self, transport: str) -> Client:
        return Client.connect(self.address(transport), timeout_s=WAIT_S)

    def session(self, transport: str, **hello) -> Client:
        client = self.connect(transport)
        client.hello(**hello)
        return client

    def stop(self, number: int) -> str:
        """Stops it with signal `number`; returns the log after checking it stopped cleanly."""
        # 90 s, not the default 30: a server with workers joins each of them on the way out, which
        # has taken over 30 s on a 2-core machine loaded by other work.
        assert super().stop(number, timeout_s=90.0) == 0
        log = self.log()
        assert f"{signal.Signals(number).name} received: stopping" in log and "stopped; served" in log
        return log
