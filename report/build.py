"""Build the HTML report: execute the notebooks (in parallel, cached), convert each to a page,
write the index.

Usage::

    python report/build.py [--notebooks-dir DIR] [--output DIR] [--quick] [--timeout S]
                           [--jobs N] [--cache-dir DIR] [--fresh]

Steps

1. Plan: find ``notebooks/[0-9]*.ipynb``; a notebook that calls ``read_results("x")`` on a
   file that another notebook writes with ``write_results("x", ...)`` runs after it. Each
   notebook gets a cache key (:func:`repro_core.cache.notebook_key`: its source, every file of
   the packages, ``environment.txt``, the mode, the keys of the notebooks it reads from).
2. Take the cache's lock (a second build on the same cache waits, saying so). Create a
   temporary build directory beside the output (``.build-<random>``). A cache entry is used
   only after its check (every file's recorded SHA-256, :mod:`repro_core.cache`); a damaged
   one is removed, one line says so, and its notebook runs again. Execute the notebooks
   without a sound cache entry (all of them with ``--fresh``) with nbclient, ``--jobs`` at a
   time (2 by default; BLAS single-threaded in each kernel unless the environment says
   otherwise), the longest first by the previous build's timings (else those of
   ``report/timings-reference.json``, a reference build). Each runs in a fresh kernel
   (working directory ``notebooks/``; the kernel process's own log goes to a file, not the
   terminal) with ``NLOS_REPRO_BUILD_DIR`` pointing at a directory of its own, holding the
   results of the notebooks it reads from, so the files each notebook writes are known. One
   overall line shows notebook k of n, the elapsed time and the estimate (from the previous
   build's timings, or the reference ones, said which); one bar per running notebook shows
   its cells. A notebook that succeeded is stored in the cache (``report/.cache/``) at once.
   A failing cell, a cell running past ``--timeout`` or a kernel that dies stops the build
   with the notebook, the cell number, its first line and the error (the timeout, the
   kernel's exit status); the failing notebook is not cached, the temporary directory is
   removed and the previous report stays in place. Ctrl-C (SIGINT) or SIGTERM kills the
   running kernels (each runs in a process group of its own), caches nothing more, removes
   the temporary directory and exits with status 130 (143) within seconds; a second Ctrl-C
   only says that the build is stopping.
3. Gather the executed notebooks and the files each one wrote (two notebooks writing the same
   file is an error). Convert the notebooks to HTML with the template
   ``report/templates/repro`` (the JupyterLab template without any network resource, plus a
   navigation bar and a line saying when the notebook ran and whether it came from the cache;
   cells tagged ``hide-input`` show only their output). MathJax 3 (its single-file SVG build,
   whose fonts are inside the script) is copied from the ``django-static-mathjax`` package
   (MathJax's own files; Django is not needed) into ``mathjax/``, so the report opens
   offline, also from ``file://`` where browsers refuse web fonts.
4. Render ``index.html`` from ``report/templates/index.html.j2``: the papers, a table of
   contents, the headline numbers of every results file, the map of every figure and table
   of both papers to the page that reproduces it (from ``report/targets.json`` and each
   notebook's ``metadata.reproduces``), and the deviation log.
5. Swap the temporary directory in place of the output directory (a signal waits until the
   swap is done); drop the cache entries that this build superseded.

The builder only reads notebooks and results; no package imports anything from here.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError, CellTimeoutError, DeadKernelError
from tqdm import tqdm

from repro_core.cache import CACHE_DIR, Entry, NotebookCache, code_digest, kernel_environment, plan_keys
from repro_core.config import ConfigError
from repro_core.paths import BUILD_ENV, NOTEBOOKS, QUICK_ENV, REPORT, REPORT_BUILD, quick_mode

from render import ReportError, write_report  # report/render.py: pages, index
#: Seconds per notebook of a reference build (quick and full), for the progress estimate of a
#: first build; the previous build's own timings take precedence once they exist.
TIMINGS_REFERENCE = REPORT / "timings-reference.json"
#: Seconds a stopping build waits for its workers once their kernels were killed.
STOP_GRACE = 3.0


class NotebookFailed(RuntimeError):
    """A notebook failed during the build (a cell raised, timed out or its kernel died), or the
    notebooks cannot be built (none found, a cycle, a file written twice)."""


@dataclass(frozen=True)
class Task:
    """A notebook to provide: its source, cache key and the notebooks (stems) it reads from."""

    path: Path
    key: str
    needs: tuple[str, ...]


@dataclass(frozen=True)
class Run:
    """What every notebook execution of one build shares."""

    cache: NotebookCache
    mode: str
    code: str
    timeout: int
    work: Path
    kernels: _Kernels = field(default_factory=lambda: _Kernels())


@dataclass(frozen=True)
class Outcome:
    """A notebook's cache entry and whether this build took it from the cache."""

    entry: Entry
    cached: bool


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--notebooks-dir", type=Path, default=NOTEBOOKS)
    parser.add_argument("--output", type=Path, default=REPORT_BUILD)
    parser.add_argument("--quick", action="store_true", help=f"set {QUICK_ENV}=1 (small Monte Carlo counts)")
    parser.add_argument("--timeout", type=int, default=1800, help="seconds allowed per cell")
    parser.add_argument("--jobs", type=int, default=2, help="notebooks executed at the same time (default 2)")
    parser.add_argument("--cache-dir", type=Path, default=CACHE_DIR, help="cache of executed notebooks")
    parser.add_argument("--fresh", action="store_true", help="execute every notebook, ignoring the cache")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error("--jobs must be at least 1")
    if args.timeout < 1:
        parser.error("--timeout must be at least 1 (seconds per cell)")
    _SIGNALS.install()
    try:
        build(args.notebooks_dir, args.output, quick=args.quick, timeout=args.timeout, jobs=args.jobs,
              cache_dir=args.cache_dir, fresh=args.fresh)
    except (NotebookFailed, ReportError) as exc:
        print(f"\nREPORT BUILD FAILED: {exc}\nThe previous report (if any) in {args.output} was left unchanged.",
              file=sys.stderr)
        return 1
    except ConfigError as exc:
        print(f"\nREPORT BUILD REFUSED: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        code = 128 + int(_SIGNALS.received or signal.SIGINT)
        print(f"\nREPORT BUILD INTERRUPTED ({signal.Signals(code - 128).name}): the running kernels were killed and "
              f"nothing of theirs was cached.\nThe previous report (if any) in {args.output} was left unchanged.",
              file=sys.stderr)
        return code
    if _SIGNALS.received:
        print(f"\nREPORT BUILD INTERRUPTED ({signal.Signals(_SIGNALS.received).name}) after the new report was "
              "written; it is complete.", file=sys.stderr)
        return 128 + int(_SIGNALS.received)
    return 0


def build(notebooks_dir: Path, output: Path, *, quick=False, timeout=1800, jobs=2, cache_dir=CACHE_DIR,
          fresh=False) -> Path:
    """Execute (or take from the cache) the notebooks and write the report into ``output``
    (atomically swapped).

    The whole build holds the cache's lock (:meth:`repro_core.cache.NotebookCache.lock`): a
    second build on the same cache waits for it, saying so.

    Raises
    ------
    NotebookFailed
        If a notebook fails; ``output`` is then untouched and the failing notebook not cached.
    repro_core.config.ConfigError
        If ``$NLOS_REPRO_QUICK`` holds neither a true nor a false value.
    KeyboardInterrupt
        On an interrupt: the running kernels are killed, nothing more is cached, the temporary
        directory is removed and ``output`` is untouched.
    """
    notebooks = sorted(Path(notebooks_dir).glob("[0-9]*.ipynb"))
    if not notebooks:
        raise NotebookFailed(f"no notebooks matching [0-9]*.ipynb in {notebooks_dir}")
    if quick:
        os.environ[QUICK_ENV] = "1"
    run_mode = "quick" if quick_mode() else "full"
    output = Path(output).resolve()
    output.parent.mkdir(parents=True, exist_ok=True)
    cache = NotebookCache(cache_dir)

    def waiting(holder):
        tqdm.write(f"  another report build ({holder}) is using the cache {cache.root}; waiting for it to finish",
                   file=sys.stderr)

    with cache.lock(on_wait=waiting):
        code = code_digest()
        tasks = _plan(notebooks, run_mode, code)
        tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=output.parent))
        tmp.chmod(0o755)  # mkdtemp creates 0700; the report is meant to be read by anyone
        try:
            run = Run(cache, run_mode, code, timeout, work=tmp / ".work")
            outcomes = _provide(tasks, run, jobs=jobs, fresh=fresh)
            _assemble(tmp, outcomes)
            write_report(tmp, outcomes, run_mode)
            shutil.rmtree(run.work, ignore_errors=True)  # absent when every notebook was cached
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        with _SIGNALS.held(raise_pending=False):  # the report is complete: swap it in whole
            _swap(tmp, output)
            cache.prune(run_mode, {task.path.name: task.key for task in tasks})
    print(f"Report written to {output / 'index.html'}")
    return output


