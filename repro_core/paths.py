"""Where everything lives: the one place that names the project's directories.

Notebooks, the report builder, the tests and the benchmarks import these names instead of
building their own, so a results file has exactly one location. The report is built into a
temporary sibling of :data:`REPORT_BUILD` and swapped in only when every notebook succeeded
(see ``report/build.py``); notebooks executed by the builder receive the temporary directory
through the environment variable named :data:`BUILD_ENV`, which :func:`build_dir` honours.
Quick mode (small Monte Carlo counts, used by the tests) is the environment variable named
:data:`QUICK_ENV` set to ``1``; :func:`quick_mode` reads it.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = [
    "ROOT",
    "NOTEBOOKS",
    "REPORT",
    "REPORT_BUILD",
    "BUILD_ENV",
    "QUICK_ENV",
    "build_dir",
    "results_dir",
    "timings_dir",
    "quick_mode",
]

#: Repository root (the directory holding ``pyproject.toml``).
ROOT = Path(__file__).resolve().parent.parent
#: Source notebooks (kept in git without outputs).
NOTEBOOKS = ROOT / "notebooks"
#: Report sources: builder, templates, schema documentation.
REPORT = ROOT / "report"
#: The finished report (``index.html``, one page per notebook, ``results/``, ``timings/``).
REPORT_BUILD = REPORT / "build"
#: Environment variable pointing a notebook at the build directory in progress.
BUILD_ENV = "NLOS_REPRO_BUILD_DIR"
#: Environment variable that selects quick mode (``"1"``).
QUICK_ENV = "NLOS_REPRO_QUICK"


def build_dir() -> Path:
    """Return the directory that the current build writes into.

    Returns
    -------
    pathlib.Path
        ``$NLOS_REPRO_BUILD_DIR`` when the report builder (or the test session) set it,
        otherwise :data:`REPORT_BUILD` itself (interactive use of a notebook).
    """
    override = os.environ.get(BUILD_ENV)
    return Path(override) if override else REPORT_BUILD


def results_dir() -> Path:
    """Return (and create) the directory for the deterministic results files of the build."""
    path = build_dir() / "results"
    path.mkdir(parents=True, exist_ok=True)
    return path


def timings_dir() -> Path:
    """Return (and create) the directory for machine-dependent measurements (wall-clock times).

    ``results/`` holds only deterministic numbers (two builds write identical files);
    timings such as the design-time study of Remark 1 go here instead.
    """
    path = build_dir() / "timings"
    path.mkdir(parents=True, exist_ok=True)
    return path


def quick_mode() -> bool:
    """True when quick mode is selected (``$NLOS_REPRO_QUICK == "1"``)."""
    return os.environ.get(QUICK_ENV) == "1"
