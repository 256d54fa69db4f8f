"""Two executions of a notebook write byte-identical results files."""

import os
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from repro_core.paths import BUILD_ENV, ROOT

# Notebooks whose results are compared across two runs (cheap ones; each runs twice here).
CHECKED = ["01_model.ipynb", "04_teleop_sanfis.ipynb"]


def _run(path: Path, build_dir: Path):
    old = os.environ.get(BUILD_ENV)
    os.environ[BUILD_ENV] = str(build_dir)
    try:
        nb = nbformat.read(path, as_version=4)
        NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}).execute()
    finally:
        if old is None:
            os.environ.pop(BUILD_ENV)
        else:
            os.environ[BUILD_ENV] = old
    return {p.name: p.read_bytes() for p in sorted((build_dir / "results").glob("*.json"))}


@pytest.mark.parametrize("name", CHECKED)
def test_results_identical_across_runs(name, tmp_path):
    path = ROOT / "notebooks" / name
    first = _run(path, tmp_path / "a")
    second = _run(path, tmp_path / "b")
    assert first, f"{name} wrote no results file"
    assert first == second