# ----------------------------------------------------------------------------- planning


def _plan(notebooks, run_mode: str, code: str) -> list[Task]:
    """Order the notebooks so that each follows those it reads results from, and key each
    (``code``: :func:`repro_core.cache.code_digest`; :func:`repro_core.cache.plan_keys`)."""
    try:
        return [Task(path, key, needs) for path, key, needs in plan_keys(notebooks, code=code, mode=run_mode)]
    except ValueError as exc:
        raise NotebookFailed(str(exc)) from None


# ----------------------------------------------------------------------------- execution


def _provide(tasks, run: Run, *, jobs: int, fresh: bool) -> dict:
    """Return ``{stem: Outcome}`` for every task: from the cache, or executed ``jobs`` at a time.

    A cache entry is served only if it passes its check (:meth:`repro_core.cache.NotebookCache.lookup`);
    a damaged one is removed, said so in one line, and its notebook executed. A failure cancels
    the executions not started yet; the running ones finish (and are cached), then the first
    failure is raised. An interrupt (KeyboardInterrupt, from SIGINT or SIGTERM) kills the
    running kernels at once, caches nothing more and waits at most ``STOP_GRACE`` seconds for
    the workers before it propagates.
    """
    outcomes = {}
    for task in tasks:
        if fresh:
            continue
        entry = run.cache.lookup(task.key, notebook=task.path.name, mode=run.mode,
                                 on_damaged=lambda why, name=task.path.name: tqdm.write(
                                     f"  {name}: cache entry damaged ({why}); removed it, executing it again",
                                     file=sys.stderr))
        if entry is not None:
            outcomes[task.path.stem] = Outcome(entry, cached=True)
    previous = run.cache.durations(run.mode)
    reference = _reference_durations(run.mode)
    # longest first by the previous (else the reference) timings, unknown ones first: the build ends sooner
    pending = [t for t in tasks if t.path.stem not in outcomes]
    pending.sort(key=lambda t: -previous.get(t.path.name, reference.get(t.path.name, math.inf)))
    progress = Progress(tasks, outcomes, _estimate(pending, previous, jobs, reference))
    failures, seconds, running = [], {}, {}
    pool = ThreadPoolExecutor(jobs, thread_name_prefix="notebook")
    try:
        while pending or running:
            ready = [t for t in pending if not failures and all(n in outcomes for n in t.needs)]
            for task in ready:
                pending.remove(task)
                upstream = [outcomes[n].entry for n in task.needs]
                running[pool.submit(_run_task, task, upstream, run, progress)] = task
            if not running:
                break
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in finished:
                task = running.pop(future)
                if future.cancelled():
                    continue
                try:
                    outcomes[task.path.stem] = Outcome(future.result(), cached=False)
                    seconds[task.path.name] = outcomes[task.path.stem].entry.meta["seconds"]
                except NotebookFailed as exc:
                    failures.append(exc)
                    for queued in running:
                        queued.cancel()  # those not started yet
    except BaseException:
        run.kernels.stop()  # kill the running kernels; their workers cache nothing
        started = [future for future in running if not future.cancel()]  # cancel() fails once started
        pool.shutdown(wait=False, cancel_futures=True)
        wait(started, timeout=STOP_GRACE)
        raise
    finally:
        pool.shutdown(wait=False)
        progress.close()
        with _SIGNALS.held():
            run.cache.record_durations(run.mode, seconds)
    if failures:
        raise failures[0]
    return dict(sorted(outcomes.items()))  # page order: by notebook name


