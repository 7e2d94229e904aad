"""The web client in a real headless Chromium against a real server on the shipped model: its
modules (codec against the protocol vectors, playback, forward kinematics, input mapping) and
the page as a player uses it (keyboard, gamepad, feel sliders, recording for `smgdiff replay`,
drawing, the Origin check, losing and finding the server)."""
import http.server
import io
import json
import math
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from browser import Browser
from server_process import ServerProcess
from smgdiff.cli import main
from smgdiff.server.client import ClientError
from smgdiff.server.protocol import TOKEN_BURST
from smgdiff.skills import skill_table

ROOT = Path(__file__).resolve().parents[1]
VECTORS = ROOT / "protocol" / "vectors"
CHECKS = (Path(__file__).parent / "web_checks.js").read_text()
SETTLE_S = 120.0     # the longest the page may take to play out what it asked for (a busy machine)


@pytest.fixture(scope="module")
def server(demo_server):
    return demo_server


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    chromium = Browser(tmp_path_factory.mktemp("chromium-profile"))
    yield chromium
    chromium.close()


def page_url(server) -> str:
    return f"http://127.0.0.1:{server.ports['ws']}/"


@pytest.fixture
def page(server, browser):
    """The page, connected and playing (its first frames are in)."""
    tab = browser.open(page_url(server))
    tab.wait_for("window.smgdiff && window.smgdiff.state.pose !== null", what="the first frames")
    yield tab
    assert tab.errors() == [], "the page logged errors"
    assert tab.evaluate("window.smgdiff.state.frameError") is None
    tab.close()


def check(tab, name: str, *args):
    """Runs CHECKS[name](*args) (tests/web_checks.js) inside the page."""
    return tab.evaluate(f"(async () => {{ {CHECKS}; return await CHECKS[{json.dumps(name)}]"
                        f"(...{json.dumps(list(args))}); }})()")


def tagged(value):
    """A vector's message with every float as {"$f64": x}: JSON cannot tell 1.0 from 1 in JS."""
    if isinstance(value, float):
        return {"$f64": value}
    if isinstance(value, list):
        return [tagged(item) for item in value]
    if isinstance(value, dict):
        return value if "$bin" in value else {key: tagged(item) for key, item in value.items()}
    return value


def vectors():
    for path in sorted(VECTORS.glob("*.json")):
        vector = json.loads(path.read_text())
        if "message" in vector:
            yield path.stem, vector


def test_the_page_codec_reads_and_writes_every_vector_byte_for_byte(page):
    sent = [{"name": name, "tagged": tagged(vector["message"]), "msgpack_hex": vector["msgpack_hex"].replace(" ", "")}
            for name, vector in vectors()]
    results = check(page, "vectors", sent)
    assert len(results) == len(sent) == len(list(VECTORS.glob("*.json"))) - 1   # all but framing.json
    assert [r["name"] for r in results if not (r["decoded"] and r["encoded"])] == []


def test_the_page_builds_every_client_message_as_its_vector(page):
    client = [{"name": name, "message": vector["message"], "msgpack_hex": vector["msgpack_hex"].replace(" ", "")}
              for name, vector in vectors() if vector["from"] in ("client", "either")]
    results = check(page, "builders", client)
    assert {r["name"] for r in results} == {"hello", "hello-minimal", "control", "control-new_ball", "config", "reset",
                                            "ping", "bye"}
    assert [r["name"] for r in results if not r["encoded"]] == []


def test_playback_interpolates_hides_seams_and_keeps_the_servers_clock(page):
    result = check(page, "playback")
    # 1 s of rendering is 30 frames of playback at 60 and at 144 render frames a second.
    assert result["playheadAfter1s"] == pytest.approx([30, 30], abs=1e-6)
    # Without inertialization the seam's 0.3 m jump would be one render step; with it, no step is
    # much more than a normal one, and half a second later the offset has all but gone.
    assert result["maxStep"] < 3 * result["normalStep"] and result["maxStep"] < 0.3 / 4
    assert abs(result["atSeam"] - result["beforeSeam"]) < 0.2
    assert result["halfSecondAfter"] == pytest.approx(result["rawHalfSecondAfter"], abs=0.01)
    assert result["halfFrame"] == pytest.approx(result["halfFrameExpected"], abs=1e-6)
    assert result["share"] == pytest.approx([1.0, 0.5], abs=1e-9)
    # It asks for the lead and waits for what has not come, counting one late frame.
    assert result["wanted"] == 11 and result["lateFrames"] == 1 and result["lateHeld"] == 4


