"""The Unity client's engine-free Core, compiled with mono's mcs and tested with NUnit (the same
EditMode tests Unity's Test Runner runs), then the headless C# client against a real server, and
the recording it wrote replayed by `smgdiff replay`."""
import os
import re
import shutil
import signal
import subprocess
from pathlib import Path

import pytest

from server_process import ServerProcess
from smgdiff.cli import main

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "unity_client" / "build.sh"
DEMO_MODEL = ROOT / "models" / "demo"
HEADLESS_SECONDS = 6
MIN_HEIGHT_M = -0.1      # as the shipped recordings allow the briefly trained demo model

# `make setup` installs mono; without it a developer's plain `pytest` skips, CI never does.
pytestmark = pytest.mark.skipif(
    (shutil.which("mcs") is None or shutil.which("nunit-console") is None) and not os.environ.get("CI"),
    reason="mono is not installed (mcs, nunit-console): `make setup` installs it")


def run(command, env=None):
    result = subprocess.run(command, cwd=ROOT, env={**os.environ, **(env or {})}, capture_output=True,
                            text=True, timeout=900)
    return result.returncode, result.stdout + result.stderr


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("csharp")
    code, output = run([str(BUILD), "build"], {"SMGDIFF_CSHARP_OUT": str(out)})
    assert code == 0, output
    return out


def test_nunit_edit_mode_tests(build_dir, tiny_model_dir):
    # The live-server tests start their own servers; a tiny model keeps each start quick.
    code, output = run([str(BUILD), "test"], {"SMGDIFF_CSHARP_OUT": str(build_dir),
                                              "SMGDIFF_TEST_MODEL": str(tiny_model_dir)})
    summary = re.search(r"Tests run: (\d+), Errors: (\d+), Failures: (\d+).*?\n\s*Not run: (\d+)", output, re.S)
    assert code == 0 and summary, output
    run_count, errors, failures, not_run = map(int, summary.groups())
    assert run_count > 0 and errors == failures == not_run == 0, output


def test_headless_client_plays_every_skill_and_its_recording_replays(build_dir, tmp_path):
    server = ServerProcess(DEMO_MODEL, tmp_path / "serve.log")
    try:
        recording = tmp_path / "headless.jsonl"
        code, output = run(["mono", str(build_dir / "smgdiff-headless.exe"), "--port", str(server.ports["tcp"]),
                            "--seconds", str(HEADLESS_SECONDS), "--seed", "1", "--record", str(recording),
                            "--min-height", str(MIN_HEIGHT_M)])
        print(output)
        assert code == 0 and "checks: all passed" in output, output
        assert main(["replay", str(recording), "--server", f"zmq://127.0.0.1:{server.ports['zmq']}"]) == 0
    finally:
        server.stop(signal.SIGTERM)