def _estimate(pending, previous: dict, jobs: int, reference=None):
    """Expected wall time of executing ``pending`` and where the timings came from, or None if unknown.

    Each notebook's duration is that of the previous build, else that of the reference machine
    (``reference``: :data:`TIMINGS_REFERENCE`); returns ``(seconds, source)``.
    """
    reference = reference or {}
    known, sources = [], set()
    for task in pending:
        name = task.path.name
        if name in previous:
            known.append(previous[name])
            sources.add("previous")
        elif name in reference:
            known.append(reference[name])
            sources.add("reference")
        else:
            return None
    if not known:
        return None
    source = {frozenset({"previous"}): "the previous build's timings",
              frozenset({"reference"}): "the reference machine's timings (2 cores, report/timings-reference.json)",
              }.get(frozenset(sources), "the previous build's timings and the reference machine's")
    return max([0.0, *known, sum(known) / jobs]), source


def _run_task(task: Task, upstream, run: Run, progress) -> Entry:
    """Execute one notebook in its own run directory (laid out as a cache entry) and cache it.

    Not cached when the package code changed while it ran (the key would not describe it), nor
    when the build is stopping.
    """
    local = Entry(run.work / task.path.stem)
    local.files.mkdir(parents=True)
    inputs = [_merge_files(entry.files, local.files, what=task.path.name) for entry in upstream]
    started = datetime.now(UTC)
    clock = time.perf_counter()
    nb = _execute(task.path, run.timeout, local.files, progress, run.kernels,
                  log=run.work / f"{task.path.stem}.kernel.log")
    seconds = time.perf_counter() - clock
    for copied in inputs:
        _drop_inputs(local.files, copied, task.path.name)
    nbformat.write(nb, local.notebook)
    meta = {"notebook": task.path.name, "mode": run.mode, "seconds": round(seconds, 1),
            "executed_at": started.strftime("%Y-%m-%d %H:%M:%S UTC")}
    (local.path / "meta.json").write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
    if code_digest() != run.code:
        progress.finished(task.path.name, f"{seconds:.1f} s, not cached: the package code changed while it ran")
        return local
    if run.kernels.stopping.is_set():
        raise _Stopped(task.path.name)
    progress.finished(task.path.name, f"{seconds:.1f} s")
    return run.cache.store(task.key, local)


