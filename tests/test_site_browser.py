"""The student book in headless Chromium (Debian's ``chromium``), served from
127.0.0.1: every page loads with no failed request and no request elsewhere, math
is typeset by the local MathJax, and a one-slider explorer's frame changes when its
slider moves. Driven over the DevTools protocol (``websocket-client``)."""

import functools
import http.server
import json
import shutil
import subprocess
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import pytest
from _book import book

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="no chromium on PATH (Debian: apt-get install -y chromium; .ci/run does)",
)
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
    "--remote-allow-origins=*",
    "--remote-debugging-port=0",
    "--window-size=1200,900",
]


class DevTools:
    """A minimal DevTools-protocol client for one page target."""

    def __init__(self, ws_url):
        import websocket

        self.ws = websocket.create_connection(ws_url, timeout=60, suppress_origin=True)
        self.next_id, self.events = 0, []

    def call(self, method, **params):
        self.next_id += 1
        self.ws.send(
            json.dumps({"id": self.next_id, "method": method, "params": params})
        )
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self.events.append(msg)

    def wait_for(self, method, timeout=60):
        deadline = time.monotonic() + timeout
        try:
            while time.monotonic() < deadline:
                if any(e.get("method") == method for e in self.events):
                    return
                self.ws.settimeout(max(0.1, deadline - time.monotonic()))
                self.events.append(json.loads(self.ws.recv()))
        finally:
            self.ws.settimeout(60)
        raise TimeoutError(method)

    def js(self, expression):
        res = self.call(
            "Runtime.evaluate",
            expression=expression,
            returnByValue=True,
            awaitPromise=True,
        )
        if "exceptionDetails" in res:
            raise RuntimeError(f"{expression}: {res['exceptionDetails']}")
        return res["result"].get("value")


@pytest.fixture(scope="module")
def server():
    site = book()["out"] / "student"
    handler = functools.partial(
        type(
            "Quiet",
            (http.server.SimpleHTTPRequestHandler,),
            {"log_message": lambda *a: None},
        ),
        directory=str(site),
    )
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/", site
    httpd.shutdown()


