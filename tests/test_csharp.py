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


def test_outside_the_repository_the_tests_that_need_it_are_ignored_with_the_reason(build_dir, tmp_path):
    """The package installed into another project has no protocol/vectors or server above it:
    listing the tests must not throw, and those tests show as ignored, saying why."""
    for name in ("SMGDiff.Core.dll", "SMGDiff.Tests.Shared.dll", "SMGDiff.Tests.EditMode.dll", "nunit.framework.dll"):
        shutil.copy(build_dir / name, tmp_path)
    env = {key: value for key, value in os.environ.items() if not key.startswith("SMGDIFF_")}
    result = subprocess.run(["nunit-console", "-nologo", "-noshadow", "-nodots", f"-xml={tmp_path / 'r.xml'}",
                             "SMGDiff.Tests.EditMode.dll", "-run:SMGDiff.Tests.ProtocolVectorTests,SMGDiff.Tests.LiveServerTests,"
                             "SMGDiff.Tests.FeelSchemaTests"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    output = result.stdout + result.stderr
    summary = re.search(r"Tests run: (\d+), Errors: (\d+), Failures: (\d+).*?Ignored: (\d+)", output, re.S)
    assert result.returncode == 0 and summary, output
    run_count, errors, failures, ignored = map(int, summary.groups())
    assert errors == failures == 0 and ignored >= 5 and run_count > 0, output
    assert "needs the SMGDiff-RT repository" in output, output


GLUE = ROOT / "unity_client" / "Packages" / "com.smgdiff.client"
STUB_BUILDS = ("SMGDiff.Unity", "SMGDiff.Unity.LegacyInput", "SMGDiff.Unity.Player", "SMGDiff.Editor",
               "SMGDiff.Tests.PlayMode", "player/SMGDiff.Tests.PlayMode", "SMGDiff.Tests.EditMode")


def test_the_unity_side_code_and_the_playmode_tests_compile_against_the_stubs(build_dir):
    for name in STUB_BUILDS:
        assert (build_dir / "unity-stubs" / f"{name}.dll").is_file(), name


# (folder, file, what is there, what a slip makes of it): a renamed member, a typo in the old
# Input Manager branch only (so the second input path is compiled too), an argument missing
# from an editor call, editor API outside `#if UNITY_EDITOR` (the player build lacks it), and in
# the PlayMode tests a renamed member of the glue and a Test Framework call with a wrong argument.
SLIPS = {
    "a renamed member": ("Runtime/Unity", "FigureView.cs", "joints[0].localPosition", "joints[0].localPositon"),
    "a typo on the legacy input path": ("Runtime/Unity", "ControlInputReader.cs", "KeyCode.Backspace", "KeyCode.Backspce"),
    "a wrong signature in the editor": ("Editor", "ControlFeelAssetEditor.cs", "(int)spec.Min, (int)spec.Max)", "(int)spec.Min)"),
    "editor API in a player build": ("Runtime/Unity", "SessionClient.cs", "        void OnFeelEdited(",
                                     "        void Touch() => UnityEditor.EditorApplication.isPlaying = false;\n        void OnFeelEdited("),
    "a renamed member in a PlayMode test": ("Tests/Runtime", "PlayerSmokeTests.cs", "client.EndForScriptReload();",
                                            "client.EndForScriptReloading();"),
    "a wrong Test Framework call in a PlayMode test": ("Tests/Runtime", "PlayerSmokeTests.cs", "LogAssert.Expect(LogType.Error, ",
                                                       "LogAssert.Expect("),
}
GLUE_FOLDERS = {"Runtime/Unity": "SMGDIFF_GLUE_RUNTIME", "Editor": "SMGDIFF_GLUE_EDITOR", "Tests/Runtime": "SMGDIFF_GLUE_PLAYMODE"}


@pytest.mark.parametrize("slip", SLIPS)
def test_a_slip_in_the_unity_side_code_fails_the_build(build_dir, tmp_path, slip):
    folder, name, good, bad = SLIPS[slip]
    copy = tmp_path / folder.replace("/", "_")
    shutil.copytree(GLUE / folder, copy)
    text = (copy / name).read_text(encoding="utf-8")
    assert text.count(good) == 1, f"{name} no longer holds {good!r}: update this test"
    (copy / name).write_text(text.replace(good, bad), encoding="utf-8")
    code, output = run([str(BUILD), "glue"], {"SMGDIFF_CSHARP_OUT": str(build_dir), GLUE_FOLDERS[folder]: str(copy)})
    assert code != 0 and "does not compile" in output, output
    assert name in output, "the compiler names the file"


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
