"""A page opened in headless Chromium, driven over the DevTools protocol.

The protocol runs over a pipe (``--remote-debugging-pipe``: Chromium reads
NUL-terminated JSON from fd 3 and writes to fd 4), so no port, no websocket
library and no race for a free port: the standard library is enough.
"""
from __future__ import annotations

import base64
import fcntl
import json
import os
import shutil
import subprocess
import tempfile
import time

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         "--disable-extensions", "--disable-dev-shm-usage", "--remote-debugging-pipe")


def find_chromium():
    """The path of a Chromium executable, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


class Browser:
    """One headless Chromium with a fresh profile; use as a context manager."""

    def __init__(self, executable, timeout=60.0):
        self.timeout, self._id, self._buf, self.events = timeout, 0, b"", []
        self.profile = tempfile.mkdtemp(prefix="spart-uq-chromium-")
        to_child, self._out = os.pipe()     # we write, Chromium reads on fd 3
        self._in, from_child = os.pipe()    # Chromium writes on fd 4, we read
        # moved above 9 so that the redirections to 3 and 4 cannot clobber them
        r, w = (fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (to_child, from_child))
        os.close(to_child)
        os.close(from_child)
        to_child, from_child = r, w
        wire = f'exec 3<&{r} 4>&{w} {r}<&- {w}>&-; exec "$@"'
        self.proc = subprocess.Popen(
            [shutil.which("bash") or "/bin/bash", "-c", wire, "bash", executable, *FLAGS,
             f"--user-data-dir={self.profile}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            pass_fds=(r, w))
        os.close(to_child)
        os.close(from_child)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        try:
            self.send("Browser.close")
        except (OSError, RuntimeError, TimeoutError):
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for fd in (self._in, self._out):
            try:
                os.close(fd)
            except OSError:
                pass
        if self.proc.stderr:
            self.proc.stderr.close()
        shutil.rmtree(self.profile, ignore_errors=True)

    def send(self, method, params=None, session=None):
        """Send one command and return its result; events that arrive meanwhile are kept."""
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._out, json.dumps(msg).encode() + b"\0")
        while True:
            reply = self._read()
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def wait_for(self, method, deadline=None):
        """Read until an event called ``method`` has arrived; return it."""
        for ev in self.events:
            if ev.get("method") == method:
                return ev
        while True:
            ev = self._read(deadline)
            self.events.append(ev)
            if ev.get("method") == method:
                return ev

    def _read(self, deadline=None):
        deadline = deadline or time.monotonic() + self.timeout
        while b"\0" not in self._buf:
            if time.monotonic() > deadline:
                raise TimeoutError("no answer from Chromium")
            chunk = os.read(self._in, 1 << 16)
            if not chunk:
                err = self.proc.stderr.read().decode(errors="replace")[-2000:]
                raise RuntimeError(f"Chromium closed its pipe: {err}")
            self._buf += chunk
        raw, self._buf = self._buf.split(b"\0", 1)
        return json.loads(raw)


def inspect_page(url, script, screenshot=None, width=1200, height=900):
    """Load ``url``, evaluate ``script`` (an expression) once loaded, and return
    (its value, the console/log/exception events, the URLs requested).

    ``screenshot``: a path where a full-page PNG is saved.
    """
    with Browser(find_chromium()) as b:
        target = b.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        sid = b.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Runtime", "Log", "Page", "Network"):
            b.send(f"{domain}.enable", session=sid)
        b.send("Emulation.setDeviceMetricsOverride", {"width": width, "height": height,
                                                      "deviceScaleFactor": 1, "mobile": False},
               session=sid)
        b.send("Page.navigate", {"url": url}, session=sid)
        b.wait_for("Page.loadEventFired")
        value = b.send("Runtime.evaluate", {"expression": script, "returnByValue": True,
                                            "awaitPromise": True}, session=sid)
        if screenshot is not None:
            shot = b.send("Page.captureScreenshot", {"format": "png",
                                                     "captureBeyondViewport": True},
                          session=sid)
            with open(screenshot, "wb") as f:
                f.write(base64.b64decode(shot["data"]))
        problems = [ev for ev in b.events if _is_problem(ev)]
        urls = [ev["params"]["request"]["url"] for ev in b.events
                if ev.get("method") == "Network.requestWillBeSent"]
        return value.get("result", {}).get("value"), problems, urls


def _is_problem(ev):
    m, p = ev.get("method"), ev.get("params", {})
    if m == "Runtime.exceptionThrown":
        return True
    if m == "Runtime.consoleAPICalled":
        return p.get("type") in ("error", "assert", "warning")
    if m == "Log.entryAdded":
        return p.get("entry", {}).get("level") in ("error", "warning")
    return False