@pytest.fixture(scope="module")
def browser():
    profile = Path(tempfile.mkdtemp(prefix="rlbook-chromium-"))
    proc = subprocess.Popen(
        [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "about:blank"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        port_file, deadline = profile / "DevToolsActivePort", time.monotonic() + 60
        while not port_file.is_file() or len(port_file.read_text().split()) < 2:
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError("chromium did not open its DevTools port")
            time.sleep(0.1)
        port = port_file.read_text().split()[0]
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list") as r:
            target = next(t for t in json.load(r) if t["type"] == "page")
        tools = DevTools(target["webSocketDebuggerUrl"])
        tools.call("Network.enable")
        tools.call("Page.enable")
        tools.call("Runtime.enable")
        yield tools
        tools.ws.close()
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        shutil.rmtree(profile, ignore_errors=True)


def open_page(tools, url):
    """Load ``url``, wait until MathJax has finished; return the failed requests."""
    tools.events.clear()
    tools.call("Page.navigate", url=url)
    tools.wait_for("Page.loadEventFired")
    if tools.js("!!document.querySelector('script[src*=\"MathJax.js\"]')"):
        deadline = time.monotonic() + 60
        while not tools.js("!!(window.MathJax && MathJax.Hub)"):
            assert time.monotonic() < deadline, f"MathJax did not start on {url}"
            time.sleep(0.2)
        deadline = time.monotonic() + 30
        while not tools.js(
            "MathJax.Hub.queue.pending === 0 && MathJax.Hub.queue.running === 0 && "
            "document.querySelectorAll('.MathJax_Processing').length === 0 && "
            "!!document.querySelector('.MathJax, .MathJax_Display')"
        ):
            assert time.monotonic() < deadline, f"MathJax did not finish on {url}"
            time.sleep(0.3)
    time.sleep(0.3)
    time.sleep(0.3)
    tools.js("1")  # collect the events that arrived meanwhile
    origin = url.split("/", 3)[:3]
    requests, failed = {}, []
    for e in tools.events:
        p = e.get("params", {})
        if e.get("method") == "Network.requestWillBeSent":
            requests[p["requestId"]] = p["request"]["url"]
            target = p["request"]["url"]
            if (
                not target.startswith(("data:", "about:"))
                and target.split("/", 3)[:3] != origin
            ):
                failed.append(f"request elsewhere: {target}")
        elif e.get("method") == "Network.loadingFailed":
            if requests.get(p["requestId"], "").startswith(("about:", "data:")):
                continue  # not a network request
            failed.append(f"{requests.get(p['requestId'], '?')}: {p.get('errorText')}")
        elif e.get("method") == "Network.responseReceived":
            if p["response"]["status"] >= 400:
                failed.append(f"{p['response']['url']}: HTTP {p['response']['status']}")
    return failed


def test_every_student_page_loads_offline_with_math_typeset(server, browser):
    base, site = server
    names = ["index.html"] + sorted(p.name for p in site.glob("[0-9][0-9]_*.html"))
    report = {}
    for name in names:
        failed = open_page(browser, base + name)
        # Sphinx's math elements (MathJax's own output also has spans of class math)
        source = "[...document.querySelectorAll('.math.notranslate')]"
        math = browser.js(f"{source}.length")
        typeset = browser.js(
            f"{source}.filter(m => m.querySelector('.MathJax, .MathJax_Display'))"
            ".length"
        )
        errors = browser.js(
            "document.querySelectorAll('.MathJax .merror, .MathJax_Error, .noError')"
            ".length"
        )
        title = browser.js("document.title")
        report[name] = (failed, math, typeset, errors, title)
    assert {n: r[0] for n, r in report.items() if r[0]} == {}
    for name, (_, math, typeset, errors, title) in report.items():
        assert "rlbook" in title, name
        if name != "index.html":
            assert math > 0 and typeset == math, (name, math, typeset)
            assert errors == 0, (name, errors)


def test_one_slider_explorer_changes_frame(server, browser):
    base, site = server
    pages = [
        p.name
        for p in sorted(site.glob("[0-9][0-9]_*.html"))
        if "data-values=" in p.read_text(encoding="utf-8")
    ]
    assert pages, (
        "no one-slider explorer in the student book: the chapters were executed "
        "before explorers carried their recipe (re-execute them)"
    )
    for name in pages:
        assert open_page(browser, base + name) == []
        state = """(() => {
            const box = document.querySelector('.rlbook-explorer input[type=range]')
                .closest('.rlbook-explorer');
            const shown = [...box.querySelectorAll('.rlbook-frame')]
                .filter(f => !f.hidden);
            const text = [...box.querySelectorAll('.rlbook-summary')]
                .filter(s => !s.hidden).map(s => s.textContent);
            return [shown.length, shown[0].src.length, shown[0].src.slice(-80),
                    shown[0].naturalWidth, text.join(''),
                    box.querySelector('output').textContent];
        })()"""
        before = browser.js(state)
        browser.js(
            """(() => {
            const s = document.querySelector('.rlbook-explorer input[type=range]');
            s.value = String((Number(s.value) + 3) % (Number(s.max) + 1));
            s.dispatchEvent(new Event('input', {bubbles: true}));
        })()"""
        )
        after = browser.js(state)
        assert before[0] == after[0] == 1, name  # one frame shown at a time
        assert before[3] > 0 and after[3] > 0, name  # the images decoded
        assert before[2] != after[2], name  # another frame
        assert before[4] != after[4] and before[5] != after[5], name


FIT = """(() => {
    const out = [];
    for (const m of document.querySelectorAll('div.math.notranslate')) {
        const box = m.getBoundingClientRect();
        let right = box.left;
        for (const e of m.querySelectorAll('.MathJax span, .MathJax_Display span')) {
            const r = e.getBoundingClientRect();
            if (r.width > 0) right = Math.max(right, r.right);
        }
        const scrolls = ['auto', 'scroll'].includes(getComputedStyle(m).overflowX);
        out.push([Math.round(right - box.left), m.scrollWidth, m.clientWidth,
                  scrolls, (m.textContent || '').trim().slice(0, 40)]);
    }
    return [document.documentElement.scrollWidth, window.innerWidth, out];
})()"""


@pytest.mark.parametrize("width", [1280, 390])
def test_display_equations_fit_or_scroll(server, browser, width):
    """Every display equation is within its box, or its box scrolls sideways to
    all of it; the page itself never scrolls sideways."""
    base, site = server
    browser.call(
        "Emulation.setDeviceMetricsOverride",
        width=width,
        height=900,
        deviceScaleFactor=1,
        mobile=width < 500,
    )
    try:
        cut, sideways, measured = [], [], 0
        for path in sorted(site.glob("[0-9][0-9]_*.html")):
            assert open_page(browser, base + path.name) == []
            page_width, window, maths = browser.js(FIT)
            if page_width > window:
                sideways.append(f"{path.name}: page {page_width} px > {window} px")
            for content, scroll, client, scrolls, text in maths:
                measured += 1
                if content <= client + 1:
                    continue  # fits
                if not scrolls or scroll + 1 < content:
                    cut.append(f"{path.name}: {content} px in {client} px: {text}")
        assert measured > 20
        assert cut == [] and sideways == []
    finally:
        browser.call("Emulation.clearDeviceMetricsOverride")