def test_the_pages_forward_kinematics_match_the_servers_joints(page):
    result = check(page, "kinematics")
    assert result["joints"] == 24 and result["worst"] < 1e-4


def test_input_is_camera_relative_and_maps_as_the_unity_client_does(page):
    m = check(page, "mapping")
    assert m["forwardLookingZ"] == pytest.approx([0, 1]) and m["forwardLookingX"] == pytest.approx([1, 0])
    assert m["rightLookingZ"] == pytest.approx([-1, 0]), "facing +Z, the player's right is -X"
    assert m["tapIntensity"] == pytest.approx(0.45, abs=0.01) and 0.7 < m["heldIntensity"] <= 0.75
    assert m["sprint"] > 0.95 and m["stickInDeadzone"] == 0 and m["stickFull"] == pytest.approx(1.0)
    assert 0 < m["stickHalf"] < 0.5
    assert (m["idle"], m["running"], m["shootTap"], m["shootOver"], m["offBall"]) == (
        "stand", "dribble", "shoot", "dribble", "move")


def test_the_page_plays_the_skills_of_the_servers_table(page):
    """The page knows no skill: which input plays which skill, and how long a tap lasts, is
    welcome.skill_table, which is the server's table; a skill the page has no key for gets a
    spare one, and the panel's help says which."""
    assert page.evaluate("window.smgdiff.state.welcome.skill_table") == skill_table()
    m = check(page, "mapping")
    tapped = {entry["name"]: entry["tap_seconds"] for entry in skill_table() if entry["input"] == "tap"}
    assert set(m["tapFrames"]) == set(tapped)
    for name, seconds in tapped.items():
        assert abs(m["tapFrames"][name] - seconds * 60) <= 1, (name, m["tapFrames"][name])
    assert m["added"]["keys"] == ["KeyU"] and m["added"]["skill"] == "header" and "U Header" in m["added"]["help"]
    keys = dict(m["help"]["keys"])
    assert keys["Space / J"] == "Shoot" and keys["no key"] == "Stand" and keys["M"] == "off the ball: Move (off the ball)"
    line = page.evaluate("document.getElementById('keys').textContent")
    assert "Space / J Shoot" in line and "A Shoot" in line, line


def settle(tab):
    """Waits until the page has played every frame it had asked for when this was called."""
    asked = tab.evaluate("window.smgdiff.state.playback.requested")
    tab.wait_for(f"window.smgdiff.state.playback.playhead >= {asked - 1}", timeout_s=SETTLE_S,
                 what="the page to play what it asked for")


def hold_until_played(tab, press, release, seconds: float = 2.0):
    """Holds an input for `seconds`, and on a server slower than real time until the page has
    asked for that many seconds of frames while holding it (so the input covers them)."""
    fps = tab.evaluate("window.smgdiff.state.welcome.fps")
    asked = tab.evaluate("window.smgdiff.state.playback.requested")
    began = time.monotonic()
    press()
    tab.wait_for(f"window.smgdiff.state.playback.requested >= {asked + int(seconds * fps)}", timeout_s=SETTLE_S,
                 what="the frames of the held input")
    time.sleep(max(0.0, seconds - (time.monotonic() - began)))
    release()
    settle(tab)


def pelvis(tab):
    return tab.evaluate("window.smgdiff.state.pose.root")


def test_holding_forward_runs_forward_and_a_skill_key_changes_the_skill(page):
    before = pelvis(page)
    hold_until_played(page, lambda: page.key("KeyW", True), lambda: page.key("KeyW", False))
    after = pelvis(page)
    # The camera starts behind the player looking +Z: forward on the keys is +Z.
    assert after[2] - before[2] > 1.0, (before, after)
    assert abs(after[0] - before[0]) < 0.5 * (after[2] - before[2])
    page.key("KeyW", True)
    page.hold("KeyJ", 0.3)
    page.wait_for("window.smgdiff.state.pose.skill === 'shoot'", timeout_s=SETTLE_S, what="the shot to play")
    page.key("KeyW", False)
    assert page.evaluate("window.smgdiff.state.input.skill") in ("shoot", "stand")


