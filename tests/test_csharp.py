"""The Unity client's engine-free Core, compiled with mono's mcs and tested with NUnit (the same
EditMode tests Unity's Test Runner runs), then the headless C# client against a real server, and
the recording it wrote replayed by `smgdiff replay`."""
import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "unity_client" / "build.sh"
SMGDIFF = Path(sys.executable).with_name("smgdiff")
DEMO_MODEL = ROOT / "models" / "demo"
STARTUP_S = 180          # importing torch and loading a model on a busy 2-core machine
HEADLESS_SECONDS = 6
MIN_HEIGHT_M = -0.1      # as the shipped recordings allow the briefly trained demo model

# `make setup` installs mono; without it a developer's plain `pytest` skips, CI never does.
pytestmark = pytest.mark.skipif(
    (shutil.which("mcs") is None or shutil.which("nunit-console") is None) and not os.environ.get("CI"),
    reason="mono is not installed (mcs, nunit-console): `make setup` installs it")


def run(command, env=None, timeout=900):
    result = subprocess.run(command, cwd=ROOT, env={**os.environ, **(env or {})}, capture_output=True,
                            text=True, timeout=timeout)
    return result.returncode, result.stdout + result.stderr


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("csharp")
    code, output = run([str(BUILD), "build"], {"SMGDIFF_CSHARP_OUT": str(out)})
    assert code == 0, output
    return out


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture
def server(tmp_path):
    """`smgdiff serve` on the shipped model, on free ports: yields (zmq port, tcp port)."""
    zmq_port, tcp_port = free_port(), free_port()
    log = open(tmp_path / "serve.log", "w+")
    process = subprocess.Popen([str(SMGDIFF), "serve", "--model", str(DEMO_MODEL), "--port", str(zmq_port),
                                "--tcp-port", str(tcp_port)], cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                               env={**os.environ, "OMP_NUM_THREADS": "1"})
    try:
        deadline = time.monotonic() + STARTUP_S
        while True:
            assert process.poll() is None, f"smgdiff serve exited with {process.returncode}:\n{log_text(log)}"
            try:
                socket.create_connection(("127.0.0.1", tcp_port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline, f"smgdiff serve did not listen within {STARTUP_S} s:\n{log_text(log)}"
                time.sleep(0.2)
        yield zmq_port, tcp_port
    finally:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
        log.close()


def log_text(log) -> str:
    log.flush()
    log.seek(0)
    return log.read()


def test_nunit_edit_mode_tests(build_dir, tiny_model_dir):
    # The live-server tests start their own servers; a tiny model keeps each start quick.
    code, output = run([str(BUILD), "test"], {"SMGDIFF_CSHARP_OUT": str(build_dir),
                                              "SMGDIFF_TEST_MODEL": str(tiny_model_dir)})
    summary = re.search(r"Tests run: (\d+), Errors: (\d+), Failures: (\d+).*?\n\s*Not run: (\d+)", output, re.S)
    assert code == 0 and summary, output
    run_count, errors, failures, not_run = map(int, summary.groups())
    assert run_count > 0 and errors == failures == not_run == 0, output


def test_headless_client_plays_every_skill_and_its_recording_replays(build_dir, server, tmp_path):
    zmq_port, tcp_port = server
    recording = tmp_path / "headless.jsonl"
    code, output = run(["mono", str(build_dir / "smgdiff-headless.exe"), "--port", str(tcp_port),
                        "--seconds", str(HEADLESS_SECONDS), "--seed", "1", "--record", str(recording),
                        "--min-height", str(MIN_HEIGHT_M)])
    print(output)
    assert code == 0, output
    assert "checks: all passed" in output

    code, output = run([str(SMGDIFF), "replay", str(recording), "--server", f"zmq://127.0.0.1:{zmq_port}"])
    print(output)
    assert code == 0, output