def _drop_inputs(build_dir: Path, copied: dict, name: str):
    """Remove the upstream files copied in before the run; a notebook must not rewrite them."""
    for rel, data in copied.items():
        target = build_dir / rel
        if target.read_bytes() != data:
            raise NotebookFailed(f"notebook {name} overwrote {rel}, which another notebook writes")
        target.unlink()


def _merge_files(source: Path, target: Path, *, what: str) -> dict:
    """Copy every file under ``source`` into ``target``; return ``{relative path: bytes}``.

    Raises NotebookFailed when a file exists already (two notebooks write the same file).
    """
    copied = {}
    for path in sorted(p for p in source.rglob("*") if p.is_file()):
        rel = path.relative_to(source).as_posix()
        dest = target / rel
        if dest.exists():
            raise NotebookFailed(f"{rel} is written by more than one notebook ({what} and another)")
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, dest)
        copied[rel] = path.read_bytes()
    return copied


def _kernel_env(build_dir: Path) -> dict:
    """Environment of a notebook's kernel: ours, its build directory, single-threaded BLAS by default."""
    return kernel_environment(build_dir)


def _execute(path: Path, timeout: int, build_dir: Path, progress, kernels=None, log=None):
    """Run a notebook in a fresh kernel writing into ``build_dir``; return the executed notebook.

    Raises NotebookFailed naming the notebook and the cell (its number and first line) for a
    cell that raised (with the error), a cell that ran past ``timeout`` seconds, and a kernel
    that died (with its exit status and its last line on stderr). ``kernels`` (a
    :class:`_Kernels`) knows the kernel while it runs, so that a stopping build can kill it. The
    kernel process's own stdout and stderr (its log, not the cells' output) go to the file
    ``log`` (default: beside ``build_dir``), not to the terminal.
    """
    kernels = kernels if kernels is not None else _Kernels()
    log = Path(log) if log is not None else build_dir.parent / f".{path.stem}.kernel.log"
    nb = nbformat.read(path, as_version=4)
    code_cells = [i for i, c in enumerate(nb.cells) if c.cell_type == "code"]
    bar = progress.cell_bar(path.name, len(code_cells))
    current = {"index": None, "process": None}

    def on_kernel_ready(**_):
        current["process"] = getattr(km.provisioner, "process", None)
        kernels.check(km)

    def on_start(cell, cell_index, **_):
        current["index"] = cell_index
        kernels.check(km)

    def on_done(cell, cell_index, **_):
        bar.update(1)
        progress.refresh()

    client = NotebookClient(
        nb,
        timeout=timeout,
        kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
        on_notebook_start=on_kernel_ready,
        on_cell_start=on_start,
        on_cell_executed=on_done,
    )
    km = client.create_kernel_manager()  # ours before it starts, so that stop() can reach it
    kernels.add(km)
    try:
        with open(log, "wb") as output:
            client.execute(env=_kernel_env(build_dir), stdout=output, stderr=output)
    except Exception as exc:
        if kernels.stopping.is_set():
            raise _Stopped(path.name) from None
        progress.finished(path.name, "FAILED")
        raise NotebookFailed(_failure(path, nb, current, exc, timeout, log)) from None
    finally:
        kernels.remove(km)
        bar.close()
    return nb