def test_the_new_ball_key_asks_once_a_press_and_a_new_ball_is_played_where_it_lies(page):
    result = check(page, "newBall")
    assert result["presses"] == [True, False, False, False, True, False]
    assert result["atNewBall"] == pytest.approx(result["lies"], abs=1e-5)
    assert result["halfBefore"] == pytest.approx(result["oldBallBefore"], abs=1e-4), "no ball gliding between the two"
    assert abs(result["atSeamWithoutFlag"] - result["lies"]) > 10, "a plain seam would have blended it from the old ball"


def test_pressing_b_puts_a_new_ball_at_the_players_feet(page):
    assert page.evaluate("window.smgdiff.state.feel.ball_return") == "auto", "the page asks for the automatic return"
    page.hold("KeyB", 0.2)
    frame = page.wait_for("[...window.smgdiff.state.playback.frames.values()].find((f) => f.newBall) || null",
                          timeout_s=SETTLE_S, what="a frame with the new ball")
    before = page.evaluate(f"window.smgdiff.state.playback.frames.get({frame['index'] - 1})")
    ahead = math.hypot(frame["ball"][0] - before["root"][0], frame["ball"][2] - before["root"][2])
    assert ahead == pytest.approx(0.57, abs=0.05) and frame["ball"][1] == pytest.approx(0.11, abs=1e-4)
    assert page.evaluate("window.smgdiff.state.newBallWanted") is False, "sent once"


GAMEPAD = """(() => {
  const pad = {id: "virtual pad (test)", connected: true, index: 0, mapping: "standard", timestamp: 0,
               axes: [0, 0, 0, 0], buttons: Array.from({length: 17}, () => ({pressed: false, touched: false, value: 0}))};
  navigator.getGamepads = () => [pad];
  window.testPad = pad;
})()"""


def test_a_gamepad_stick_moves_the_player_where_the_camera_looks(page):
    page.evaluate(GAMEPAD)
    page.evaluate("window.smgdiff.camera.yaw = Math.PI / 2")   # looking along +X
    before = pelvis(page)
    hold_until_played(page, lambda: page.evaluate("window.testPad.axes[1] = -1"),   # stick fully forward
                      lambda: page.evaluate("window.testPad.axes[1] = 0"))
    after = pelvis(page)
    assert after[0] - before[0] > 1.0, (before, after)
    assert page.evaluate("window.smgdiff.devices.gamepadName") == "virtual pad (test)"


def test_a_feel_slider_is_sent_live_and_the_server_acknowledges_it(page):
    page.evaluate("""(() => {
      const slider = document.querySelector('#feel input[name="apply_frames"]');
      slider.value = 8;
      slider.dispatchEvent(new Event('input'));
      slider.dispatchEvent(new Event('change'));
    })()""")
    acknowledged = page.wait_for("window.smgdiff.state.acknowledged.at(-1)", what="configured")
    assert acknowledged["feel"]["apply_frames"] == 8
    assert "acknowledged" in page.evaluate("document.querySelector('.feel-status').textContent")
    page.evaluate("document.querySelector('[data-preset=snappy]').click()")
    page.wait_for("window.smgdiff.state.acknowledged.length >= 2 && "
                  "window.smgdiff.state.acknowledged.at(-1).feel.turn_rate === 7", what="the preset")


def test_a_recorded_session_downloads_and_smgdiff_replay_accepts_it(page, server, browser, tmp_path):
    downloads = tmp_path / "downloads"
    downloads.mkdir()
    browser.allow_downloads(downloads)
    page.evaluate("window.smgdiff.startRecording()")
    page.wait_for("window.smgdiff.state.recorder !== null", what="the recording to start")
    page.key("KeyW", True)
    time.sleep(2.5)
    page.hold("KeyD", 1.0)
    page.hold("KeyK", 0.3)
    time.sleep(1.2)
    page.key("KeyW", False)
    page.evaluate("window.smgdiff.stopRecording()")
    # Chromium makes the file before it has written all of it: wait until it holds what the page saved.
    saved = page.evaluate("window.smgdiff.state.recording")
    assert saved, "the page kept no recording"
    deadline = time.monotonic() + 30
    while not (files := [path for path in downloads.glob("*.jsonl") if path.read_text() == saved]):
        assert time.monotonic() < deadline, f"the recording was not downloaded whole: {list(downloads.iterdir())}"
        time.sleep(0.1)
    recording = files[0]
    lines = recording.read_text().splitlines()
    header, events = json.loads(lines[0]), [json.loads(line) for line in lines[1:]]
    assert events[-1]["t"] >= 4.5 and header["assertions"]["skills_played"]
    assert {"dribble", "trick"} <= {event["control"]["skill"] for event in events if "control" in event}
    report = tmp_path / "report.json"
    assert main(["replay", str(recording), "--server", f"ws://127.0.0.1:{server.ports['ws']}",
                 "--report", str(report)]) == 0
    result = json.loads(report.read_text())
    assert result["passed"] and all(check["passed"] for check in result["assertions"])
    assert {check["assertion"] for check in result["assertions"]} == {"finite", "min_height_m", "skills_played"}
    assert result["frames"] == sum(event["control"]["frames"] for event in events if "control" in event)

    # And the page replays it against the server itself.
    page.evaluate(f"window.smgdiff.startReplay({json.dumps(recording.read_text())})")
    page.wait_for("window.smgdiff.state.replay !== null", what="the replay to start")
    page.wait_for("window.smgdiff.state.replay === null", timeout_s=SETTLE_S, what="the replay to finish")
    assert page.evaluate("document.getElementById('record-status').textContent") == "replay finished"


