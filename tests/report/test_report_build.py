"""The report builder: a failing notebook fails the build, leaves the old report and is not
cached; a good build is offline (no network resources) and deterministic in its results; a
parallel build writes the same results as a serial one; an unchanged notebook comes from the
cache, a changed one (or ``--fresh``) is executed again; a notebook reading another's results
runs after it."""

import json
import re
import shutil
from pathlib import Path

import nbformat
import pytest

from repro_core.cache import CACHE_DIR
from repro_core.paths import ROOT

WRITE_TINY = "from nlos_repro.results import write_results\nwrite_results('tiny', {'x': 1.5}, headline={'x': 1.5})"
# Cheap real notebooks for the parallel-versus-serial comparison (~15 s together in quick mode).
REAL = ["01_model.ipynb", "05_anfis_validation.ipynb"]  # the two cheapest: two kernels at once with --jobs 2


def _notebook(path: Path, cells, reproduces=()):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("# 9. Tiny test page\n\n**Covers:** nothing")]
    nb.cells += [nbformat.v4.new_code_cell(src) for src in cells]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["reproduces"] = list(reproduces)
    nbformat.write(nb, path)


def _entries(cache: Path, notebook: str):
    """Cache entries (and half-written ones) of one notebook."""
    found = [p for p in (cache / "entries").glob("*") if p.name.startswith(".")]
    return found + [p for p in (cache / "entries").glob("*/meta.json")
                    if json.loads(p.read_text())["notebook"] == notebook]


def _results(out: Path):
    return {p.name: p.read_bytes() for p in sorted((out / "results").glob("*.json"))}


@pytest.fixture(scope="module")
def good_build(tmp_path_factory, run_builder):
    base = tmp_path_factory.mktemp("report")
    nb_dir = base / "notebooks"
    nb_dir.mkdir()
    _notebook(nb_dir / "01_ok.ipynb", [WRITE_TINY, "print('$x^2$ rendered')"], reproduces=["hinf:eq1-6"])
    out, cache = base / "build", base / "cache"
    proc = run_builder("--notebooks-dir", nb_dir, "--output", out, "--cache-dir", cache)
    assert proc.returncode == 0, proc.stderr
    return base, nb_dir, out, cache, run_builder


def test_good_build_layout(good_build):
    *_, out, _, _ = good_build
    assert (out / "index.html").exists() and (out / "01_ok.html").exists()
    assert (out / "mathjax" / "tex-svg.js").exists()
    assert json.loads((out / "results" / "tiny.json").read_text())["x"] == 1.5
    index = (out / "index.html").read_text()
    assert "01_ok.html" in index and "Passive Adaptive Network Fuzzy" in index
    assert "not yet" in index  # targets without a page say so


def test_pages_use_no_network_resource(good_build):
    *_, out, _, _ = good_build
    for page in out.glob("*.html"):
        html = page.read_text()
        remote = re.findall(r"""(?:src|href)\s*=\s*["'](?:https?:)?//[^"']+""", html)
        remote += re.findall(r"""url\(\s*["']?(?:https?:)?//[^)]+\)""", html)
        remote += re.findall(r"@import\s+url", html)
        assert not remote, f"{page.name} loads {remote[:3]}"


def test_failing_notebook_keeps_previous_report(good_build):
    base, nb_dir, out, cache, run_builder = good_build
    before = (out / "index.html").read_bytes()
    _notebook(nb_dir / "02_broken.ipynb", ["x = 1", "raise ValueError('deliberately broken')"])
    try:
        proc = run_builder("--notebooks-dir", nb_dir, "--output", out, "--cache-dir", cache)
    finally:
        (nb_dir / "02_broken.ipynb").unlink()
    assert proc.returncode == 1
    assert "02_broken.ipynb" in proc.stderr and "cell 2" in proc.stderr and "deliberately broken" in proc.stderr
    assert (out / "index.html").read_bytes() == before
    assert not (out / "02_broken.html").exists()
    assert not list(base.glob(".build-*")), "temporary build directory left behind"
    assert not _entries(cache, "02_broken.ipynb"), "the failing notebook was cached"


def test_warm_rebuild_takes_unchanged_notebooks_from_the_cache(good_build):
    _, nb_dir, out, cache, run_builder = good_build
    first = (out / "01_ok.html").read_text()
    assert "by this build" in first and re.search(r"executed \d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC", first)
    results = _results(out)
    proc = run_builder("--notebooks-dir", nb_dir, "--output", out, "--cache-dir", cache)
    assert proc.returncode == 0, proc.stderr
    assert "01_ok.ipynb: from the cache" in proc.stderr
    assert "taken from the build cache" in (out / "01_ok.html").read_text()
    assert _results(out) == results