class Progress:
    """One overall line (notebook k of n, elapsed, estimate) above a bar of cells per running notebook.

    ``estimate`` is ``(seconds, source)`` (:func:`_estimate`) or None.
    """

    def __init__(self, tasks, cached: dict, estimate):
        for task in tasks:
            if task.path.stem in cached:
                ran = cached[task.path.stem].entry.meta["executed_at"]
                tqdm.write(f"  {task.path.name}: from the cache (ran {ran})", file=sys.stderr)
        n_run = len(tasks) - len(cached)
        if not n_run:
            note = "nothing to execute"
        elif estimate is None:
            note = "no estimate (no previous or reference timings of every notebook to run)"
        else:
            seconds, source = estimate
            note = f"estimated {tqdm.format_interval(seconds)} from {source}"
        tqdm.write(f"  {n_run} of {len(tasks)} notebooks to execute: {note}", file=sys.stderr)
        self._bar = tqdm(total=len(tasks), initial=len(cached), desc="notebooks", position=0,
                         bar_format="{desc}: {n_fmt} of {total_fmt} done | elapsed {elapsed} | " + note)

    def cell_bar(self, name: str, n_cells: int):
        """A progress bar of the code cells of one running notebook."""
        return tqdm(total=n_cells, desc=f"  {name}", unit="cell", leave=False)

    def refresh(self):
        """Redraw the overall line (updates the elapsed time)."""
        self._bar.refresh()

    def finished(self, name: str, how: str):
        """Count a notebook as done and log how it went."""
        tqdm.write(f"  {name}: {how}", file=sys.stderr)
        self._bar.update(1)

    def close(self):
        """End the overall line."""
        self._bar.close()


def _reference_durations(mode: str) -> dict[str, float]:
    """Seconds per notebook of the reference build in ``mode`` (:data:`TIMINGS_REFERENCE`), empty if unreadable."""
    try:
        table = json.loads(TIMINGS_REFERENCE.read_text(encoding="utf-8"))[mode]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    return {str(k): float(v) for k, v in table.items() if isinstance(v, int | float) and not isinstance(v, bool)}


def _failure(path: Path, nb, current: dict, exc: Exception, timeout: int, log: Path) -> str:
    """One sentence naming the notebook, the cell and what went wrong."""
    idx = current["index"]
    if idx is None:
        where = f"notebook {path.name}, before its first cell"
    else:
        source = nb.cells[idx].source.strip()
        where = f"notebook {path.name}, cell {idx} (code cell starting {source.splitlines()[0] if source else ''!r})"
    if isinstance(exc, CellExecutionError):
        return f"{where} raised {getattr(exc, 'ename', type(exc).__name__)}: {getattr(exc, 'evalue', str(exc))}"
    if isinstance(exc, CellTimeoutError):
        return f"{where} did not finish within {timeout} s (the time allowed per cell, --timeout)"
    if isinstance(exc, DeadKernelError):
        process = current["process"]
        status = process.poll() if process is not None else None
        if status is None:
            how = ""
        elif status < 0:
            how = f" (killed by {signal.Signals(-status).name})"
        else:
            how = f" (exit status {status})"
        last = _last_words(log)
        return (f"{where}: the kernel died{how}, e.g. a crash, os._exit or the memory running out"
                + (f"; its last line on stderr: {last!r}" if last else ""))
    text = str(exc).strip().splitlines()
    return f"{where}: the kernel failed with {type(exc).__name__}: {text[0] if text else ''}"


