"""A whole-book PDF: Sphinx's single-page build printed by headless Chromium.

:func:`print_pdf` serves a built site from 127.0.0.1, opens one page in Debian's
``chromium`` over the DevTools protocol (``websocket-client``), waits until MathJax
has typeset every equation, lays the page out as it will be printed
(:func:`prepare_print`: print media, every ``<details>`` unfolded, the window as
wide as the printed column, display equations wider than it scaled down) and,
once that layout has settled and with the page's scripts stopped, prints it to
A4. The dates Chromium writes into the file are replaced by a fixed one.

Two prints of the same page are the same bytes, also on a busy machine. They were
not when the page was laid out in the 1200 px window and Chromium had to lay it
out again at the page's width inside ``Page.printToPDF``: on the whole book, under
load, now and then one inline-code span sat 26/64 px off its line's baseline
(the only difference between the files). Laying the page out at the print width
and settling it beforehand made that rarer, not rare enough: one span of
monospace text (inline code or a code cell's line) still moved to a whole pixel,
up to 38/64 px, in 4 of 24 prints of the whole instructor book (idle and busy),
while ten prints from one loaded page were all the same. What moved was the
page's layout history (MathJax, the unfolding, the scaling, fonts arriving), so
the layout is now thrown away and made again from scratch (:data:`RELAYOUT`) once
everything has settled: 21 of 21 prints were then the same bytes, on a machine
with a load average of 10 on its 2 cores.
"""

from __future__ import annotations

import base64
import functools
import http.server
import json
import re
import shutil
import subprocess
import tempfile
import threading
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = [
    "EQUATIONS",
    "FIT_MATH",
    "MATH_DONE",
    "RELAYOUT",
    "DevTools",
    "chromium",
    "find_chromium",
    "prepare_print",
    "print_pdf",
    "serve",
]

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
_FIXED_DATE = b"D:20000101000000+00'00'"
#: A4 with 0.6 in margins on every side, in inches (:func:`print_pdf`)
PAPER = {"width": 8.27, "height": 11.69, "margin": 0.6}
#: the printed column's width in CSS pixels (96 per inch), rounded down: the
#: width at which :data:`FIT_MATH` measures the equations
PRINT_WIDTH = int((PAPER["width"] - 2 * PAPER["margin"]) * 96)
#: Resolves when MathJax 3 has typeset the page (at once on a page without it).
MATH_DONE = """(async () => {
    if (!document.querySelector('script[src*="mathjax/"]')) {
        await document.fonts.ready;
        return true;
    }
    const start = Date.now();
    while (!(window.MathJax && MathJax.startup && MathJax.startup.promise)) {
        if (Date.now() - start > 60000) return false;
        await new Promise(r => setTimeout(r, 50));
    }
    await MathJax.startup.promise;
    await document.fonts.ready;
    return true;
})()"""


#: Replaces every ``<details>`` by a plain block of its content (no summary), so
#: that what it folds is printed whatever the browser does with closed blocks, and
#: unlinks the links to the site's other files.
UNFOLD = """document.querySelectorAll('details').forEach(d => {
    const block = document.createElement('div');
    block.className = d.className + ' rlbook-unfolded';
    [...d.childNodes].forEach(n => { if (n.nodeName !== 'SUMMARY') block.append(n); });
    d.replaceWith(block);
});
// a link to another file of the site means nothing in a PDF (and would carry the
// local server's address): keep its text, drop the link; links within the page stay
document.querySelectorAll('a[href]').forEach(a => {
    const url = new URL(a.href, location.href);
    if (url.origin === location.origin && url.pathname !== location.pathname) {
        a.removeAttribute('href');
    }
})"""


#: Resolves once the layout has stopped changing: fonts loaded, images decoded,
#: two animation frames drawn, the page height the same twice in a row.
SETTLE = """(async () => {
    let height = -1;
    for (let i = 0; i < 50 && height !== document.body.scrollHeight; i++) {
        height = document.body.scrollHeight;
        await document.fonts.ready;
        await Promise.all([...document.images].map(im => im.decode().catch(() => 0)));
        await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));
        await new Promise(r => setTimeout(r, 200));
    }
    return height;
})()"""


#: Throws the page's layout away and makes it again in one pass (the root element
#: taken out of the layout and put back), so that what is printed does not depend on
#: the order in which the page was laid out before; returns the new page height.
RELAYOUT = """(() => {
    const root = document.documentElement;
    root.style.display = 'none';
    void root.offsetHeight;
    root.style.display = '';
    return root.offsetHeight;
})()"""


