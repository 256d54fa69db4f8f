"""The built report in a real browser (headless Chromium, network off).

Checks the session's quick report (fixture ``quick_report`` of ``conftest.py``, built with the
build cache, so it re-executes only the notebooks that changed), and also ``report/build`` when
a full build exists; opens every page with Playwright driving Debian's Chromium, and checks:
no console error and no page error, no request leaves ``file://``, every image loads, the
math is typeset (MathJax 3 finished, at least one formula, no MathJax error), and every
internal link resolves to an existing page and anchor. A screenshot of the front page is
saved as ``screenshots/index.png`` inside each checked build.

Needs ``/usr/bin/chromium`` (Debian package ``chromium``; ``.ci/run`` installs it) and the
Python package ``playwright`` (in environment.txt; no browser download is used).
"""

import shutil
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

from repro_core.paths import ROOT

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]

if not Path(CHROMIUM).exists():
    pytest.skip("headless browser test needs Chromium: install the Debian package 'chromium' "
                "(apt-get install chromium); .ci/run does this", allow_module_level=True)
playwright = pytest.importorskip("playwright.sync_api", reason="Python package 'playwright' missing (environment.txt)")


@pytest.fixture(scope="module")
def builds(quick_report):
    found = [quick_report]
    if (ROOT / "report" / "build" / "index.html").exists():
        found.append(ROOT / "report" / "build")
    return found


@pytest.fixture(scope="module")
def browser():
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def _check_page(browser, path: Path):
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    problems, remote = [], []
    page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type in ("error", "warning") else None)
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))

    def route(r):
        if r.request.url.startswith(("file:", "data:", "blob:")):
            r.continue_()
        else:
            remote.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.goto(path.as_uri(), wait_until="load")
    page.wait_for_selector("body[data-mathjax-done='1']", timeout=120_000)
    n_math = page.evaluate("document.querySelectorAll('mjx-container').length")
    n_math_errors = page.evaluate("document.querySelectorAll('mjx-merror').length")
    broken_images = page.evaluate(
        "Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src.slice(0, 80))")
    links = page.evaluate("Array.from(document.querySelectorAll('a[href]')).map(a => a.getAttribute('href'))")
    ids = set(page.evaluate("Array.from(document.querySelectorAll('[id]')).map(e => e.id)"))
    return page, problems, remote, n_math, n_math_errors, broken_images, (links, ids)


def _has_tex(notebook: Path) -> bool:
    """Whether the executed notebook has TeX in a markdown cell or a text/latex or markdown output."""
    import nbformat

    nb = nbformat.read(notebook, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "markdown" and "$" in cell.source:
            return True
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            if "text/latex" in data or "$" in data.get("text/markdown", ""):
                return True
    return False


def _pages(build):
    return sorted(build.glob("*.html"))


def test_every_page_loads_cleanly_offline(builds, browser):
    for build in builds:
        pages = _pages(build)
        assert (build / "index.html") in pages and len(pages) >= 2
        for path in pages:
            page, problems, remote, n_math, n_err, broken, links = _check_page(browser, path)
            where = f"{build.name}/{path.name}"
            assert not problems, f"{where}: {problems[:5]}"
            assert not remote, f"{where}: requests leave the machine: {remote[:5]}"
            assert not broken, f"{where}: images that do not load: {broken[:5]}"
            assert n_err == 0, f"{where}: {n_err} MathJax errors"
            if path.name != "index.html" and _has_tex(build / "notebooks" / f"{path.stem}.ipynb"):
                assert n_math > 0, f"{where}: TeX in the notebook but no typeset math"
            page.close()


def test_internal_links_resolve(builds, browser):
    for build in builds:
        seen = {}
        for path in _pages(build):
            page, *_, (links, ids) = _check_page(browser, path)
            page.close()
            seen[path.resolve()] = (links, ids)
        for path, (links, _) in seen.items():
            for href in links:
                parsed = urlparse(href)
                if parsed.scheme in ("http", "https", "mailto"):
                    continue
                target = path if not parsed.path else (path.parent / unquote(parsed.path)).resolve()
                assert target.exists(), f"{path.name}: link {href!r} points to a missing file"
                if parsed.fragment and target in seen:
                    # browsers try the fragment as written, then percent-decoded (HTML "indicated part")
                    assert {parsed.fragment, unquote(parsed.fragment)} & seen[target][1], f"{path.name}: link {href!r} points to a missing anchor"


def test_front_page_screenshot(builds, browser):
    for build in builds:
        page = browser.new_page(viewport={"width": 1280, "height": 1600})
        page.goto((build / "index.html").as_uri(), wait_until="load")
        page.wait_for_selector("body[data-mathjax-done='1']", timeout=60_000)
        shots = build / "screenshots"
        shots.mkdir(exist_ok=True)
        page.screenshot(path=str(shots / "index.png"), full_page=False)
        page.close()
        assert (shots / "index.png").stat().st_size > 10_000
