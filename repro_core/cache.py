"""Content-hash cache of executed notebooks, used by the report builder (``report/build.py``).

A notebook is re-executed only when something its execution depends on changed. Its key is
the SHA-256 of: the notebook file and its name, every file of the three packages
(``repro_core/``, ``nlos_repro/``, ``teleop_sanfis/``: hashing all of them is simple and safe),
``environment.txt``, the mode (``quick`` or ``full``) and the keys of the notebooks whose
results it reads. An entry holds the executed notebook, every file the notebook wrote into its
build directory (``results/*.json``, ``timings/*.json``) and ``meta.json`` (notebook, mode, when
it ran, how long it took). Layout::

    report/.cache/
      .gitignore               "*": the cache is never committed
      entries/<key>/           notebook.ipynb, files/results/..., files/timings/..., meta.json
      durations-<mode>.json    seconds of each notebook's last execution (progress estimate)

An entry is assembled in a temporary directory and renamed into place only after its notebook
succeeded, so a failing or interrupted execution never leaves an entry behind.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .paths import REPORT, ROOT

__all__ = ["CACHE_DIR", "HASHED_FILES", "HASHED_PACKAGES", "Entry", "NotebookCache", "code_digest", "notebook_key"]

#: Default cache directory of the report builder.
CACHE_DIR = REPORT / ".cache"
#: Package directories whose every file enters each key.
HASHED_PACKAGES = ("repro_core", "nlos_repro", "teleop_sanfis")
#: Single files that enter each key.
HASHED_FILES = ("environment.txt",)
#: Version of the entry layout; changing it invalidates every entry.
_FORMAT = "1"


def code_digest(root: Path = ROOT) -> str:
    """SHA-256 over the relative path and content of every hashed file (``__pycache__`` excluded)."""
    files = [root / name for name in HASHED_FILES]
    for package in HASHED_PACKAGES:
        files += sorted(p for p in (root / package).rglob("*") if p.is_file() and "__pycache__" not in p.parts)
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def notebook_key(notebook: Path, *, code: str, mode: str, upstream=()) -> str:
    """Cache key of one notebook execution.

    Parameters
    ----------
    notebook : pathlib.Path
        The source notebook (its name and bytes enter the key).
    code : str
        :func:`code_digest` of the packages and ``environment.txt``.
    mode : str
        ``"quick"`` or ``"full"``.
    upstream : iterable of str
        Keys of the notebooks whose results this one reads.
    """
    digest = hashlib.sha256()
    for part in (_FORMAT, mode, code, notebook.name, hashlib.sha256(notebook.read_bytes()).hexdigest(), *sorted(upstream)):
        digest.update(part.encode() + b"\0")
    return digest.hexdigest()


@dataclass(frozen=True)
class Entry:
    """One cached execution: ``notebook`` (executed ``.ipynb``), ``files`` (what it wrote), ``meta``."""

    path: Path

    @property
    def notebook(self) -> Path:
        return self.path / "notebook.ipynb"

    @property
    def files(self) -> Path:
        return self.path / "files"

    @property
    def meta(self) -> dict:
        return json.loads((self.path / "meta.json").read_text(encoding="utf-8"))


class NotebookCache:
    """Executed notebooks by key (see the module docstring for the layout)."""

    def __init__(self, root: Path = CACHE_DIR):
        self.root = Path(root)
        self.entries = self.root / "entries"

    def lookup(self, key: str) -> Entry | None:
        """The entry stored under ``key``, or None."""
        entry = Entry(self.entries / key)
        return entry if (entry.path / "meta.json").is_file() else None

    def store(self, key: str, source: Entry) -> Entry:
        """Copy an entry assembled elsewhere (an executed notebook's run directory) under ``key``.

        The copy is written beside its final place and renamed, so an entry appears complete or
        not at all; an existing entry under the same key (a ``--fresh`` build) is replaced.
        """
        self._ensure_root()
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{key[:12]}-", dir=self.entries))
        final = self.entries / key
        try:
            shutil.copytree(source.path, tmp, dirs_exist_ok=True)
            shutil.rmtree(final, ignore_errors=True)
            os.replace(tmp, final)
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
            if not self.lookup(key):
                raise
            # a concurrent build stored the same key first (same inputs, hence the same entry)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return Entry(final)

    def prune(self, mode: str, keep: dict[str, str]) -> None:
        """Remove older entries of the notebooks in ``keep`` (``{notebook name: key in use}``) for ``mode``."""
        if not self.entries.is_dir():
            return
        for path in self.entries.iterdir():
            if path.name.startswith(".") or not (path / "meta.json").is_file():
                continue
            meta = Entry(path).meta
            if meta["mode"] == mode and meta["notebook"] in keep and keep[meta["notebook"]] != path.name:
                shutil.rmtree(path, ignore_errors=True)

    def durations(self, mode: str) -> dict[str, float]:
        """Seconds of each notebook's last execution in ``mode`` (empty before the first build)."""
        path = self.root / f"durations-{mode}.json"
        return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}

    def record_durations(self, mode: str, seconds: dict[str, float]) -> None:
        """Merge ``{notebook name: seconds}`` into the durations of ``mode``."""
        if not seconds:
            return
        self._ensure_root()
        merged = {**self.durations(mode), **{name: round(s, 1) for name, s in seconds.items()}}
        path = self.root / f"durations-{mode}.json"
        tmp = path.with_suffix(f".tmp-{os.getpid()}")
        tmp.write_text(json.dumps(merged, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        os.replace(tmp, path)

    def _ensure_root(self) -> None:
        self.entries.mkdir(parents=True, exist_ok=True)
        ignore = self.root / ".gitignore"
        if not ignore.exists():
            ignore.write_text("*\n", encoding="utf-8")
