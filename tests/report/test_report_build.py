"""The report builder: a failing notebook fails the build and leaves the old report;
a good build is offline (no network resources) and deterministic in its results."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from repro_core.paths import BUILD_ENV, QUICK_ENV, ROOT

BUILD = ROOT / "report" / "build.py"


def _notebook(path: Path, cells, reproduces=()):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("# 9. Tiny test page\n\n**Covers:** nothing")]
    nb.cells += [nbformat.v4.new_code_cell(src) for src in cells]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["reproduces"] = list(reproduces)
    nbformat.write(nb, path)


def _run_build(nb_dir, out):
    env = {**os.environ, QUICK_ENV: "1"}
    env.pop(BUILD_ENV, None)
    return subprocess.run([sys.executable, str(BUILD), "--notebooks-dir", str(nb_dir), "--output", str(out)],
                          capture_output=True, text=True, env=env, timeout=300)


@pytest.fixture(scope="module")
def good_build(tmp_path_factory):
    base = tmp_path_factory.mktemp("report")
    nb_dir = base / "notebooks"
    nb_dir.mkdir()
    _notebook(nb_dir / "01_ok.ipynb", [
        "from nlos_repro.results import write_results\nwrite_results('tiny', {'x': 1.5}, headline={'x': 1.5})",
        "print('$x^2$ rendered')",
    ], reproduces=["hinf:eq1-6"])
    out = base / "build"
    proc = _run_build(nb_dir, out)
    assert proc.returncode == 0, proc.stderr
    return base, nb_dir, out


def test_good_build_layout(good_build):
    _, _, out = good_build
    assert (out / "index.html").exists() and (out / "01_ok.html").exists()
    assert (out / "mathjax" / "tex-svg.js").exists()
    assert json.loads((out / "results" / "tiny.json").read_text())["x"] == 1.5
    index = (out / "index.html").read_text()
    assert "01_ok.html" in index and "Passive Adaptive Network Fuzzy" in index
    assert "not yet" in index  # targets without a page say so


def test_pages_use_no_network_resource(good_build):
    _, _, out = good_build
    for page in out.glob("*.html"):
        html = page.read_text()
        remote = re.findall(r"""(?:src|href)\s*=\s*["'](?:https?:)?//[^"']+""", html)
        remote += re.findall(r"""url\(\s*["']?(?:https?:)?//[^)]+\)""", html)
        remote += re.findall(r"@import\s+url", html)
        assert not remote, f"{page.name} loads {remote[:3]}"


def test_failing_notebook_keeps_previous_report(good_build):
    base, nb_dir, out = good_build
    before = (out / "index.html").read_bytes()
    _notebook(nb_dir / "02_broken.ipynb", ["x = 1", "raise ValueError('deliberately broken')"])
    try:
        proc = _run_build(nb_dir, out)
    finally:
        (nb_dir / "02_broken.ipynb").unlink()
    assert proc.returncode == 1
    assert "02_broken.ipynb" in proc.stderr and "cell 2" in proc.stderr and "deliberately broken" in proc.stderr
    assert (out / "index.html").read_bytes() == before
    assert not (out / "02_broken.html").exists()
    assert not list(base.glob(".build-*")), "temporary build directory left behind"


def test_unknown_target_fails(tmp_path):
    nb_dir = tmp_path / "nb"
    nb_dir.mkdir()
    _notebook(nb_dir / "01_x.ipynb", ["1"], reproduces=["hinf:fig99"])
    proc = _run_build(nb_dir, tmp_path / "out")
    assert proc.returncode != 0 and "hinf:fig99" in proc.stderr
    assert not (tmp_path / "out").exists()