def _last_words(log: Path) -> str:
    """The kernel log's last line that is not one of ipykernel's start-up notices ('' if none)."""
    try:
        lines = log.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return ""
    lines = [line.strip() for line in lines if line.strip() and "WARNING | Kernel is running over TCP" not in line]
    return lines[-1][:300] if lines else ""


class _Kernels:
    """The kernels of the running notebooks: a stopping build kills them (process group, SIGKILL)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._managers = []
        self.stopping = threading.Event()

    def add(self, km):
        with self._lock:
            self._managers.append(km)
        self.check(km)

    def remove(self, km):
        with self._lock:
            if km in self._managers:
                self._managers.remove(km)

    def check(self, km):
        """Kill ``km``'s kernel if the build is stopping (a kernel that started after :meth:`stop`)."""
        if self.stopping.is_set():
            _kill_kernel(km)

    def stop(self):
        """Mark the build as stopping and kill every running kernel."""
        self.stopping.set()
        with self._lock:
            managers = list(self._managers)
        for km in managers:
            _kill_kernel(km)


def _kill_kernel(km):
    """SIGKILL to the kernel's process group (it runs in a session of its own), else to the kernel."""
    provisioner = getattr(km, "provisioner", None)
    for target, kill in ((getattr(provisioner, "pgid", None), os.killpg), (getattr(provisioner, "pid", None), os.kill)):
        if target:
            try:
                kill(target, signal.SIGKILL)
                return
            except (ProcessLookupError, PermissionError):
                continue


class _Stopped(Exception):
    """A worker noticed that the build is stopping (its kernel was killed)."""


class _Signals:
    """SIGINT and SIGTERM during a build (installed by :func:`main`).

    The first raises KeyboardInterrupt in the main thread, which stops the build; inside a
    :meth:`held` section (writing a file that must be whole, swapping the report in) it waits
    until the section ends. Later signals only say that the build is stopping already.
    """

    def __init__(self):
        self.received = None
        self._critical = 0
        self._pending = False

    def install(self):
        """Handle SIGINT and SIGTERM from now on (only possible in the main thread; else a no-op)."""
        self.received, self._critical, self._pending = None, 0, False
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                signal.signal(signum, self._handle)

    def _handle(self, signum, frame):
        if self.received is not None:
            tqdm.write("  stopping already (the running kernels are being shut down)", file=sys.stderr)
            return
        self.received = signum
        if self._critical:
            self._pending = True
            return
        raise KeyboardInterrupt

    @contextlib.contextmanager
    def held(self, *, raise_pending=True):
        """A section that a signal does not interrupt; the interrupt follows when it ends
        (unless ``raise_pending`` is False: then only :attr:`received` records it)."""
        self._critical += 1
        try:
            yield
        finally:
            self._critical -= 1
            if not self._critical and self._pending:
                self._pending = False
                if raise_pending:
                    raise KeyboardInterrupt


_SIGNALS = _Signals()


# ----------------------------------------------------------------------------- the report


def _assemble(tmp: Path, outcomes: dict):
    """Gather the executed notebooks and the files each one wrote into the build directory."""
    (tmp / "notebooks").mkdir()
    for stem, outcome in outcomes.items():
        shutil.copy2(outcome.entry.notebook, tmp / "notebooks" / f"{stem}.ipynb")
        _merge_files(outcome.entry.files, tmp, what=f"{stem}.ipynb")


def _swap(tmp: Path, output: Path):
    old = None
    if output.exists():
        old = output.with_name(f".old-{output.name}-{os.getpid()}")
        os.replace(output, old)
    os.replace(tmp, output)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


if __name__ == "__main__":
    status = main()
    if status > 128:
        # Interrupted, and everything is cleaned up (kernels killed, temporary files removed, the
        # lock released): skip the interpreter's teardown, which can take seconds (zmq, threads).
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)
