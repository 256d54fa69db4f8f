"""Content-hash cache of executed notebooks, used by the report builder (``report/build.py``).

A notebook is re-executed only when something its execution depends on changed. Its key is
the SHA-256 of: the notebook file and its name, every file of the three packages
(``repro_core/``, ``nlos_repro/``, ``teleop_sanfis/``: hashing all of them is simple and safe),
``environment.txt``, the mode (``quick`` or ``full``) and the keys of the notebooks whose
results it reads. An entry holds the executed notebook, every file the notebook wrote into its
build directory (``results/*.json``, ``timings/*.json``) and ``meta.json`` (notebook, mode, when
it ran, how long it took, the SHA-256 of every other file of the entry and a digest of
``meta.json``'s own content). Layout::

    report/.cache/
      .gitignore               "*": the cache is never committed
      .lock                    held (fcntl.flock) by the build using the cache
      entries/<key>/           notebook.ipynb, files/results/..., files/timings/..., meta.json
      durations-<mode>.json    seconds of each notebook's last execution (progress estimate)

An entry is assembled in a temporary directory and renamed into place only after its notebook
succeeded, so a failing or interrupted execution never leaves an entry behind. An entry is
served only after :meth:`NotebookCache.lookup` checked it: ``meta.json`` readable and
unchanged, the same set of files as recorded and each file's SHA-256 the recorded one. A
damaged entry (a file deleted, added, changed or truncated) is removed and reported through
the ``on_damaged`` callback, so the builder says so and executes the notebook again instead of
publishing it. The digests catch damage and edits (a changed value, a truncated file), not a
forgery that also rewrites ``meta.json`` consistently: they are checksums, not signatures.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import math
import os
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .paths import BUILD_ENV, REPORT, ROOT

__all__ = ["CACHE_DIR", "HASHED_FILES", "HASHED_PACKAGES", "BLAS_THREADS", "MATPLOTLIBRC", "Entry", "NotebookCache",
           "code_digest", "file_digests", "notebook_key", "plan_keys", "kernel_environment"]

#: Default cache directory of the report builder.
CACHE_DIR = REPORT / ".cache"
#: Package directories whose every file enters each key.
HASHED_PACKAGES = ("repro_core", "nlos_repro", "teleop_sanfis")
#: Single files that enter each key.
HASHED_FILES = ("environment.txt",)
#: Version of the entry layout; changing it invalidates every entry (2: digests in meta.json).
_FORMAT = "2"
#: Keys every entry's meta.json holds.
_META_KEYS = ("notebook", "mode", "seconds", "executed_at", "files", "digest")
#: Thread variables set to 1 in each kernel unless the environment sets them (as the Makefile
#: does): the matrices are small, and two kernels share the cores.
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
#: The report's one matplotlib style, for every kernel that executes a notebook.
MATPLOTLIBRC = ROOT / "repro_core" / "matplotlibrc"
_READS = re.compile(r"""read_results\(\s*["']([\w-]+)["']""")
_WRITES = re.compile(r"""write_results\(\s*["']([\w-]+)["']""")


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


def plan_keys(notebooks, *, code: str, mode: str) -> list[tuple[Path, str, tuple[str, ...]]]:
    """Order notebooks so that each follows those whose results it reads, and key each.

    A notebook that calls ``read_results("x")`` on a file another notebook writes with
    ``write_results("x", ...)`` comes after it, and that notebook's key enters its own.

    Parameters
    ----------
    notebooks : iterable of pathlib.Path
    code : str
        :func:`code_digest`.
    mode : str
        ``"quick"`` or ``"full"``.

    Returns
    -------
    list of (path, key, needs)
        ``needs``: the stems of the notebooks it reads from.

    Raises
    ------
    ValueError
        If notebooks read each other's results in a cycle.
    """
    notebooks = list(notebooks)
    sources = {path.stem: _code_cells(path) for path in notebooks}
    writer = {name: stem for stem, text in sources.items() for name in _WRITES.findall(text)}
    needs = {stem: tuple(sorted({writer[name] for name in _READS.findall(text) if writer.get(name, stem) != stem}))
             for stem, text in sources.items()}
    keys, planned = {}, []
    while len(planned) < len(notebooks):
        ready = [p for p in notebooks if p.stem not in keys and all(n in keys for n in needs[p.stem])]
        if not ready:
            stuck = sorted(stem for stem in sources if stem not in keys)
            raise ValueError(f"notebooks {stuck} read each other's results in a cycle")
        for path in ready:
            keys[path.stem] = notebook_key(path, code=code, mode=mode, upstream=[keys[n] for n in needs[path.stem]])
            planned.append((path, keys[path.stem], needs[path.stem]))
    return planned


def kernel_environment(build_dir: Path, base=None) -> dict:
    """Environment of a kernel executing a notebook into ``build_dir``.

    ``base`` (default ``os.environ``) with the build directory, single-threaded BLAS unless
    ``base`` sets the thread counts, and the report's matplotlib style unless ``base`` names one.
    """
    env = {name: "1" for name in BLAS_THREADS}
    env["MATPLOTLIBRC"] = str(MATPLOTLIBRC)
    env.update(os.environ if base is None else base)
    env[BUILD_ENV] = str(build_dir)
    return env


def file_digests(directory: Path, *, exclude=("meta.json",)) -> dict[str, str]:
    """``{relative path: SHA-256}`` of every file under ``directory`` (top-level ``exclude`` left out)."""
    directory = Path(directory)
    out = {}
    for path in sorted(p for p in directory.rglob("*") if p.is_file() or p.is_symlink()):
        rel = path.relative_to(directory).as_posix()
        if rel not in exclude:
            out[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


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

    def lookup(self, key: str, *, notebook: str | None = None, mode: str | None = None,
               on_damaged=None) -> Entry | None:
        """The checked entry stored under ``key``, or None (absent, or damaged and removed).

        The check (see the module docstring) reads every file of the entry. A damaged entry is
        removed, so the next build does not meet it again, and ``on_damaged(reason)`` is called
        with a one-line reason. ``notebook`` and ``mode``, when given, must match the entry's
        record as well.
        """
        path = self.entries / key
        if not path.exists():
            return None
        reason = _problem(path, notebook=notebook, mode=mode)
        if reason is None:
            return Entry(path)
        shutil.rmtree(path, ignore_errors=True)
        if on_damaged is not None:
            on_damaged(reason)
        return None

    def store(self, key: str, source: Entry) -> Entry:
        """Copy an entry assembled elsewhere (an executed notebook's run directory) under ``key``.

        ``source`` holds ``notebook.ipynb``, ``files/`` and a ``meta.json`` with ``notebook``,
        ``mode``, ``seconds`` and ``executed_at``; the copy's ``meta.json`` adds the SHA-256 of
        every copied file and its own digest. The copy is written beside its final place and
        renamed, so an entry appears complete or not at all; an existing entry under the same key
        (a ``--fresh`` build) is replaced.
        """
        self._ensure_root()
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{key[:12]}-", dir=self.entries))
        final = self.entries / key
        try:
            shutil.copytree(source.path, tmp, dirs_exist_ok=True)
            meta = json.loads((tmp / "meta.json").read_text(encoding="utf-8"))
            meta = {k: v for k, v in meta.items() if k not in ("files", "digest")}
            meta["files"] = file_digests(tmp)
            meta["digest"] = _meta_digest(meta)
            (tmp / "meta.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n", encoding="utf-8")
            shutil.rmtree(final, ignore_errors=True)
            os.replace(tmp, final)
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
            if self.lookup(key) is None:
                raise
            # a concurrent build stored the same key first (same inputs, hence the same entry)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return Entry(final)

    def prune(self, mode: str, keep: dict[str, str]) -> None:
        """Remove older entries of the notebooks in ``keep`` (``{notebook name: key in use}``) for ``mode``,
        and every entry whose ``meta.json`` cannot be read (it can never be served)."""
        if not self.entries.is_dir():
            return
        for path in self.entries.iterdir():
            if path.name.startswith("."):
                continue
            meta = _read_meta(path)
            if meta is None:
                shutil.rmtree(path, ignore_errors=True)
            elif meta.get("mode") == mode and meta.get("notebook") in keep and keep[meta["notebook"]] != path.name:
                shutil.rmtree(path, ignore_errors=True)

    def durations(self, mode: str) -> dict[str, float]:
        """Seconds of each notebook's last execution in ``mode`` (empty before the first build, or
        when the file cannot be read: it only feeds the progress estimate)."""
        path = self.root / f"durations-{mode}.json"
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError):
            return {}
        if not isinstance(data, dict):
            return {}
        return {str(k): float(v) for k, v in data.items()
                if isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v >= 0}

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

    @contextlib.contextmanager
    def lock(self, on_wait=None, *, blocking=True):
        """Hold the cache's lock file (``fcntl.flock``) for the duration of a build.

        A second build on the same cache waits for the first to finish (both would otherwise
        store, prune and swap at the same time); ``on_wait(holder)`` is called once before
        waiting, ``holder`` describing the build that holds the lock (its process id). With
        ``blocking=False`` it does not wait: the context then yields None instead of the cache.
        Once the lock is held, half-copied entries (``entries/.tmp-*``) left by a build that was
        killed are removed: no other build can be writing them.
        """
        self._ensure_root()
        with open(self.root / ".lock", "a+", encoding="utf-8") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                if not blocking:
                    yield None
                    return
                handle.seek(0)
                holder = handle.read().strip() or "unknown"
                if on_wait is not None:
                    on_wait(f"process {holder}")
                fcntl.flock(handle, fcntl.LOCK_EX)
            handle.seek(0)
            handle.truncate()
            handle.write(f"{os.getpid()}\n")
            handle.flush()
            for leftover in self.entries.glob(".tmp-*"):
                shutil.rmtree(leftover, ignore_errors=True)
            try:
                yield self
            finally:
                handle.seek(0)
                handle.truncate()
                handle.flush()
                fcntl.flock(handle, fcntl.LOCK_UN)

    def _ensure_root(self) -> None:
        self.entries.mkdir(parents=True, exist_ok=True)
        ignore = self.root / ".gitignore"
        if not ignore.exists():
            ignore.write_text("*\n", encoding="utf-8")


# ----------------------------------------------------------------------------- private


def _code_cells(path: Path) -> str:
    """The source of every code cell of a notebook (read as JSON: no nbformat needed here)."""
    nb = json.loads(Path(path).read_text(encoding="utf-8"))
    return "\n".join("".join(c["source"]) if isinstance(c["source"], list) else c["source"]
                     for c in nb.get("cells", []) if c.get("cell_type") == "code")


def _meta_digest(meta: dict) -> str:
    body = {k: v for k, v in meta.items() if k != "digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _read_meta(path: Path):
    """The entry's meta.json as a dict, or None when it is missing or not a JSON object."""
    try:
        meta = json.loads((path / "meta.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return meta if isinstance(meta, dict) else None


def _problem(path: Path, *, notebook, mode):
    """Why the entry at ``path`` must not be served (one line), or None when it checks out."""
    meta = _read_meta(path)
    if meta is None:
        return "meta.json is missing or unreadable"
    missing = [k for k in _META_KEYS if k not in meta]
    if missing:
        return f"meta.json lacks {', '.join(missing)}"
    if not isinstance(meta["files"], dict) or meta["digest"] != _meta_digest(meta):
        return "meta.json was changed after the entry was stored"
    if notebook is not None and meta["notebook"] != notebook:
        return f"it records notebook {meta['notebook']!r}, not {notebook!r}"
    if mode is not None and meta["mode"] != mode:
        return f"it records mode {meta['mode']!r}, not {mode!r}"
    try:
        found = file_digests(path)
    except OSError as exc:
        return f"a file cannot be read ({exc.strerror})"
    recorded = meta["files"]
    missing = sorted(set(recorded) - set(found)) or (["notebook.ipynb"] if "notebook.ipynb" not in found else [])
    if missing:
        return f"{missing[0]} is missing"
    extra = sorted(set(found) - set(recorded))
    if extra:
        return f"{extra[0]} was not part of the entry"
    changed = [rel for rel in sorted(recorded) if found[rel] != recorded[rel]]
    if changed:
        return f"{changed[0]} does not match its recorded SHA-256"
    return None
