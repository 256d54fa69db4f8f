"""Writing, reading and checking the results files of the report build.

Every notebook writes its headline numbers, design matrices and claim rows to
``<build>/results/<name>.json`` (machine-dependent measurements to ``<build>/timings/``; see
:mod:`repro_core.paths`); the report's front page reads them. The schema is documented in
``report/README.md`` and checked by :func:`check_document` on writing and on reading.

Files are deterministic: keys sorted, arrays as nested lists, floats rounded to
:data:`SIGNIFICANT_DIGITS` significant digits (so that last-bit differences of linear algebra
libraries do not make two builds differ), no time stamps. A file is written to a temporary
name and renamed, so a half-written file never exists.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from . import claims as _claims
from .paths import results_dir

__all__ = [
    "SIGNIFICANT_DIGITS",
    "SchemaError",
    "write_results",
    "read_results",
    "check_document",
    "to_jsonable",
]

#: Significant digits kept for every float in a results file.
SIGNIFICANT_DIGITS = 12

_DEVIATION_KEYS = ("field", "equation", "paper", "used", "reason")


class SchemaError(ValueError):
    """A results document does not follow the schema of ``report/README.md``."""


def write_results(name: str, payload: dict, *, package: str, version: str, headline: dict | None = None,
                  directory=None) -> Path:
    """Write ``<results>/<name>.json``.

    Parameters
    ----------
    name : str
        File stem, e.g. ``"model"`` or ``"theorem1"`` (letters, digits, ``_`` and ``-``).
    payload : dict
        Anything built from dicts, lists, tuples, numbers, strings, booleans, None and
        numpy arrays/scalars. NaN and infinities are refused (JSON has none). The optional
        keys ``claims`` and ``deviations`` must follow the schema (:func:`check_document`).
    package, version : str
        The paper package that produced the numbers and its version (stored as ``package``
        and ``package_version``). Each paper package's ``results`` module fills these in.
    headline : dict, optional
        ``{label: value}`` pairs that the report index shows for this notebook.
    directory : path-like, optional
        Target directory (default :func:`repro_core.paths.results_dir`).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    if not name or not all(ch.isalnum() or ch in "_-" for ch in name):
        raise ValueError(f"name: must be a non-empty file stem of letters, digits, '_' or '-', got {name!r}")
    if not isinstance(payload, dict):
        raise TypeError(f"payload: expected a dict, got {type(payload).__name__}")
    for reserved in ("headline", "name", "package", "package_version"):
        if reserved in payload:
            raise ValueError(f"payload: the key {reserved!r} is reserved; it is filled in by write_results")
    document = {"name": name, "package": package, "package_version": version, **payload}
    if headline is not None:
        document["headline"] = headline
    document = to_jsonable(document)
    check_document(document)
    text = json.dumps(document, indent=1, sort_keys=True, allow_nan=False)
    target_dir = Path(directory) if directory is not None else results_dir()
    target_dir.mkdir(parents=True, exist_ok=True)
    target = target_dir / f"{name}.json"
    tmp = target.with_suffix(".json.tmp")
    tmp.write_text(text + "\n", encoding="utf-8")
    os.replace(tmp, target)
    return target


def read_results(name: str, *, directory=None) -> dict:
    """Read and check ``<results>/<name>.json`` written by :func:`write_results`."""
    target_dir = Path(directory) if directory is not None else results_dir()
    path = target_dir / f"{name}.json"
    if not path.exists():
        raise FileNotFoundError(f"results file {path} does not exist: run the notebook that writes '{name}'")
    document = json.loads(path.read_text(encoding="utf-8"))
    try:
        check_document(document)
    except SchemaError as exc:
        raise SchemaError(f"{path}: {exc}") from None
    return document


def check_document(document: dict) -> None:
    """Check the keys every results file shares (``report/README.md``, "Results files").

    Raises
    ------
    SchemaError
        Naming the key and the reason: ``name``, ``package``, ``package_version`` must be
        strings; ``headline`` a mapping of labels to numbers, strings or booleans;
        ``deviations`` rows with exactly the fields of
        :class:`repro_core.config.Deviation`; ``claims`` rows as
        :func:`repro_core.claims.check_row` requires.
    """
    if not isinstance(document, dict):
        raise SchemaError(f"document: expected an object, got {type(document).__name__}")
    for key in ("name", "package", "package_version"):
        if not isinstance(document.get(key), str) or not document[key]:
            raise SchemaError(f"{key}: required non-empty string, got {document.get(key)!r}")
    headline = document.get("headline", {})
    if not isinstance(headline, dict):
        raise SchemaError(f"headline: expected an object, got {type(headline).__name__}")
    for label, value in headline.items():
        if not isinstance(value, str | int | float | bool):
            raise SchemaError(f"headline[{label!r}]: expected a number, string or boolean, got {type(value).__name__}")
    for k, row in enumerate(document.get("deviations") or []):
        if not isinstance(row, dict) or set(row) != set(_DEVIATION_KEYS):
            raise SchemaError(f"deviations[{k}]: expected exactly the keys {_DEVIATION_KEYS}, got "
                              f"{sorted(row) if isinstance(row, dict) else row!r}")
    rows = document.get("claims", [])
    if not isinstance(rows, list):
        raise SchemaError(f"claims: expected a list, got {type(rows).__name__}")
    for k, row in enumerate(rows):
        try:
            _claims.check_row(row)
        except ValueError as exc:
            raise SchemaError(f"claims[{k}]: {exc}") from None


def to_jsonable(value, path="payload"):
    """Convert ``value`` to plain JSON types, rounding floats; reject NaN and inf."""
    if hasattr(value, "to_row") and callable(value.to_row):
        value = value.to_row()
    if isinstance(value, dict):
        return {str(k): to_jsonable(v, f"{path}.{k}") for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v, f"{path}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, np.ndarray):
        if np.iscomplexobj(value):
            raise TypeError(f"{path}: complex arrays are not supported; store real and imaginary parts")
        return to_jsonable(value.tolist(), path)
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        f = float(value)
        if not math.isfinite(f):
            raise ValueError(f"{path}: {f} cannot be stored in JSON; store it as null or a string with a reason")
        return _round(f)
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"{path}: cannot store a value of type {type(value).__name__}")


def _round(f):
    if f == 0.0:
        return 0.0
    return float(f"{f:.{SIGNIFICANT_DIGITS}g}")
