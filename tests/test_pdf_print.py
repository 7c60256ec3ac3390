"""The printed book: every display equation fits the printed column, and inline
math sits on the text's baseline. Headless Chromium (Debian's ``chromium``) driven
through ``rlbook.course.pdf``. That a build prints the same bytes every time, on a
busy machine too, is tests/test_course_build_twice.py's check."""

import shutil

import pytest
from _book import book

from rlbook.course.pdf import (
    MATH_DONE,
    chromium,
    prepare_print,
    serve,
)

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="no chromium on PATH (Debian: apt-get install -y chromium; .ci/run does)",
)

#: each display equation's content and room (left, right, in CSS px) and its zoom:
#: an untagged one's ``mjx-math`` within its container, a tagged (full-width) one's
#: container within the ``div.math`` holding it (as ``FIT_MATH`` measures them)
MEASURE = """[...document.querySelectorAll('mjx-container[display="true"]')].map(c => {
    const tagged = c.getAttribute('width') === 'full';
    const content = tagged ? c : c.querySelector('mjx-math');
    const m = content.getBoundingClientRect();
    const box = (tagged ? c.parentElement : c).getBoundingClientRect();
    return [m.left, m.right, box.left, box.right, content.style.zoom];
})"""


@pytest.fixture(scope="module")
def site():
    return book()["out"] / "instructor"


def test_every_display_equation_fits_the_printed_column(site):
    """Laid out for print at the printed column's width, no display equation runs
    past its box; exactly the ones that would (chapters 3 and 6 have some) are
    scaled down, each to at least half its size."""
    pages = sorted(p.name for p in site.glob("[0-9][0-9]_*.html"))
    scaled, report = {}, {}
    with serve(site) as base, chromium(CHROMIUM) as tools:
        for page in pages:
            tools.call("Page.navigate", url=base + page)
            tools.wait_for("Page.loadEventFired")
            assert tools.js(MATH_DONE), page
            fitted = prepare_print(tools)  # leaves the window at the print width
            rows = tools.js(MEASURE)
            tools.call("Emulation.clearDeviceMetricsOverride")
            tools.call("Emulation.setEmulatedMedia", media="")
            over = [r for r in rows if r[1] > r[3] + 0.5 or r[0] < r[2] - 0.5]
            if over:
                report[page] = over
            zoomed = [i for i, r in enumerate(rows) if r[4]]
            assert zoomed == [f[0] for f in fitted], page
            assert all(0.5 <= f[3] < 1 and f[1] > f[2] for f in fitted), fitted
            scaled[page] = len(fitted)
    assert not report, f"display equations past the printed column: {report}"
    assert scaled["03_dynamic_programming.html"] >= 1
    assert scaled["06_policy_gradients.html"] >= 1


#: a paragraph of the page's own text style, "xnu x xnu n xnu u xnu" with the
#: single letters as inline math, typeset by the page's MathJax; the rectangles
#: (page coordinates) of the paragraph, its first "xnu" and each formula
PROBE = r"""(async () => {
    const p = document.createElement('p');
    p.innerHTML = 'xnu \\(x\\) xnu \\(n\\) xnu \\(u\\) xnu';
    p.style.cssText = 'background: #fff; color: #000; padding: 4px';
    document.querySelector('article p').before(p);
    await MathJax.typesetPromise([p]);
    p.scrollIntoView();
    await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));
    const rect = b => [b.left + scrollX, b.top + scrollY, b.right + scrollX,
                       b.bottom + scrollY];
    const text = document.createRange();
    text.setStart(p.firstChild, 0);
    text.setEnd(p.firstChild, 3);
    return [rect(p.getBoundingClientRect()), rect(text.getBoundingClientRect()),
            ...[...p.querySelectorAll('mjx-math')].map(
                m => rect(m.getBoundingClientRect()))];
})()"""


def test_inline_math_sits_on_the_text_baseline_at_1x(site):
    """At 1x, the lowest dark pixel row of the letters x, n, u set as inline math
    is the same row as that of the same letters in the text around them."""
    import base64
    import io

    import numpy as np
    from PIL import Image

    page = "03_dynamic_programming.html"
    with serve(site) as base, chromium(CHROMIUM) as tools:
        tools.call(
            "Emulation.setDeviceMetricsOverride",
            width=1280,
            height=900,
            deviceScaleFactor=1,
            mobile=False,
        )
        tools.call("Page.navigate", url=base + page)
        tools.wait_for("Page.loadEventFired")
        assert tools.js(MATH_DONE)
        para, *boxes = tools.js(PROBE)
        x0, y0, x1, y1 = para
        shot = tools.call(
            "Page.captureScreenshot",
            format="png",
            clip={"x": x0, "y": y0, "width": x1 - x0, "height": y1 - y0, "scale": 1},
        )
    pixels = np.asarray(
        Image.open(io.BytesIO(base64.b64decode(shot["data"]))).convert("L")
    )

    def lowest_ink(box):
        left, top, right, bottom = (int(v) for v in box)
        region = pixels[
            top - int(y0) : bottom - int(y0) + 1, left - int(x0) : right - int(x0) + 1
        ]
        return int(np.nonzero((region < 128).any(axis=1))[0].max()) + top

    text, *math = (lowest_ink(b) for b in boxes)
    assert len(math) == 3 and math == [text] * 3, (text, math)