#: Scales down every display equation wider than its room with CSS ``zoom``, by
#: the ratio of the two widths rounded down to 1/1000; the others are left alone.
#: An untagged equation's ``mjx-math`` is measured against its box (less a Sphinx
#: equation number beside it) and zoomed; an equation with a ``\tag`` is a
#: full-width ``mjx-container`` whose MathJax-set ``min-width`` (the equation and its
#: label) may overflow the ``div.math`` holding it, so that container is measured
#: against the ``div.math`` and zoomed. Measures the page as it is laid out when it
#: runs (:func:`prepare_print` sets the print width first); its value lists
#: ``[index, content width, room, zoom]`` of the scaled ones.
FIT_MATH = """(() => {
    const fitted = [];
    document.querySelectorAll('mjx-container[display="true"]').forEach((c, i) => {
        const math = c.querySelector('mjx-math');
        if (!math) return;
        const tagged = c.getAttribute('width') === 'full';
        const target = tagged ? c : math;
        target.style.zoom = '';
        const box = tagged ? c.parentElement : c;
        const number = c.parentElement.querySelector(':scope > .eqno');
        const aside = number ? number.getBoundingClientRect().width : 0;
        const room = box.clientWidth - aside;
        const need = target.getBoundingClientRect().width;
        if (need > room) {
            const zoom = Math.floor(room / need * 1000) / 1000;
            target.style.zoom = String(zoom);
            fitted.push([i, Math.ceil(need), Math.floor(room), zoom]);
        }
    });
    return fitted;
})()"""


#: Every display equation of the page as it is laid out when this runs, in page
#: order: ``[document, content left, content right, room left, room right, zoom]``
#: (CSS px; ``zoom`` is what :data:`FIT_MATH` set, ``""`` for none). ``document``
#: is the id of the last ``span#document-...`` before it, which Sphinx's single-page
#: build puts at the start of each chapter (``""`` before the first); the content
#: and its room are what :data:`FIT_MATH` compares, so ``content right > room right``
#: is an equation that runs past its column.
EQUATIONS = """(() => {
    let doc = '';
    const rows = [];
    const found = 'span[id^="document-"], mjx-container[display="true"]';
    document.querySelectorAll(found).forEach(e => {
        if (e.tagName === 'SPAN') { doc = e.id; return; }
        const tagged = e.getAttribute('width') === 'full';
        const content = tagged ? e : e.querySelector('mjx-math') || e;
        const m = content.getBoundingClientRect();
        const box = (tagged ? e.parentElement : e).getBoundingClientRect();
        rows.push([doc, m.left, m.right, box.left, box.right, content.style.zoom]);
    });
    return rows;
})()"""


#: :class:`DevTools`'s connection. ``skip_utf8_validation``: websocket-client
#: otherwise checks every received byte in Python before it decodes the text, which
#: checks it again: 4-5 s of CPU for the base64 of one whole-book PDF
#: (``benchmarks/bench_devtools.py``). A reply that is not UTF-8 still raises, in
#: the decoding.
_WS_OPTIONS = {"timeout": 120, "suppress_origin": True, "skip_utf8_validation": True}


