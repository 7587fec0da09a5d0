"""The course site in Chromium, opened from disk (``make test-browser``).

Builds both editions with ``python -m uanb book`` (from the executed notebooks in ``runs/``;
the quick reproduction runs first when there are none), then opens every page from
``file://`` with every http(s) request aborted and recorded, and asserts: no request left the
disk, no console error or uncaught exception, every image loaded, the math rendered (notebook
01's ECE equation has become a MathJax SVG), and the student edition shows no solution text (the
``# uanb-solution`` sentinel) while the instructor edition holds it folded. Screenshots of the
landing page and of notebook 01 go to ``runs/browser/``.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from uanb.repro import book
from uanb.repro.coursework import SENTINEL

pytestmark = pytest.mark.browser

REPO = Path(__file__).resolve().parents[1]
SCREENSHOTS = REPO / "runs" / "browser"
ECE_TEX = r"\mathrm{ECE} = \sum_{m=1}^{M}"



@pytest.fixture(scope="module")
def sites():
    out = {}
    for edition in book.EDITIONS:
        args = ["--student"] if edition == "student" else []
        proc = subprocess.run([sys.executable, "-m", "uanb", "book", *args], cwd=REPO, capture_output=True,
                              text=True, check=False)
        assert proc.returncode == 0, f"make book ({edition}) failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
        print(proc.stdout.strip().splitlines()[-2])
        out[edition] = book.output_dir(edition, REPO)
    return out




def _pages(site: Path) -> list[Path]:
    return [site / "index.html", *(site / "notebooks" / f"{Path(n).stem}.html" for n in book.notebook_names())]


def _visit_all(browser, site: Path, screenshots: str | None = None) -> dict[str, str]:
    """Open every page; assert what the module docstring says; returns {page: visible text}."""
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    remote: list[str] = []
    context.route(re.compile(r"^https?://"), lambda route: (remote.append(route.request.url), route.abort()))
    page = context.new_page()
    problems: list[str] = []
    page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(f"uncaught: {e}"))
    texts = {}
    for path in _pages(site):
        assert path.is_file(), f"{path} was not built"
        problems.clear()
        page.goto(path.as_uri(), wait_until="load")
        page.wait_for_function("!window.MathJax || !MathJax.startup || MathJax.startup.promise", timeout=30_000)
        page.evaluate("window.MathJax && MathJax.startup ? MathJax.startup.promise : null")
        broken = page.evaluate("Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0))"
                               ".map(i => i.getAttribute('src'))")
        assert not broken, f"{path.name}: images that did not load: {broken[:5]}"
        unrendered = page.evaluate("Array.from(document.querySelectorAll('div.math, span.math'))"
                                   ".filter(e => !e.querySelector('mjx-container')).length")
        assert unrendered == 0, f"{path.name}: {unrendered} equations MathJax did not render"
        assert not problems, f"{path.name}: {problems}"
        texts[path.name] = page.inner_text("body")
    assert not remote, f"the site asked the network for {remote[:5]}"
    if screenshots:
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        page.goto((site / "index.html").as_uri(), wait_until="load")
        page.screenshot(path=str(SCREENSHOTS / f"book-{screenshots}-index.png"))
        page.goto((site / "notebooks" / "01_calibration_and_ece.html").as_uri(), wait_until="load")
        page.evaluate("MathJax.startup.promise")
        page.locator("div.math").filter(has=page.locator("mjx-container")).nth(2).scroll_into_view_if_needed()
        page.screenshot(path=str(SCREENSHOTS / f"book-{screenshots}-01.png"))
    context.close()
    return texts


def test_the_instructor_site_works_from_disk_and_renders_the_ece_equation(sites, browser):
    site = sites["instructor"]
    html = (site / "notebooks" / "01_calibration_and_ece.html").read_text(encoding="utf-8")
    blocks = re.findall(r'<div class="math notranslate nohighlight">(.*?)</div>', html, re.S)
    index = next((i for i, b in enumerate(blocks) if ECE_TEX in b.replace("\\,", "")), None)
    assert index is not None, "notebook 01's page lost the ECE equation"
    texts = _visit_all(browser, site, screenshots="instructor")
    assert "Table I" in texts["index.html"] and "make reproduce" in texts["index.html"]
    context = browser.new_context()
    page = context.new_page()
    page.goto((site / "notebooks" / "01_calibration_and_ece.html").as_uri(), wait_until="load")
    page.evaluate("MathJax.startup.promise")
    assert page.locator("div.math").nth(index).locator("mjx-container[jax='SVG'] > svg").count() == 1
    context.close()
    assert any(SENTINEL in (site / "notebooks" / f"{Path(n).stem}.html").read_text(encoding="utf-8")
               for n in book.notebook_names()), "the instructor edition should hold the (folded) solutions"


def test_the_student_site_works_from_disk_and_holds_no_solution(sites, browser):
    site = sites["student"]
    texts = _visit_all(browser, site, screenshots="student")
    leaked = [name for name, text in texts.items() if SENTINEL in text]
    assert not leaked, f"solution text on the student pages {leaked}"
    files = [p for p in site.rglob("*") if p.suffix in (".html", ".ipynb", ".txt", ".js") and p.is_file()]
    assert not [p for p in files if SENTINEL in p.read_text(encoding="utf-8", errors="replace")]
