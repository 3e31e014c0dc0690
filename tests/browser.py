"""Load a page in a real headless Chromium and report what a reader's browser would show.

Chromium (Debian's ``chromium`` package; ``make test`` installs it through tools/install-chromium.sh)
is started with a fresh profile and driven over the DevTools protocol (a websocket on 127.0.0.1):
the console and exceptions are recorded from before the page starts loading, every request it
makes is listed (a self-contained page makes none but its own file and data: URIs), each image
is asked to decode, the page's layout is measured at the 1280-px window (how wide and tall the
document is, each table's own width beside the wrapper that holds it, each image's box and the
colour bars inside its SVG, the headings and their anchors), and a full-page screenshot is taken.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

# The flags, and the ones that keep a browser on a closed network from reaching out
# (QUIC, component updates, sync, background networking) or pausing on a first-run dialog.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--no-default-browser-check",
    "--hide-scrollbars",
    "--window-size=1280,900",
)
INSTALL_HINT = "install Debian's chromium: `sudo tools/install-chromium.sh` (make test does it as root)"


def chromium_binary() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@dataclass
class PageCheck:
    console_errors: list[str] = field(default_factory=list)  # console.error/assert, exceptions, log errors
    console_messages: list[str] = field(default_factory=list)  # everything the console saw
    images: list[dict] = field(default_factory=list)  # per <img>: decoded, naturalWidth, naturalHeight, src prefix
    requests: list[str] = field(default_factory=list)  # every URL the page requested
    screenshot: Path | None = None
    # document.documentElement.scrollWidth and window.innerWidth: a page wider than its window scrolls sideways
    scroll_width: int = 0
    viewport_width: int = 0
    # per <table>: its own width (scrollWidth) and the right edge of the box it is shown in (its
    # wrapper's getBoundingClientRect().right, which a scroll wrapper keeps inside the window)
    tables: list[dict] = field(default_factory=list)
    links: list[str] = field(default_factory=list)  # every <a href>, as written in the page
    scroll_height: int = 0  # document.documentElement.scrollHeight: the page's height at the 1280-px window
    headings: list[dict] = field(default_factory=list)  # per h1-h3: level, text, id and its top on the page
    # per <img>: its box on the page and, for an SVG, the boxes of its colour bars (class="colourbar",
    # data-box "x y width height" in the SVG's own pixels) mapped onto the page
    image_boxes: list[dict] = field(default_factory=list)


class _DevTools:
    """A minimal DevTools protocol client: commands with ids, events collected while waiting."""

    def __init__(self, ws_url: str, timeout_s: float) -> None:
        import websocket  # the websocket-client package

        # suppress_origin: Chromium refuses websocket clients that send an Origin it does not allow.
        self.ws = websocket.create_connection(ws_url, timeout=timeout_s, suppress_origin=True)
        self.next_id = 0
        self.events: list[dict] = []

    def call(self, method: str, **params) -> dict:
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            message = json.loads(self.ws.recv())
            if message.get("id") == self.next_id:
                if "error" in message:
                    raise RuntimeError(f"DevTools {method}: {message['error']}")
                return message.get("result", {})
            self.events.append(message)

    def wait_for(self, event: str, deadline: float) -> None:
        if any(e.get("method") == event for e in self.events):
            return
        while time.time() < deadline:
            message = json.loads(self.ws.recv())
            self.events.append(message)
            if message.get("method") == event:
                return
        raise TimeoutError(f"no {event} from Chromium in time")

    def close(self) -> None:
        self.ws.close()


def check_page(page: Path, screenshot: Path, timeout_s: float = 60.0) -> PageCheck:
    """Open ``page`` (a local file) in headless Chromium; what it logged, requested and decoded.

    A full-page PNG screenshot is written to ``screenshot``."""
    binary = chromium_binary()
    if binary is None:
        raise RuntimeError(f"no chromium on PATH: {INSTALL_HINT}")
    profile = Path(tempfile.mkdtemp(prefix="aobench-chromium-"))
    # HOME and XDG folders in the fresh profile too: the Debian wrapper and crashpad write there.
    env = {
        **os.environ,
        "HOME": str(profile),
        "XDG_CONFIG_HOME": str(profile / "config"),
        "XDG_CACHE_HOME": str(profile / "cache"),
    }
    log = (profile / "chromium.log").open("w")
    proc = subprocess.Popen(
        [binary, *CHROMIUM_FLAGS, f"--user-data-dir={profile / 'data'}", "--remote-debugging-port=0", "about:blank"],
        stdout=log,
        stderr=subprocess.STDOUT,
        env=env,
        start_new_session=True,  # its own process group, ended as one below
    )
    deadline = time.time() + timeout_s
    devtools = None
    try:
        port_file = profile / "data" / "DevToolsActivePort"
        while not port_file.is_file() or not port_file.read_text().strip():
            if proc.poll() is not None:
                raise RuntimeError(
                    f"chromium exited with {proc.returncode}: {(profile / 'chromium.log').read_text()[-2000:]}"
                )
            if time.time() > deadline:
                raise TimeoutError("chromium did not open its DevTools port in time")
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        # No proxy for the loopback address, whatever the environment says.
        opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
        targets = []
        while not targets and time.time() < deadline:
            with opener.open(f"http://127.0.0.1:{port}/json/list", timeout=10) as resp:
                targets = [t for t in json.load(resp) if t.get("type") == "page"]
            if not targets:
                time.sleep(0.1)
        if not targets:
            raise TimeoutError("chromium opened no page target")
        devtools = _DevTools(targets[0]["webSocketDebuggerUrl"], timeout_s)
        for domain in ("Runtime", "Log", "Network", "Page"):
            devtools.call(f"{domain}.enable")
        devtools.call("Page.navigate", url=page.resolve().as_uri())
        devtools.wait_for("Page.loadEventFired", deadline)
        # decode() settles once the image is decoded or has failed: then naturalWidth is final.
        decoded = devtools.call(
            "Runtime.evaluate",
            expression="Promise.all([...document.images].map(i => i.decode().then(() => true, () => false)))",
            awaitPromise=True,
            returnByValue=True,
        )["result"]["value"]
        info = devtools.call(
            "Runtime.evaluate",
            expression="[...document.images].map(i => ({naturalWidth: i.naturalWidth, naturalHeight: i.naturalHeight,"
            " complete: i.complete, src: i.src.slice(0, 40), width: i.width}))",
            returnByValue=True,
        )["result"]["value"]
        layout = devtools.call(
            "Runtime.evaluate",
            expression="({scrollWidth: document.documentElement.scrollWidth, innerWidth: window.innerWidth,"
            " tables: [...document.querySelectorAll('table')].map(t => ({width: t.scrollWidth,"
            " box_right: (t.parentElement || t).getBoundingClientRect().right,"
            " box_width: (t.parentElement || t).clientWidth, right: t.getBoundingClientRect().right,"
            " title: ((t.parentElement || t).previousElementSibling || {textContent: ''}).textContent.slice(0, 80)})),"
            " links: [...document.querySelectorAll('a[href]')].map(a => a.getAttribute('href')),"
            " height: document.documentElement.scrollHeight,"
            " headings: [...document.querySelectorAll('h1, h2, h3')].map(h => ({level: +h.tagName[1], text: h.textContent,"
            " id: h.id, top: h.getBoundingClientRect().top + window.scrollY}))})",
            returnByValue=True,
        )["result"]["value"]
        # Each image's box on the page and, inside an SVG, its colour bars (class="colourbar", data-box in
        # the SVG's pixels: aobench.report.chart), mapped onto the page through the image's displayed scale.
        boxes = devtools.call(
            "Runtime.evaluate",
            expression="[...document.images].map(i => { const r = i.getBoundingClientRect(); const k = r.width /"
            " (i.naturalWidth || 1); let bars = []; if (i.src.startsWith('data:image/svg+xml')) {"
            " const comma = i.src.indexOf(','); const head = i.src.slice(0, comma);"
            " const text = head.endsWith(';base64') ? atob(i.src.slice(comma + 1)) : decodeURIComponent(i.src.slice(comma + 1));"
            " const svg = new DOMParser().parseFromString(text, 'image/svg+xml');"
            " bars = [...svg.querySelectorAll('.colourbar')].map(g => { const [x, y, w, h] = g.getAttribute('data-box')"
            ".split(' ').map(Number); return {left: r.left + x * k, right: r.left + (x + w) * k}; }); }"
            " const wrap = i.closest('.scroll') || i.parentElement; const w = wrap.getBoundingClientRect();"
            " return {left: r.left, right: r.right, width: r.width, natural_width: i.naturalWidth,"
            " visible_right: Math.min(w.right, window.innerWidth), alt: i.alt, bars: bars}; })",
            returnByValue=True,
        )["result"]["value"]
        metrics = devtools.call("Page.getLayoutMetrics")
        size = metrics.get("cssContentSize") or metrics["contentSize"]
        shot = devtools.call(
            "Page.captureScreenshot",
            format="png",
            captureBeyondViewport=True,
            clip={"x": 0, "y": 0, "width": size["width"], "height": size["height"], "scale": 1},
        )
        screenshot.parent.mkdir(parents=True, exist_ok=True)
        screenshot.write_bytes(base64.b64decode(shot["data"]))
        result = PageCheck(
            screenshot=screenshot,
            scroll_width=int(layout["scrollWidth"]),
            viewport_width=int(layout["innerWidth"]),
            tables=layout["tables"],
            links=layout["links"],
            scroll_height=int(layout["height"]),
            headings=layout["headings"],
            image_boxes=boxes,
        )
        for ok, image in zip(decoded, info, strict=True):
            result.images.append({**image, "decoded": ok})
        for event in devtools.events:
            method, params = event.get("method"), event.get("params", {})
            if method == "Runtime.consoleAPICalled":
                text = " ".join(str(a.get("value", a.get("description", ""))) for a in params.get("args", []))
                result.console_messages.append(f"{params.get('type')}: {text}")
                if params.get("type") in ("error", "assert"):
                    result.console_errors.append(text)
            elif method == "Runtime.exceptionThrown":
                details = params.get("exceptionDetails", {})
                result.console_errors.append(
                    f"exception: {details.get('text')} {details.get('exception', {}).get('description', '')}"
                )
            elif method == "Log.entryAdded":
                entry = params.get("entry", {})
                result.console_messages.append(f"{entry.get('level')}: {entry.get('text')}")
                if entry.get("level") == "error":
                    result.console_errors.append(f"{entry.get('source')}: {entry.get('text')} {entry.get('url', '')}")
            elif method == "Network.requestWillBeSent":
                result.requests.append(params.get("request", {}).get("url", ""))
        return result
    finally:
        if devtools is not None:
            devtools.close()
        _end(proc)
        log.close()
        shutil.rmtree(profile, ignore_errors=True)


def _end(proc: subprocess.Popen) -> None:
    """End the browser's process group (the browser, its zygotes, renderers and GPU process)."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=10)
    except ProcessLookupError:
        return
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