def find_chromium() -> str | None:
    """The path of ``chromium`` (or ``chromium-browser``), or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


class DevTools:
    """A minimal DevTools-protocol client for one page target."""

    def __init__(self, ws_url: str) -> None:
        import websocket

        self.ws = websocket.create_connection(ws_url, **_WS_OPTIONS)
        self.next_id, self.events = 0, []

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        """Send one command; return its result (events meanwhile are kept)."""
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

    def wait_for(self, method: str, timeout: float = 60) -> None:
        """Wait until the event ``method`` has arrived (or had already)."""
        if any(e.get("method") == method for e in self.events):
            return
        deadline = time.monotonic() + timeout
        try:
            while time.monotonic() < deadline:
                self.ws.settimeout(max(0.1, deadline - time.monotonic()))
                event = json.loads(self.ws.recv())
                self.events.append(event)
                # only the new one: loading the book brings a thousand events and more
                if event.get("method") == method:
                    return
        finally:
            self.ws.settimeout(120)
        raise TimeoutError(method)

    def js(self, expression: str) -> Any:
        """Evaluate ``expression`` in the page (awaiting a promise); its value."""
        res = self.call(
            "Runtime.evaluate",
            expression=expression,
            returnByValue=True,
            awaitPromise=True,
        )
        if "exceptionDetails" in res:
            raise RuntimeError(f"{expression}: {res['exceptionDetails']}")
        return res["result"].get("value")


@contextmanager
def serve(folder: Path) -> Iterator[str]:
    """Serve ``folder`` on 127.0.0.1; yields the base URL."""
    handler = functools.partial(
        type(
            "Quiet",
            (http.server.SimpleHTTPRequestHandler,),
            {"log_message": lambda *a: None},
        ),
        directory=str(folder),
    )
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    finally:
        httpd.shutdown()
        httpd.server_close()


@contextmanager
def chromium(path: str | None = None) -> Iterator[DevTools]:
    """A headless Chromium with a fresh profile; yields a client of its page."""
    path = path or find_chromium()
    if path is None:
        raise RuntimeError("no chromium on PATH (Debian: apt-get install -y chromium)")
    profile = Path(tempfile.mkdtemp(prefix="rlbook-chromium-"))
    proc = subprocess.Popen(
        [path, *FLAGS, f"--user-data-dir={profile}", "about:blank"],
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
        for domain in ("Network", "Page", "Runtime"):
            tools.call(f"{domain}.enable")
        try:
            yield tools
        finally:
            tools.ws.close()
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        shutil.rmtree(profile, ignore_errors=True)


def _fixed_dates(pdf: bytes) -> bytes:
    """``pdf`` with its creation and modification dates replaced by a fixed date
    of the same length (the cross-reference offsets stay right)."""

    def fix(m: re.Match[bytes]) -> bytes:
        date = m.group(2)
        return m.group(1) + (_FIXED_DATE + b" " * len(date))[: len(date)] + b")"

    return re.sub(rb"(/(?:CreationDate|ModDate) ?\()([^)]*)\)", fix, pdf)


def _print_view(tools: DevTools) -> None:
    """Print media and a window as wide as the printed column (:data:`PRINT_WIDTH`)."""
    tools.call("Emulation.setEmulatedMedia", media="print")
    tools.call(
        "Emulation.setDeviceMetricsOverride",
        width=PRINT_WIDTH,
        height=900,
        deviceScaleFactor=1,
        mobile=False,
    )


def prepare_print(tools: DevTools) -> list[list[float]]:
    """Lay the page open in ``tools`` out as it will be printed: print media,
    every ``<details>`` unfolded (:data:`UNFOLD`), the window as wide as the
    printed column (:data:`PRINT_WIDTH`; it stays so), the wide equations scaled
    to that column (:data:`FIT_MATH`), and every font and image the layout needs
    loaded (:data:`SETTLE`, before and after the scaling), and the layout made again
    from scratch (:data:`RELAYOUT`) and settled once more.

    Returns
    -------
    list of list
        :data:`FIT_MATH`'s value: the equations scaled down.
    """
    tools.call("Emulation.setEmulatedMedia", media="print")
    tools.js(UNFOLD)
    _print_view(tools)
    tools.js(SETTLE)
    fitted = tools.js(FIT_MATH)
    tools.js(SETTLE)
    tools.js(RELAYOUT)
    tools.js(SETTLE)
    return fitted


def print_pdf(
    site: Path, page: str, target: Path, timeout: float = 600
) -> dict[str, Any]:
    """Print ``site/page`` to the PDF ``target`` (A4, backgrounds, every
    ``<details>`` unfolded, after MathJax has finished).

    Returns
    -------
    dict
        ``{"pdf": target, "fitted": ..., "equations": ...}``: how the printed
        layout holds its display equations, read just before printing:
        :func:`prepare_print`'s value (the ones scaled down) and
        :data:`EQUATIONS`'s (every one, with its chapter and its room).

    Raises
    ------
    RuntimeError
        If there is no chromium, or MathJax does not start.
    """
    inches, margin = PAPER["width"], PAPER["margin"]
    with serve(site) as base, chromium() as tools:
        # the page is laid out for print from its first layout on (then unfolding
        # and fitting change little of it: a fifth less work than from 1200 px)
        _print_view(tools)
        tools.call("Page.navigate", url=base + page)
        tools.wait_for("Page.loadEventFired", timeout=timeout)
        if not tools.js(MATH_DONE):
            raise RuntimeError(f"MathJax did not start on {page}")
        fitted = prepare_print(tools)
        equations = tools.js(EQUATIONS)  # reads the layout, changes nothing
        # nothing may change the page while it is printed
        tools.call("Emulation.setScriptExecutionDisabled", value=True)
        result = tools.call(
            "Page.printToPDF",
            printBackground=True,
            paperWidth=inches,
            paperHeight=PAPER["height"],
            marginTop=margin,
            marginBottom=margin,
            marginLeft=margin,
            marginRight=margin,
            displayHeaderFooter=False,
            generateDocumentOutline=True,
            generateTaggedPDF=False,  # its node ids change from run to run
        )
    pdf = _fixed_dates(base64.b64decode(result["data"]))
    if b"127.0.0.1" in pdf:
        raise RuntimeError(f"the PDF of {page} holds the local server's address")
    target.write_bytes(pdf)
    return {"pdf": target, "fitted": fitted, "equations": equations}
