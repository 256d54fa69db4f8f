"""Two executions of a notebook write byte-identical results files.

One execution is the session's quick report (``quick_report``: in ``make test`` the execution
nbmake ran, taken from the report cache; otherwise the builder's own or a cached one, each
checked against its recorded SHA-256), the other a fresh execution here, in a kernel of its own.
"""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from repro_core.cache import kernel_environment
from repro_core.paths import ROOT

# Notebooks whose results are compared across two runs (cheap ones).
CHECKED = ["01_model.ipynb", "04_teleop_sanfis.ipynb"]


def _run(path: Path, build_dir: Path):
    """Execute ``path`` as a report build does (its environment, no MPLBACKEND); the results it wrote."""
    env = kernel_environment(build_dir)
    env.pop("MPLBACKEND", None)
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}).execute(env=env)
    return {p.name: p.read_bytes() for p in sorted((build_dir / "results").glob("*.json"))}


@pytest.mark.parametrize("name", CHECKED)
def test_results_identical_across_runs(name, tmp_path, quick_report):
    fresh = _run(ROOT / "notebooks" / name, tmp_path)
    assert fresh, f"{name} wrote no results file"
    published = {file: (quick_report / "results" / file).read_bytes() for file in fresh
                 if (quick_report / "results" / file).is_file()}
    assert published.keys() == fresh.keys(), f"the quick report lacks results of {name}"
    assert fresh == published