def picture(tab, yaw: float, joint: str, folder):
    """A screenshot with the camera at `yaw`, and where the page draws `joint` and the ball."""
    tab.evaluate(f"window.smgdiff.camera.yaw = {yaw}")
    time.sleep(0.5)
    points = tab.evaluate(f"""(() => {{ const s = window.smgdiff.state;
      return {{joint: s.scene.screenPoint(s.positions[s.skeleton.names.indexOf('{joint}')]),
               ball: s.scene.screenPoint(s.pose.ball)}}; }})()""")
    png = tab.screenshot()
    (folder / f"page-{yaw:.2f}.png").write_bytes(png)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int), points


def colour_around(shot, point, size):
    x, y = (int(round(value)) for value in point)
    assert size <= x < shot.shape[1] - size and size <= y < shot.shape[0] - size, point
    return shot[y - size:y + size + 1, x - size:x + size + 1].reshape(-1, 3).mean(axis=0)


def test_a_screenshot_shows_the_pitch_the_figure_and_the_ball(page, tmp_path):
    page.evaluate("document.getElementById('panel').hidden = true; document.getElementById('hud').hidden = true")
    behind, points = picture(page, 0.0, "spine2", tmp_path)   # the camera's start: behind him
    red, green, blue = behind[..., 0], behind[..., 1], behind[..., 2]
    assert ((green > red + 30) & (green > blue + 30)).mean() > 0.2, "the pitch is drawn"
    assert len(np.unique(behind.reshape(-1, 3) // 16, axis=0)) > 20, "the picture is not blank"
    torso = colour_around(behind, points["joint"], 2)
    assert torso[0] > 2 * torso[1] and torso[0] > 2 * torso[2], f"the shirt is red where his back is: {torso}"
    side, points = picture(page, math.pi / 2, "pelvis", tmp_path)   # from his right: the ball before his feet
    ball = colour_around(side, points["ball"], 1)
    # White in light and shade: bright, and grey rather than grass, skin or shirt.
    assert ball.min() > 130 and ball.max() - ball.min() < 30, f"the ball is white where it is: {ball}"


class ForeignPage(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def test_a_page_from_a_foreign_origin_is_refused(server, browser, tmp_path):
    (tmp_path / "index.html").write_text("<!doctype html><title>elsewhere</title>")
    handler = lambda *args: ForeignPage(*args, directory=str(tmp_path))   # noqa: E731
    with http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler) as foreign:
        threading.Thread(target=foreign.serve_forever, daemon=True).start()
        tab = browser.open(f"http://127.0.0.1:{foreign.server_address[1]}/")
        tab.wait_for("document.readyState === 'complete'")
        outcome = tab.evaluate(f"""new Promise((resolve) => {{
          const socket = new WebSocket("ws://127.0.0.1:{server.ports['ws']}/");
          socket.onopen = () => resolve("open");
          socket.onclose = (event) => resolve("closed " + event.code);
        }})""")
        tab.close()
        foreign.shutdown()
    assert outcome == "closed 1006"
    assert f"refused a WebSocket from Origin http://127.0.0.1:{foreign.server_address[1]} " in server.log()


def test_the_page_says_when_the_server_is_gone_keeps_running_and_reconnects(tiny_model_dir, browser, tmp_path):
    first = ServerProcess(tiny_model_dir, tmp_path / "first.log")
    port = first.ports["ws"]
    tab = browser.open(f"http://127.0.0.1:{port}/")
    try:
        tab.wait_for("window.smgdiff && window.smgdiff.state.pose !== null", what="the first frames")
        first.stop(signal.SIGTERM)
        tab.wait_for("['lost', 'unreachable'].includes(window.smgdiff.state.status)", what="the loss to show")
        assert tab.evaluate("!document.getElementById('banner').hidden")
        text = tab.evaluate("document.getElementById('banner').textContent")
        assert "reconnecting" in text or "No server answers" in text
        ticks = tab.evaluate("window.smgdiff.state.ticks")
        time.sleep(0.5)
        assert tab.evaluate("window.smgdiff.state.ticks") > ticks, "the page's loop goes on"
        second = ServerProcess(tiny_model_dir, tmp_path / "second.log", "--ws-port", str(port))
        try:
            tab.wait_for("window.smgdiff.state.status === 'restarted'", timeout_s=60, what="the new session")
            assert "restarted" in tab.evaluate("document.getElementById('banner').textContent")
            tab.wait_for("window.smgdiff.state.playback.newest >= 0", what="frames from the new server")
        finally:
            second.stop(signal.SIGTERM)
    finally:
        tab.close()


def test_a_throttled_hello_is_asked_again_after_the_backoff_and_the_page_gets_its_session(
        tiny_model_dir, browser, tmp_path):
    token, retry_s = "the-pages-token", 10.0
    server = ServerProcess(tiny_model_dir, tmp_path / "guarded.log", "--token", token, "--token-retry", str(retry_s))
    try:
        for attempt in range(TOKEN_BURST):   # wrong tokens from this address, the page's too (127.0.0.1)
            with server.connect("tcp") as client:
                with pytest.raises(ClientError) as refused:
                    client.hello(token=f"guess-{attempt}")
                assert refused.value.code == "unauthorized"
        tab = browser.open(f"http://127.0.0.1:{server.ports['ws']}/#token={token}")
        try:
            # its hello is held back (not acted on; the connection stays open) until one more
            # wrong token would be allowed, retry_s after the last: the banner says so
            tab.wait_for("window.smgdiff && window.smgdiff.state.status === 'throttled'", what="the hello held back")
            assert tab.evaluate("window.smgdiff.state.welcome") is None
            banner = tab.evaluate("document.getElementById('banner').textContent")
            assert "too many wrong tokens from 127.0.0.1" in banner and "asking again in" in banner, banner
            error = tab.evaluate("window.smgdiff.state.errors.find(e => e.code === 'rate_limited')")
            assert error["fatal"] is False
            # asked again after the wait the server named, on the same connection: the session opens
            tab.wait_for("window.smgdiff.state.status === 'open' && window.smgdiff.state.pose !== null",
                         timeout_s=60, what="the session after the throttle, and its frames")
            assert tab.evaluate("document.getElementById('banner').hidden")
            # it waited, rather than asking again and again while held back
            assert tab.evaluate("window.smgdiff.state.errors.filter(e => e.code === 'rate_limited').length") <= 3
            assert tab.evaluate("window.smgdiff.state.sessions") == 1
            assert tab.errors() == []
        finally:
            tab.close()
    finally:
        log = server.stop(signal.SIGTERM)
    assert log.count("opened for 'smgdiff-web") == 1 and "Traceback" not in log
    connected = [line for line in log.splitlines() if line.split()[3:4] == ["ws"] and line.endswith("connected")]
    assert len(connected) == 1, "one WebSocket: the hello went again on the connection it was refused on"


def test_play_prints_the_pages_address_and_serves_it(tiny_model_dir, tmp_path):
    log = tmp_path / "play.log"
    with open(log, "w") as errors:
        process = subprocess.Popen([sys.executable, "-m", "smgdiff", "play", "--model", str(tiny_model_dir),
                                    "--ws-port", "0", "--threads", "1"], stdout=subprocess.PIPE, stderr=errors,
                                   text=True)
    try:
        printed = [process.stdout.readline()]   # the address, after anything else it may print first
        while printed[-1] and not printed[-1].startswith("smgdiff play: open "):
            printed.append(process.stdout.readline())
        line = printed[-1]
        assert line.startswith("smgdiff play: open http://127.0.0.1:"), (printed, log.read_text())
        with urllib.request.urlopen(line.split()[3], timeout=60) as reply:
            assert b"<canvas" in reply.read()
    finally:
        process.send_signal(signal.SIGTERM)
        code = process.wait(timeout=60)
    assert code == 0, log.read_text()
