"""A real headless Chromium driven over the DevTools protocol (a WebSocket of JSON commands), for
the web client's tests: open a page, evaluate JavaScript in it, press keys, take screenshots."""
import base64
import itertools
import json
import re
import shutil
import subprocess
import time
import urllib.parse
import urllib.request
from contextlib import ExitStack

import pytest
from websockets.sync.client import connect

# As the machine's notes advise for a closed network: no background traffic, a fresh profile.
# SwiftShader draws WebGL on the CPU, where a headless machine has no GPU.
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--mute-audio",
         "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
         "--window-size=1280,720", "--remote-debugging-port=0")
LISTENING = re.compile(r"DevTools listening on (ws://[^\s]+)")
START_S = 60.0
KEY_CODES = {"KeyW": ("w", 87), "KeyA": ("a", 65), "KeyS": ("s", 83), "KeyD": ("d", 68), "KeyJ": ("j", 74),
             "KeyK": ("k", 75), "KeyL": ("l", 76), "KeyM": ("m", 77), "KeyB": ("b", 66), "Space": (" ", 32),
             "ArrowUp": ("ArrowUp", 38), "ShiftLeft": ("Shift", 16)}


def chromium_path() -> str:
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        pytest.fail("no chromium on PATH: `make setup` installs Debian's chromium package")
    return path


class Browser:
    def __init__(self, profile_dir):
        self.process = subprocess.Popen([chromium_path(), *FLAGS, f"--user-data-dir={profile_dir}", "about:blank"],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + START_S
        self.log = []
        while True:
            line = self.process.stderr.readline()
            self.log.append(line)
            if found := LISTENING.search(line):
                break
            if not line and self.process.poll() is not None or time.monotonic() > deadline:
                self.close()
                pytest.fail("chromium did not start:\n" + "".join(self.log))
        self.endpoint = found[1]
        self.control = None   # the browser-wide DevTools connection, once one is needed
        self.http = found[1].split("/devtools/")[0].replace("ws://", "http://")
        # Keep reading its log, or a full pipe would block it.
        self.drain = subprocess.Popen(["cat"], stdin=self.process.stderr, stdout=subprocess.DEVNULL)

    def open(self, url: str) -> "Page":
        # escaped, so that a fragment (#token=...) is the page's and not cut off the request's
        request = urllib.request.Request(f"{self.http}/json/new?{urllib.parse.quote(url, safe=':/?=&')}", method="PUT")
        with urllib.request.urlopen(request, timeout=30) as reply:
            target = json.loads(reply.read())
        return Page(target["webSocketDebuggerUrl"])

    def allow_downloads(self, folder) -> None:
        """Saves what pages download into `folder`. The setting lasts as long as the DevTools
        connection that made it, so that connection stays open until the browser closes."""
        if self.control is None:
            self.control = Page(self.endpoint, browser=True)
        self.control.call("Browser.setDownloadBehavior", behavior="allow", downloadPath=str(folder))

    def close(self):
        if self.control is not None:
            self.control.close()
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


class PageError(AssertionError):
    """JavaScript in the page threw, or a DevTools command failed."""


class Page:
    def __init__(self, debugger_url: str, browser: bool = False):
        self.stack = ExitStack()   # websockets 17 warns about a connection not opened as a context
        self.socket = self.stack.enter_context(connect(debugger_url, max_size=64 << 20, open_timeout=30))
        self.ids = itertools.count(1)
        self.events = []          # DevTools events as they came (console lines, exceptions)
        if not browser:           # the browser's own endpoint has no page domains
            self.call("Runtime.enable")
            self.call("Page.enable")

    def call(self, method: str, timeout_s: float = 60.0, **params):
        number = next(self.ids)
        self.socket.send(json.dumps({"id": number, "method": method, "params": params}))
        deadline = time.monotonic() + timeout_s
        while True:
            reply = json.loads(self.socket.recv(timeout=max(0.1, deadline - time.monotonic())))
            if reply.get("id") == number:
                if "error" in reply:
                    raise PageError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def evaluate(self, expression: str, timeout_s: float = 60.0):
        """The value of `expression` (awaited when it is a promise), as JSON gives it back."""
        result = self.call("Runtime.evaluate", timeout_s=timeout_s, expression=expression, awaitPromise=True,
                           returnByValue=True)
        if "exceptionDetails" in result:
            details = result["exceptionDetails"]
            raise PageError(details.get("exception", {}).get("description") or details.get("text"))
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout_s: float = 60.0, what: str = ""):
        deadline = time.monotonic() + timeout_s
        while not (value := self.evaluate(expression)):
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what or expression}; "
                                     f"page errors: {self.errors()}")
            time.sleep(0.1)
        return value

    def key(self, code: str, down: bool):
        key, virtual = KEY_CODES[code]
        self.call("Input.dispatchKeyEvent", type="keyDown" if down else "keyUp", code=code, key=key,
                  windowsVirtualKeyCode=virtual, nativeVirtualKeyCode=virtual)

    def hold(self, code: str, seconds: float):
        self.key(code, True)
        time.sleep(seconds)
        self.key(code, False)

    def screenshot(self) -> bytes:
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])

    def errors(self) -> list[str]:
        """Uncaught exceptions and console errors the page has shown so far."""
        lines = []
        for event in self.events:
            if event.get("method") == "Runtime.exceptionThrown":
                details = event["params"]["exceptionDetails"]
                lines.append(details.get("exception", {}).get("description") or details.get("text", ""))
            elif event.get("method") == "Runtime.consoleAPICalled" and event["params"]["type"] == "error":
                lines.append(" ".join(str(arg.get("value", arg.get("description", ""))) for arg in event["params"]["args"]))
        return lines

    def close(self):
        self.stack.close()
