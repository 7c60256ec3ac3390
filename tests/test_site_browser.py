"""The student book in headless Chromium (Debian's ``chromium``), served from
127.0.0.1: every page loads with no failed request and no request elsewhere, math
is typeset by the local MathJax 3, every display equation fits its column or
scrolls inside its own box at 1280 and 390 px, and a one-slider explorer's frame
changes when its slider moves. Driven over the DevTools protocol
(``websocket-client``, through ``rlbook.course.pdf``)."""

import shutil
import time

import pytest
from _book import book

from rlbook.course.pdf import MATH_DONE, chromium, serve

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="no chromium on PATH (Debian: apt-get install -y chromium; .ci/run does)",
)


@pytest.fixture(scope="module")
def server():
    site = book()["out"] / "student"
    with serve(site) as url:
        yield url, site


@pytest.fixture(scope="module")
def browser():
    with chromium(CHROMIUM) as tools:
        yield tools


def open_page(tools, url):
    """Load ``url``, wait until MathJax has finished; return the failed requests."""
    tools.events.clear()
    tools.call("Page.navigate", url=url)
    tools.wait_for("Page.loadEventFired")
    assert tools.js(MATH_DONE), f"MathJax did not start on {url}"
    return failed_requests(tools, url)


def failed_requests(tools, url):
    """The requests of the page at ``url`` that failed or left its origin (read
    from the DevTools events since the page was opened)."""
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
        # Sphinx's math elements, each typeset by MathJax 3 into an mjx-container
        source = "[...document.querySelectorAll('.math.notranslate')]"
        math = browser.js(f"{source}.length")
        typeset = browser.js(
            f"{source}.filter(m => m.querySelector('mjx-container')).length"
        )
        errors = browser.js("document.querySelectorAll('mjx-merror').length")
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
        for (const e of m.querySelectorAll('mjx-math, mjx-math *')) {
            const r = e.getBoundingClientRect();
            if (r.width > 0) right = Math.max(right, r.right);
        }
        const content = Math.round(right - box.left);
        // the box itself or the container inside it may be the one that scrolls
        const scrolls = [m, ...m.querySelectorAll('mjx-container')].some(e =>
            ['auto', 'scroll'].includes(getComputedStyle(e).overflowX)
            && e.scrollWidth + 1
                >= content - (e.getBoundingClientRect().left - box.left));
        out.push([content, m.clientWidth, scrolls, (m.textContent || '').slice(0, 40)]);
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
        for name in ["index.html"] + sorted(p.name for p in site.glob("[0-9]*.html")):
            assert open_page(browser, base + name) == []
            page_width, window, maths = browser.js(FIT)
            if page_width > window:
                sideways.append(f"{name}: page {page_width} px > {window} px")
            for content, client, scrolls, text in maths:
                measured += 1
                if content > client + 1 and not scrolls:
                    cut.append(f"{name}: {content} px in {client} px: {text}")
        assert measured > 20
        assert cut == [] and sideways == []
    finally:
        browser.call("Emulation.clearDeviceMetricsOverride")


def test_search_summaries_show_no_raw_tex_or_theme_text(server, browser):
    base, _ = server
    assert open_page(browser, base + "search.html?q=bellman") == []
    deadline = time.monotonic() + 60
    summaries = []
    while time.monotonic() < deadline:
        summaries = browser.js(
            "[...document.querySelectorAll('#search-results li .context')]"
            ".map(p => p.textContent)"
        )
        done = browser.js("!!document.querySelector('#search-results .search-summary')")
        if done and summaries:
            break
        time.sleep(0.3)
    assert summaries, "no search results for 'bellman'"
    text = " ".join(summaries)
    assert "\\(" not in text and "\\[" not in text and "\\gamma" not in text
    assert "Light" not in text and "System Settings" not in text


def test_outline_fits_at_1280_px(server, browser):
    """No chapter's right-hand outline runs off its column at 1280 px."""
    base, site = server
    browser.call(
        "Emulation.setDeviceMetricsOverride",
        width=1280,
        height=900,
        deviceScaleFactor=1,
        mobile=False,
    )
    try:
        wide = []
        for path in sorted(site.glob("[0-9][0-9]_*.html")):
            assert open_page(browser, base + path.name) == []
            box = browser.js(
                "(() => { const t = document.querySelector('.bd-sidebar-secondary');"
                " return t ? [t.scrollWidth, t.clientWidth] : [0, 0]; })()"
            )
            if box[0] > box[1] + 1:
                wide.append(f"{path.name}: {box[0]} px in {box[1]} px")
        assert wide == []
    finally:
        browser.call("Emulation.clearDeviceMetricsOverride")
