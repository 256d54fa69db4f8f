"""Notebooks are kept in git without outputs, declare what they reproduce, and state it."""

import json

import nbformat
import pytest

from repro_core.paths import ROOT

NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9]*.ipynb"))
TARGETS = {t["id"] for t in json.loads((ROOT / "report" / "targets.json").read_text())["targets"]}


def test_there_are_notebooks():
    assert NOTEBOOKS


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_clean_and_declares_coverage(path):
    nb = nbformat.read(path, as_version=4)
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, f"cell {i} of {path.name} has outputs"
    assert set(nb.metadata.get("reproduces", [])) <= TARGETS
    first = nb.cells[0].source
    assert first.startswith("# ") and "**Covers:**" in first
    assert any("parameters" in c.metadata.get("tags", []) for c in nb.cells), "no parameters cell"
