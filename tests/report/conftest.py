"""The quick report of the real notebooks, built once per test session.

The builder runs in quick mode with the project's build cache (``report/.cache/``, the one
``make quick-report`` uses): a notebook runs only when its source, the package code,
``environment.txt`` or the mode changed since it was cached, so a second test session, or one
after ``make quick-report``, re-executes nothing. The browser test and the warm-rebuild test
of ``test_report_build.py`` share this build instead of each building their own. In a parallel
session (``make test``: pytest-xdist) every test using these session fixtures runs in the same
worker, so the build happens once (the work units of the root ``conftest.py``).
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from repro_core.cache import CACHE_DIR
from repro_core.paths import BUILD_ENV, QUICK_ENV, ROOT

BUILD = ROOT / "report" / "build.py"


def _run_builder(*args, timeout=300):
    """Run ``report/build.py --quick *args`` outside the test session's build directory."""
    env = {**os.environ, QUICK_ENV: "1"}
    env.pop(BUILD_ENV, None)
    env.pop("MPLBACKEND", None)  # conftest.py's Agg would keep the figures out of the report's pages
    return subprocess.run([sys.executable, str(BUILD), "--quick", *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=timeout, check=False)


@pytest.fixture(scope="session")
def run_builder():
    """The function running the report builder in quick mode: ``run_builder(*args, timeout=300)``."""
    return _run_builder


@pytest.fixture(scope="session")
def notebooks_done(request):
    """``notebooks_done(names=None)``: wait until nbmake finished these notebooks (default: every
    notebook of the session) in a parallel session (root ``conftest.py``, ``wait_for_notebooks``)."""
    root = next((plugin for plugin in request.config.pluginmanager.get_plugins()
                 if getattr(plugin, "__file__", None) == str(ROOT / "conftest.py")), None)
    session = [item.path.name for item in request.session.items if getattr(item, "nbmake", False)]

    def wait(names=None):
        names = session if names is None else [name for name in names if name in session]
        return root.wait_for_notebooks(names) if root is not None else []

    return wait


@pytest.fixture(scope="session")
def quick_report(tmp_path_factory, notebooks_done):
    """Output directory of the session's quick report of ``notebooks/`` (cache: ``report/.cache``).

    In a parallel session it first waits for the notebooks nbmake still executes in another worker,
    whose executions the build then takes from the cache.
    """
    notebooks_done()
    out = tmp_path_factory.mktemp("quick-report") / "build"
    proc = _run_builder("--output", out, "--cache-dir", CACHE_DIR, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (out.parent / "builder.stderr").write_text(proc.stderr, encoding="utf-8")  # what it executed, what it took
    return out


@pytest.fixture(scope="session")
def report_under_test(request):
    """The build the page checks inspect: the session's quick report, or the build directory named by
    the environment variable ``REPRO_CHECK_BUILD`` (to check a report built elsewhere, without building)."""
    given = os.environ.get("REPRO_CHECK_BUILD")
    if given:
        return Path(given)
    return request.getfixturevalue("quick_report")
