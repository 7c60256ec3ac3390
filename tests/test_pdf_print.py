"""The printed book: every display equation fits the printed column (as the build
measured the layout it printed), and inline math sits on the text's baseline.
Headless Chromium (Debian's ``chromium``) driven through ``rlbook.course.pdf``.
That a build prints the same bytes every time, on a busy machine too, is
tests/test_course_build_twice.py's check."""

import shutil

import pytest
from _book import book

from rlbook.course.pdf import MATH_DONE, chromium, serve
from rlbook.course.site import PDF_NAMES

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="no chromium on PATH (Debian: apt-get install -y chromium; .ci/run does)",
)


@pytest.fixture(scope="module")
def site():
    return book()["out"] / "instructor"


@pytest.mark.parametrize("edition", sorted(PDF_NAMES))
def test_every_display_equation_fits_the_printed_column(edition):
    """In the layout each PDF is printed from (measured by the build just before
    printing), no display equation runs past its box; exactly the ones that would
    (chapters 3 and 6 have some) are scaled down, each to at least half its size.
    """
    layout = book()["print_layout"][PDF_NAMES[edition]]
    rows, fitted = layout["equations"], layout["fitted"]
    # as many as the edition's chapter pages have display-math blocks
    pages = (book()["out"] / edition).glob("[0-9][0-9]_*.html")
    blocks = sum(p.read_text("utf-8").count('<div class="math ') for p in pages)
    assert len(rows) == blocks > 0
    assert "" not in {r[0] for r in rows}  # each one's chapter is known
    over = [r for r in rows if r[2] > r[4] + 0.5 or r[1] < r[3] - 0.5]
    assert not over, f"display equations past the printed column: {over}"
    zoomed = [i for i, r in enumerate(rows) if r[5]]
    assert zoomed == [f[0] for f in fitted]
    assert all(0.5 <= f[3] < 1 and f[1] > f[2] for f in fitted), fitted
    scaled = {rows[f[0]][0] for f in fitted}
    assert "document-03_dynamic_programming" in scaled, sorted(scaled)
    assert "document-06_policy_gradients" in scaled, sorted(scaled)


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


def _viewport(tools, width, height):
    """A ``width`` x ``height`` window at 1x."""
    tools.call(
        "Emulation.setDeviceMetricsOverride",
        width=width,
        height=height,
        deviceScaleFactor=1,
        mobile=False,
    )


def test_inline_math_sits_on_the_text_baseline_at_1x(site):
    """At 1x, the lowest dark pixel row of the letters x, n, u set as inline math
    is the same row as that of the same letters in the text around them."""
    import base64
    import io

    import numpy as np
    from PIL import Image

    page = "03_dynamic_programming.html"
    with serve(site) as base, chromium(CHROMIUM) as tools:
        _viewport(tools, 1280, 900)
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


#: math like the chapters': inline, display, a tag, AMS macros, text with an escape
SAMPLE_MATH = r"""<p>With \(\gamma \in [0, 1)\), \(\pi_\theta(a \mid s)\) and
\(\text{log\_std}\), the return is \(G_t = \sum_{k \ge 0} \gamma^k R_{t+k+1}\).</p>
<div class="math">\[\lVert \hat q - q_* \rVert_\infty \le \tfrac{\gamma}{1 - \gamma}
\max_s \mathbb{E}\bigl[\delta_t \mid S_t = s\bigr] \xrightarrow{k \to \infty} 0
\tag{3.1}\]</div>
<div class="math">\[\nabla_\theta J(\theta) = \mathbb{E}_{\pi}\Bigl[\underbrace{
\nabla_\theta \log \pi_\theta(A \mid S)}_{\text{score}}\, \hat A\Bigr],
\quad \mathcal{L} = \operatorname{clip}(\rho, 1 - \epsilon, 1 + \epsilon)\]</div>"""


def test_the_print_settings_typeset_the_same_pixels(site, tmp_path):
    """The printed page's MathJax settings (no menu, no assistive MathML) draw
    every pixel of the math as the pages' settings do; only the hidden MathML for
    screen readers is gone."""
    import json

    from rlbook.course.site import PRINT_MATHJAX, SITE_MATHJAX

    (tmp_path / "_static").symlink_to(site / "_static")
    for name, settings in (("site", SITE_MATHJAX), ("print", PRINT_MATHJAX)):
        (tmp_path / f"{name}.html").write_text(
            f"<html><head><script>window.MathJax = {json.dumps(settings)}</script>"
            '<script defer src="_static/mathjax/tex-chtml-full.js"></script>'
            f"</head><body>{SAMPLE_MATH}</body></html>",
            encoding="utf-8",
        )
    shots, hidden = {}, {}
    with serve(tmp_path) as base, chromium(CHROMIUM) as tools:
        _viewport(tools, 760, 400)
        for name in ("site", "print"):
            tools.call("Page.navigate", url=base + f"{name}.html")
            tools.wait_for("Page.loadEventFired")
            tools.events.clear()
            assert tools.js(MATH_DONE)
            hidden[name] = tools.js(
                "[document.querySelectorAll('mjx-container').length,"
                " document.querySelectorAll('mjx-assistive-mml').length]"
            )
            shots[name] = tools.call("Page.captureScreenshot", format="png")["data"]
    assert hidden["site"] == [6, 6] and hidden["print"] == [6, 0], hidden
    assert shots["site"] == shots["print"]
