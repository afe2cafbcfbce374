"""Load a page in a real headless Chromium and report what a person would see go wrong.

Chromium is driven through the DevTools protocol over ``--remote-debugging-pipe`` (JSON messages
ended by NUL on file descriptors 3 and 4), so no websocket library and no port are needed. The
page is loaded in a fresh profile; every console error, uncaught exception and log entry of level
error is collected, every image is checked to have loaded, and a screenshot is taken.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
         "--disable-extensions", "--window-size=1280,1600", "--remote-debugging-pipe"]


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


# puts the two pipe ends on fds 3 and 4 (by way of fds >= 10, so neither clobbers the other), then
# becomes Chromium
_TRAMPOLINE = ("import fcntl, os, sys; a, b = (fcntl.fcntl(int(x), fcntl.F_DUPFD, 10) for x in sys.argv[1:3]); "
               "os.dup2(a, 3); os.dup2(b, 4); os.execv(sys.argv[3], sys.argv[3:])")


class _Pipe:
    def __init__(self, exe: str, profile: str):
        to_r, self._to = os.pipe()     # we write commands; Chromium reads them on fd 3
        self._from, from_w = os.pipe()  # Chromium writes replies and events on fd 4; we read
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _TRAMPOLINE, str(to_r), str(from_w), exe, *FLAGS,
             f"--user-data-dir={profile}", "about:blank"],
            pass_fds=(to_r, from_w), stdout=subprocess.DEVNULL, stderr=open(Path(profile) / "stderr.txt", "wb"),
            start_new_session=True)
        self.stderr = Path(profile) / "stderr.txt"
        os.close(to_r)
        os.close(from_w)
        self._buf = b""
        self._id = 0
        self.events: list[dict[str, Any]] = []

    def send(self, method: str, params: dict | None = None, session: str | None = None,
             timeout: float = 30.0) -> dict[str, Any]:
        self._id += 1
        msg: dict[str, Any] = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._to, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            m = self._next(deadline)
            if m.get("id") == self._id:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            self.events.append(m)

    def wait_event(self, method: str, timeout: float = 30.0) -> dict[str, Any]:
        for e in self.events:
            if e.get("method") == method:
                return e
        deadline = time.monotonic() + timeout
        while True:
            m = self._next(deadline)
            self.events.append(m)
            if m.get("method") == method:
                return m

    def _next(self, deadline: float) -> dict[str, Any]:
        import select

        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("Chromium did not answer in time")
            ready, _, _ = select.select([self._from], [], [], left)
            if ready:
                chunk = os.read(self._from, 1 << 20)
                if not chunk:
                    raise RuntimeError("Chromium closed the DevTools pipe; its stderr ends: "
                                       + self.stderr.read_text(errors="replace")[-2000:])
                self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def close(self) -> None:
        try:
            self.send("Browser.close", timeout=5)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, 9)
            self.proc.wait()
        os.close(self._to)
        os.close(self._from)


def load_page(url: str, screenshot: Path, settle: float = 0.5) -> dict[str, Any]:
    """Load ``url``, write a full-page PNG screenshot to ``screenshot``, and return
    ``{"errors": [...], "images": n, "broken_images": n, "title": ..., "height": px}``."""
    exe = chromium()
    if exe is None:
        raise FileNotFoundError("no chromium on PATH")
    with tempfile.TemporaryDirectory(prefix="calcgraph-chromium-") as profile:
        b = _Pipe(exe, profile)
        try:
            target = b.send("Target.createTarget", {"url": "about:blank"})["targetId"]
            session = b.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
            for domain in ("Runtime", "Log", "Page"):
                b.send(f"{domain}.enable", session=session)
            b.send("Page.navigate", {"url": url}, session=session)
            b.wait_event("Page.loadEventFired")
            time.sleep(settle)
            probe = b.send("Runtime.evaluate", {"returnByValue": True, "expression": """({
                title: document.title,
                images: document.images.length,
                broken: Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0)).length,
                height: document.documentElement.scrollHeight})"""}, session=session)["result"]["value"]
            shot = b.send("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True},
                          session=session, timeout=60)
            screenshot.write_bytes(base64.b64decode(shot["data"]))
            errors = []
            for e in b.events:
                m, p = e.get("method"), e.get("params", {})
                if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                    errors.append("console: " + " ".join(str(a.get("value", a.get("description")))
                                                         for a in p.get("args", [])))
                elif m == "Runtime.exceptionThrown":
                    d = p.get("exceptionDetails", {})
                    errors.append("exception: " + str(d.get("exception", {}).get("description") or d.get("text")))
                elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                    errors.append("log: " + str(p["entry"].get("text")))
        finally:
            b.close()
    return {"errors": errors, "images": probe["images"], "broken_images": probe["broken"],
            "title": probe["title"], "height": probe["height"]}
