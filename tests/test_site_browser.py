"""The student book in headless Chromium (Debian's ``chromium``), served from
127.0.0.1: every page loads with no failed request and no request elsewhere, math
is typeset by the local MathJax 3, every display equation fits its column or
scrolls inside its own box at 1280 and 390 px, and a one-slider explorer's frame
changes when its slider moves. Driven over the DevTools protocol
(``websocket-client``, through ``rlbook.course.pdf``).

Every page is loaded once at each width (:func:`visits`) and each test reads what
it checks from those visits: one load serves the offline, math, fit, outline and
explorer checks of that page at that width."""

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


def _in_flight(events) -> set:
    """The ids of the requests begun and not yet finished or failed."""
    begun, ended = set(), set()
    for e in events:
        if e.get("method") == "Network.requestWillBeSent":
            begun.add(e["params"]["requestId"])
        elif e.get("method") in ("Network.loadingFinished", "Network.loadingFailed"):
            ended.add(e["params"]["requestId"])
    return begun - ended


def failed_requests(tools, url):
    """The requests of the page at ``url`` that failed or left its origin (read
    from the DevTools events since the page was opened), once every request the
    page has begun has finished or failed (at most 10 s; a request still in flight
    then is reported)."""
    deadline = time.monotonic() + 10
    while True:
        time.sleep(0.05)
        tools.js("1")  # collect the events that arrived meanwhile
        pending = _in_flight(tools.events)
        if not pending or time.monotonic() > deadline:
            break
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
    failed += [
        f"still loading after 10 s: {requests.get(i, i)}" for i in sorted(pending)
    ]
    return failed


MATH = """(() => {
    // Sphinx's math elements, each typeset by MathJax 3 into an mjx-container
    const math = [...document.querySelectorAll('.math.notranslate')];
    return [math.length, math.filter(m => m.querySelector('mjx-container')).length,
            document.querySelectorAll('mjx-merror').length, document.title];
})()"""
OUTLINE = """(() => { const t = document.querySelector('.bd-sidebar-secondary');
    return t ? [t.scrollWidth, t.clientWidth] : [0, 0]; })()"""
EXPLORER = """(() => {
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
MOVE_SLIDER = """(() => {
    const s = document.querySelector('.rlbook-explorer input[type=range]');
    s.value = String((Number(s.value) + 3) % (Number(s.max) + 1));
    s.dispatchEvent(new Event('input', {bubbles: true}));
})()"""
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


WIDTHS = (1280, 390)


def visit(tools, url, explorer):
    """One page at the current width: its failed requests, math, fit and outline
    measurements and, if ``explorer``, its one-slider explorer's state before and
    after the slider moves (last, since that changes the page)."""
    tools.events.clear()
    tools.call("Page.navigate", url=url)
    tools.wait_for("Page.loadEventFired")
    seen = {"math_started": tools.js(MATH_DONE)}
    seen["failed"] = failed_requests(tools, url)
    seen["math"] = tools.js(MATH)
    seen["fit"] = tools.js(FIT)
    seen["outline"] = tools.js(OUTLINE)
    if explorer:
        before = tools.js(EXPLORER)
        tools.js(MOVE_SLIDER)
        seen["explorer"] = (before, tools.js(EXPLORER))
    return seen


@pytest.fixture(scope="module")
def visits(server, browser):
    """``{width: {page name: visit(...)}}``: the front page and every chapter page,
    each loaded once at 1280 px and once at 390 px."""
    base, site = server
    names = ["index.html"] + sorted(p.name for p in site.glob("[0-9][0-9]_*.html"))
    explorers = {
        n for n in names if "data-values=" in (site / n).read_text(encoding="utf-8")
    }
    seen = {}
    for width in WIDTHS:
        browser.call(
            "Emulation.setDeviceMetricsOverride",
            width=width,
            height=900,
            deviceScaleFactor=1,
            mobile=width < 500,
        )
        try:
            seen[width] = {
                n: visit(browser, base + n, n in explorers and width == WIDTHS[0])
                for n in names
            }
        finally:
            browser.call("Emulation.clearDeviceMetricsOverride")
    return seen


def test_the_visits_cover_every_page(server, visits):
    _, site = server
    names = ["index.html"] + sorted(p.name for p in site.glob("[0-9]*.html"))
    for width in WIDTHS:
        assert sorted(visits[width]) == sorted(names), width


@pytest.mark.parametrize("width", WIDTHS)
def test_every_student_page_loads_offline_with_math_typeset(visits, width):
    report = visits[width]
    assert {n: r["math_started"] for n, r in report.items()} == dict.fromkeys(
        report, True
    ), "MathJax did not start"
    assert {n: r["failed"] for n, r in report.items() if r["failed"]} == {}
    for name, r in report.items():
        math, typeset, errors, title = r["math"]
        assert "rlbook" in title, name
        if name != "index.html":
            assert math > 0 and typeset == math, (name, math, typeset)
            assert errors == 0, (name, errors)


def test_one_slider_explorer_changes_frame(visits):
    report = visits[WIDTHS[0]]
    pages = [n for n, r in report.items() if "explorer" in r]
    assert pages, (
        "no one-slider explorer in the student book: the chapters were executed "
        "before explorers carried their recipe (re-execute them)"
    )
    for name in pages:
        assert report[name]["failed"] == []
        before, after = report[name]["explorer"]
        assert before[0] == after[0] == 1, name  # one frame shown at a time
        assert before[3] > 0 and after[3] > 0, name  # the images decoded
        assert before[2] != after[2], name  # another frame
        assert before[4] != after[4] and before[5] != after[5], name


@pytest.mark.parametrize("width", WIDTHS)
def test_display_equations_fit_or_scroll(visits, width):
    """Every display equation is within its box, or its box scrolls sideways to
    all of it; the page itself never scrolls sideways."""
    cut, sideways, measured = [], [], 0
    for name, r in visits[width].items():
        assert r["failed"] == [], name
        page_width, window, maths = r["fit"]
        if page_width > window:
            sideways.append(f"{name}: page {page_width} px > {window} px")
        for content, client, scrolls, text in maths:
            measured += 1
            if content > client + 1 and not scrolls:
                cut.append(f"{name}: {content} px in {client} px: {text}")
    assert measured > 20
    assert cut == [] and sideways == []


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


def test_outline_fits_at_1280_px(visits):
    """No chapter's right-hand outline runs off its column at 1280 px."""
    wide = []
    for name, r in visits[1280].items():
        if name == "index.html":
            continue
        assert r["failed"] == [], name
        box = r["outline"]
        if box[0] > box[1] + 1:
            wide.append(f"{name}: {box[0]} px in {box[1]} px")
    assert wide == []