def test_changed_notebook_or_fresh_executes_again(good_build, tmp_path):
    _, nb_dir, _, cache, run_builder = good_build
    nb_dir2 = tmp_path / "notebooks"
    shutil.copytree(nb_dir, nb_dir2)
    _notebook(nb_dir2 / "02_more.ipynb", ["y = 2"])
    proc = run_builder("--notebooks-dir", nb_dir2, "--output", tmp_path / "out", "--cache-dir", cache)
    assert proc.returncode == 0, proc.stderr
    assert "01_ok.ipynb: from the cache" in proc.stderr and "02_more.ipynb: from the cache" not in proc.stderr
    _notebook(nb_dir2 / "02_more.ipynb", ["y = 3"])
    proc = run_builder("--notebooks-dir", nb_dir2, "--output", tmp_path / "out", "--cache-dir", cache, "--fresh")
    assert proc.returncode == 0, proc.stderr
    assert "from the cache" not in proc.stderr
    assert "from the previous build's timings" in proc.stderr  # the progress line's estimate
    assert len(_entries(cache, "02_more.ipynb")) == 1, "the superseded entry was not pruned"


def test_reader_runs_after_writer(tmp_path, run_builder):
    nb_dir = tmp_path / "nb"
    nb_dir.mkdir()
    reader = ("from nlos_repro.results import read_results, write_results\n"
              "write_results('double', {'y': 2 * read_results(\"tiny\")['x']}, headline={})")
    _notebook(nb_dir / "01_reader.ipynb", [reader])
    _notebook(nb_dir / "02_writer.ipynb", ["import time\ntime.sleep(2)\n" + WRITE_TINY])
    proc = run_builder("--notebooks-dir", nb_dir, "--output", tmp_path / "out", "--cache-dir", tmp_path / "cache",
                       "--jobs", "2")
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "out" / "results" / "double.json").read_text())["y"] == 3.0
    assert sorted(_results(tmp_path / "out")) == ["double.json", "tiny.json"]


@pytest.mark.slow
def test_parallel_build_writes_the_same_results_as_serial(tmp_path, run_builder):
    nb_dir = tmp_path / "nb"
    nb_dir.mkdir()
    for name in REAL:
        shutil.copy2(ROOT / "notebooks" / name, nb_dir / name)
    built = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"out-{jobs}"
        proc = run_builder("--notebooks-dir", nb_dir, "--output", out, "--cache-dir", tmp_path / f"cache-{jobs}",
                           "--jobs", jobs, timeout=900)
        assert proc.returncode == 0, proc.stderr[-3000:]
        built[jobs] = _results(out)
    assert len(built["1"]) >= len(REAL)
    assert built["1"] == built["2"]


def test_the_quick_report_executes_no_notebook_that_nbmake_ran(request, quick_report):
    # root conftest.py: nbmake's executions are stored as the report cache's entries, and the build waits for them
    ran = {item.path.name for item in request.session.items if getattr(item, "nbmake", False)}
    if not ran:
        pytest.skip("this session collected no notebook")
    log = (quick_report.parent / "builder.stderr").read_text(encoding="utf-8")
    assert not {name for name in ran if f"{name}: from the cache" not in log}, log[-2000:]


@pytest.mark.slow
def test_warm_rebuild_of_the_quick_report_executes_nothing(quick_report, run_builder, tmp_path):
    # how long it takes is measured by benchmarks/bench_report.py, not asserted here
    proc = run_builder("--output", tmp_path / "build", "--cache-dir", CACHE_DIR, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stderr.count(": from the cache") == len(list((ROOT / "notebooks").glob("[0-9]*.ipynb")))
    assert _results(tmp_path / "build") == _results(quick_report)


def test_unknown_target_fails(tmp_path, run_builder):
    nb_dir = tmp_path / "nb"
    nb_dir.mkdir()
    _notebook(nb_dir / "01_x.ipynb", ["1"], reproduces=["hinf:fig99"])
    proc = run_builder("--notebooks-dir", nb_dir, "--output", tmp_path / "out", "--cache-dir", tmp_path / "cache")
    assert proc.returncode != 0 and "hinf:fig99" in proc.stderr
    assert not (tmp_path / "out").exists()
