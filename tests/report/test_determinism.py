"""Two executions of a notebook write byte-identical results files.

One execution is the one nbmake ran in this session (or an earlier one of the same code), taken
from the report cache after its SHA-256 check; when the cache has none, the notebook is executed
twice here. Each execution runs in a kernel of its own, in the environment a report build gives it.
"""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from repro_core.cache import CACHE_DIR, NotebookCache, code_digest, kernel_environment, plan_keys
from repro_core.paths import NOTEBOOKS, quick_mode

# Notebooks whose results are compared across two runs (cheap ones).
CHECKED = ["01_model.ipynb", "04_teleop_sanfis.ipynb"]


def _run(path: Path, build_dir: Path):
    """Execute ``path`` as a report build does (its environment, no MPLBACKEND); the results it wrote."""
    env = kernel_environment(build_dir)
    env.pop("MPLBACKEND", None)
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}).execute(env=env)
    return _results(build_dir)


def _results(files: Path):
    return {p.name: p.read_bytes() for p in sorted((files / "results").glob("*.json"))}


def _cached_results(name: str):
    """The results of the cached execution of ``name`` for this code and mode, or None."""
    mode = "quick" if quick_mode() else "full"
    keys = {p.name: key for p, key, _ in plan_keys(sorted(NOTEBOOKS.glob("[0-9]*.ipynb")), code=code_digest(), mode=mode)}
    entry = NotebookCache(CACHE_DIR).lookup(keys[name], notebook=name, mode=mode)
    return None if entry is None else _results(entry.files)


@pytest.mark.parametrize("name", CHECKED)
def test_results_identical_across_runs(name, tmp_path, notebooks_done):
    path = NOTEBOOKS / name
    first = _run(path, tmp_path / "a")
    assert first, f"{name} wrote no results file"
    notebooks_done([name])
    second = _cached_results(name)
    if second is None:
        second = _run(path, tmp_path / "b")
    assert first == second
