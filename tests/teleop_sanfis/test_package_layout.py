"""The layout of teleop_sanfis: one module per concept, each with a complete ``__all__``, and no
private name used across modules."""

import ast
import importlib
from pathlib import Path

import pytest

import teleop_sanfis

PACKAGE = Path(teleop_sanfis.__file__).parent
MODULES = sorted(".".join(p.relative_to(PACKAGE).with_suffix("").parts) for p in PACKAGE.rglob("*.py")
                 if p.name != "__init__.py")


def test_the_package_has_the_modules_of_its_concepts():
    expected = {"anfis", "channel", "claims", "config", "controller", "dynamics", "metrics", "montecarlo", "paper",
                "passivity", "quadrature", "results", "sensitivity", "studies", "tables", "training",
                "validation", "figures.teleop", "figures.schematics"}
    assert set(MODULES) == expected


@pytest.mark.parametrize("name", MODULES)
def test_every_module_has_a_docstring_and_exports_only_public_names_it_defines(name):
    module = importlib.import_module(f"teleop_sanfis.{name}")
    assert module.__doc__ and module.__doc__.strip()
    assert module.__all__ and all(not n.startswith("_") and hasattr(module, n) for n in module.__all__)
    assert len(set(module.__all__)) == len(module.__all__)


@pytest.mark.parametrize("name", MODULES)
def test_no_module_uses_a_private_name_of_another_module(name):
    tree = ast.parse((PACKAGE / Path(*name.split("."))).with_suffix(".py").read_text())
    modules = {"channel", "dynamics", "passivity", "quadrature", "anfis", "config", "controller", "metrics", "training",
               "montecarlo", "tables", "claims", "studies", "paper", "results", "validation", "sensitivity"}
    offenders = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            offenders += [a.name for a in node.names if _private(a.name)]
        elif (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
              and node.value.id in modules and _private(node.attr)):
            offenders.append(f"{node.value.id}.{node.attr}")
    assert offenders == []


def _private(name):
    """A leading underscore, dunder names (``__version__``) excepted."""
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))
