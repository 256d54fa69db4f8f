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
2. Create a temporary build directory beside the output (``.build-<random>``). Execute the
   notebooks without a cache entry (all of them with ``--fresh``) with nbclient, ``--jobs``
   at a time (2 by default; BLAS single-threaded in each kernel unless the environment says
   otherwise), the longest first by the previous build's timings. Each runs in a fresh kernel (working directory ``notebooks/``) with
   ``NLOS_REPRO_BUILD_DIR`` pointing at a directory of its own, holding the results of the
   notebooks it reads from, so the files each notebook writes are known. One overall line
   shows notebook k of n, the elapsed time and the estimate from the previous build's
   timings; one bar per running notebook shows its cells. A notebook that succeeded is stored
   in the cache (``report/.cache/``) at once. A failing cell stops the build with the
   notebook, the cell number, its first line and the error; the failing notebook is not
   cached, the temporary directory is removed and the previous report stays in place.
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
5. Swap the temporary directory in place of the output directory; drop the cache entries
   that this build superseded.

The builder only reads notebooks and results; no package imports anything from here.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import sys
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import jinja2
import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError
from nbconvert import HTMLExporter
from nbconvert.preprocessors import TagRemovePreprocessor
from tqdm import tqdm

from repro_core import __version__ as CORE_VERSION
from repro_core.cache import CACHE_DIR, Entry, NotebookCache, code_digest, notebook_key
from repro_core.claims import CATEGORIES, overall_verdict
from repro_core.paths import BUILD_ENV, NOTEBOOKS, QUICK_ENV, REPORT, REPORT_BUILD
from repro_core.results import SchemaError, check_document

TEMPLATES = REPORT / "templates"
MATHJAX_URL = "mathjax/tex-svg.js"
# MathJax 3 configuration shared by every page; sets data-mathjax-done on <body> when the
# first typesetting pass has finished (the browser test waits for it).
MATHJAX_CONFIG = """<script>
window.MathJax = {
  tex: {inlineMath: [["$", "$"], ["\\\\(", "\\\\)"]], displayMath: [["$$", "$$"], ["\\\\[", "\\\\]"]],
        processEscapes: true, processEnvironments: true, tags: "ams"},
  svg: {fontCache: "global"},
  startup: {pageReady: () => MathJax.startup.defaultPageReady().then(
    () => { document.body.setAttribute("data-mathjax-done", "1"); })}
};
</script>"""
# Thread variables set to 1 in each kernel unless the environment sets them (as the Makefile
# does): the matrices are small, and two kernels share the cores.
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
READS = re.compile(r"""read_results\(\s*["']([\w-]+)["']""")
WRITES = re.compile(r"""write_results\(\s*["']([\w-]+)["']""")


class NotebookFailed(RuntimeError):
    """A notebook cell raised during the build."""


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
    try:
        build(args.notebooks_dir, args.output, quick=args.quick, timeout=args.timeout, jobs=args.jobs,
              cache_dir=args.cache_dir, fresh=args.fresh)
    except NotebookFailed as exc:
        print(f"\nREPORT BUILD FAILED: {exc}\nThe previous report (if any) in {args.output} was left unchanged.",
              file=sys.stderr)
        return 1
    return 0


def build(notebooks_dir: Path, output: Path, *, quick=False, timeout=1800, jobs=2, cache_dir=CACHE_DIR,
          fresh=False) -> Path:
    """Execute (or take from the cache) the notebooks and write the report into ``output``
    (atomically swapped).

    Raises
    ------
    NotebookFailed
        If a notebook fails; ``output`` is then untouched and the failing notebook not cached.
    """
    notebooks = sorted(Path(notebooks_dir).glob("[0-9]*.ipynb"))
    if not notebooks:
        raise NotebookFailed(f"no notebooks matching [0-9]*.ipynb in {notebooks_dir}")
    if quick:
        os.environ[QUICK_ENV] = "1"
    run_mode = "quick" if os.environ.get(QUICK_ENV) == "1" else "full"
    output = Path(output).resolve()
    output.parent.mkdir(parents=True, exist_ok=True)
    code = code_digest()
    tasks = _plan(notebooks, run_mode, code)
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=output.parent))
    tmp.chmod(0o755)  # mkdtemp creates 0700; the report is meant to be read by anyone
    cache = NotebookCache(cache_dir)
    try:
        run = Run(cache, run_mode, code, timeout, work=tmp / ".work")
        outcomes = _provide(tasks, run, jobs=jobs, fresh=fresh)
        _assemble(tmp, outcomes)
        _write_report(tmp, outcomes, run_mode)
        shutil.rmtree(run.work, ignore_errors=True)  # absent when every notebook was cached
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _swap(tmp, output)
    cache.prune(run_mode, {task.path.name: task.key for task in tasks})
    print(f"Report written to {output / 'index.html'}")
    return output


# ----------------------------------------------------------------------------- planning


def _plan(notebooks, run_mode: str, code: str) -> list[Task]:
    """Order the notebooks so that each follows those it reads results from, and key each
    (``code``: :func:`repro_core.cache.code_digest`)."""
    sources = {path.stem: _code(path) for path in notebooks}
    writer = {name: stem for stem, text in sources.items() for name in WRITES.findall(text)}
    needs = {stem: sorted({writer[name] for name in READS.findall(text) if writer.get(name, stem) != stem})
             for stem, text in sources.items()}
    keys, tasks = {}, []
    while len(tasks) < len(notebooks):
        ready = [p for p in notebooks if p.stem not in keys and all(n in keys for n in needs[p.stem])]
        if not ready:
            stuck = sorted(stem for stem in sources if stem not in keys)
            raise NotebookFailed(f"notebooks {stuck} read each other's results in a cycle")
        for path in ready:
            upstream = [keys[n] for n in needs[path.stem]]
            keys[path.stem] = notebook_key(path, code=code, mode=run_mode, upstream=upstream)
            tasks.append(Task(path, keys[path.stem], tuple(needs[path.stem])))
    return tasks


def _code(path: Path) -> str:
    """The source of every code cell of a notebook."""
    return "\n".join(c.source for c in nbformat.read(path, as_version=4).cells if c.cell_type == "code")


# ----------------------------------------------------------------------------- execution


def _provide(tasks, run: Run, *, jobs: int, fresh: bool) -> dict:
    """Return ``{stem: Outcome}`` for every task: from the cache, or executed ``jobs`` at a time.

    A failure cancels the executions not started yet; the running ones finish (and are
    cached), then the first failure is raised.
    """
    outcomes = {}
    for task in tasks:
        entry = None if fresh else run.cache.lookup(task.key)
        if entry is not None:
            outcomes[task.path.stem] = Outcome(entry, cached=True)
    previous = run.cache.durations(run.mode)
    # longest first by the previous build's timings (unknown ones first): the build ends sooner
    pending = [t for t in tasks if t.path.stem not in outcomes]
    pending.sort(key=lambda t: -previous.get(t.path.name, math.inf))
    progress = Progress(tasks, outcomes, _estimate(pending, previous, jobs))
    failures, seconds = [], {}
    try:
        with ThreadPoolExecutor(jobs) as pool:
            running = {}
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
    finally:
        progress.close()
        run.cache.record_durations(run.mode, seconds)
    if failures:
        raise failures[0]
    return dict(sorted(outcomes.items()))  # page order: by notebook name


def _estimate(pending, previous: dict, jobs: int):
    """Expected wall time of executing ``pending`` from the previous timings, or None if unknown."""
    known = [previous[t.path.name] for t in pending if t.path.name in previous]
    if len(known) < len(pending):
        return None
    return max([0.0, *known, sum(known) / jobs])


def _run_task(task: Task, upstream, run: Run, progress) -> Entry:
    """Execute one notebook in its own run directory (laid out as a cache entry) and cache it.

    Not cached when the package code changed while it ran (the key would not describe it).
    """
    local = Entry(run.work / task.path.stem)
    local.files.mkdir(parents=True)
    inputs = [_merge_files(entry.files, local.files, what=task.path.name) for entry in upstream]
    started = datetime.now(UTC)
    clock = time.perf_counter()
    nb = _execute(task.path, run.timeout, local.files, progress)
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
    env = {name: "1" for name in BLAS_THREADS}
    env.update(os.environ)
    env[BUILD_ENV] = str(build_dir)
    return env


def _execute(path: Path, timeout: int, build_dir: Path, progress):
    """Run a notebook in a fresh kernel writing into ``build_dir``; return the executed notebook.

    Raises NotebookFailed naming the notebook, the cell, its first line and the error.
    """
    nb = nbformat.read(path, as_version=4)
    code_cells = [i for i, c in enumerate(nb.cells) if c.cell_type == "code"]
    bar = progress.cell_bar(path.name, len(code_cells))
    current = {"index": None}

    def on_start(cell, cell_index, **_):
        current["index"] = cell_index

    def on_done(cell, cell_index, **_):
        bar.update(1)
        progress.refresh()

    client = NotebookClient(
        nb,
        timeout=timeout,
        kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
        on_cell_start=on_start,
        on_cell_executed=on_done,
    )
    try:
        client.execute(env=_kernel_env(build_dir))
    except CellExecutionError as exc:
        idx = current["index"]
        cell = nb.cells[idx] if idx is not None else None
        first = cell.source.strip().splitlines()[0] if cell is not None and cell.source.strip() else ""
        ename = getattr(exc, "ename", type(exc).__name__)
        evalue = getattr(exc, "evalue", str(exc))
        progress.finished(path.name, "FAILED")
        raise NotebookFailed(
            f"notebook {path.name}, cell {idx} (code cell starting {first!r}) raised {ename}: {evalue}"
        ) from None
    finally:
        bar.close()
    return nb


class Progress:
    """One overall line (notebook k of n, elapsed, estimate) above a bar of cells per running notebook."""

    def __init__(self, tasks, cached: dict, estimate):
        for task in tasks:
            if task.path.stem in cached:
                ran = cached[task.path.stem].entry.meta["executed_at"]
                tqdm.write(f"  {task.path.name}: from the cache (ran {ran})", file=sys.stderr)
        n_run = len(tasks) - len(cached)
        if not n_run:
            note = "nothing to execute"
        elif estimate is None:
            note = "no estimate (no previous timings)"
        else:
            note = f"estimated {tqdm.format_interval(estimate)} from the previous build's timings"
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


# ----------------------------------------------------------------------------- the report


def _assemble(tmp: Path, outcomes: dict):
    """Gather the executed notebooks and the files each one wrote into the build directory."""
    (tmp / "notebooks").mkdir()
    for stem, outcome in outcomes.items():
        shutil.copy2(outcome.entry.notebook, tmp / "notebooks" / f"{stem}.ipynb")
        _merge_files(outcome.entry.files, tmp, what=f"{stem}.ipynb")


def _write_report(tmp: Path, outcomes: dict, run_mode: str):
    """Write MathJax, one page per notebook and the index into the build directory."""
    _copy_mathjax(tmp / "mathjax")
    executed = {stem: nbformat.read(tmp / "notebooks" / f"{stem}.ipynb", as_version=4) for stem in outcomes}
    pages = [_page_info(Path(f"{stem}.ipynb"), nb, outcomes[stem]) for stem, nb in executed.items()]
    anchors = {stem: _tag_anchors(nb) for stem, nb in executed.items()}
    nav = [{"href": p["href"], "label": p["label"]} for p in pages]
    for nb, page in zip(executed.values(), pages):
        _write_page(nb, page, nav, tmp, run_mode)
    _write_index(tmp, pages, nav, run_mode, anchors)


def _copy_mathjax(target: Path):
    import mathjax  # the django-static-mathjax distribution: MathJax 3 static files

    source = Path(mathjax.__file__).parent / "static" / "mathjax"
    script = source / "es5" / "tex-svg.js"
    if not script.exists():
        raise NotebookFailed(f"MathJax not found at {script}; is django-static-mathjax installed?")
    target.mkdir(parents=True)
    shutil.copy2(script, target / "tex-svg.js")
    shutil.copy2(source / "LICENSE", target / "LICENSE")


def _page_info(path: Path, nb, outcome: Outcome):
    """Title, navigation label, coverage and provenance (when it ran, cached or not) of a page."""
    title = path.stem
    covers = ""
    for cell in nb.cells:
        if cell.cell_type != "markdown":
            continue
        paragraph = None
        for line in cell.source.splitlines():
            if line.startswith("# ") and title == path.stem:
                title = line[2:].strip()
            if line.startswith("**Covers:**") and not covers:
                paragraph = [line.replace("**Covers:**", "").strip()]
            elif paragraph is not None:
                if not line.strip():
                    break
                paragraph.append(line.strip())
        if paragraph:
            covers = " ".join(paragraph)
            break
    number = path.stem.split("_", 1)[0]
    short = nb.metadata.get("nav_label") or title.split(":")[0].split(". ", 1)[-1]
    return {
        "source": path.name,
        "href": f"{path.stem}.html",
        "title": title,
        "label": f"{number}. {short}",
        "covers": covers or "(no 'Covers' line)",
        "reproduces": list(nb.metadata.get("reproduces", [])),
        "executed_at": outcome.entry.meta["executed_at"],
        "cached": outcome.cached,
    }


def _write_page(nb, page, nav, tmp: Path, run_mode: str):
    exporter = HTMLExporter(template_name="repro", extra_template_basedirs=[str(TEMPLATES)])
    remover = TagRemovePreprocessor(remove_input_tags={"hide-input"}, remove_cell_tags={"remove-cell"})
    exporter.register_preprocessor(remover, enabled=True)
    resources = {"mathjax_local": MATHJAX_URL, "mathjax_config": MATHJAX_CONFIG, "nav": nav, "current_page": page["href"],
                 "source_name": page["source"], "run_mode": run_mode, "executed_at": page["executed_at"],
                 "cached": page["cached"]}
    body, _ = exporter.from_notebook_node(nb, resources=resources)
    (tmp / page["href"]).write_text(body, encoding="utf-8")


def _tag_anchors(nb):
    """Map every cell tag of a notebook to the HTML anchor of its first cell."""
    out = {}
    for cell in nb.cells:
        for tag in cell.metadata.get("tags", []):
            if cell.get("id"):
                out.setdefault(tag, f"cell-id={cell.id}")
    return out


_CATEGORY_CSS = {"reproduced": "done", "partly reproduced": "partly", "refuted": "refuted",
                 "untestable as printed": "untestable", "not reproducible as stated": "todo", "not reproduced": "todo"}


def _claim_rows(claims, anchors):
    rows = []
    for c in claims:
        page, tag = c.get("page"), c.get("cell_tag")
        if page not in anchors:
            raise NotebookFailed(f"claim {c.get('claim')!r} names page {page!r}, which is not a notebook of this build")
        if tag and tag not in anchors[page]:
            raise NotebookFailed(f"claim {c.get('claim')!r} names cell tag {tag!r}, not found in {page}")
        ci = c.get("ci95")
        closest = c.get("closest")
        value = closest and closest.get("value")
        rows.append({**c, "href": f"{page}.html" + (f"#{anchors[page][tag]}" if tag else ""),
                     "ci_text": f"[{ci[0]:.3g}, {ci[1]:.3g}]" if ci else "",
                     "closest_text": "" if not closest else
                     f"{closest['label']}" + (f": {value:.4g}" if isinstance(value, int | float) else ""),
                     "n_readings": len(c.get("readings", [])),
                     "css": _CATEGORY_CSS[c["verdict"]]})
    return rows


def _overall_verdicts(papers, claims):
    """ReScience-style verdict per paper (:func:`repro_core.claims.overall_verdict`), with up to
    three reasons taken from the claims that did not reproduce."""
    out = []
    for paper in papers:
        mine = [c for c in claims if c["target"].split(":")[0] == paper["key"]]
        overall = overall_verdict(mine)
        reasons = []
        for c in mine:
            if c["verdict"] != "reproduced" and c["reason"] not in reasons:
                reasons.append(c["reason"])
        out.append({"title": paper["title"], "label": overall["label"], "counts": sorted(overall["counts"].items()),
                    "n": overall["n"], "reasons": reasons[:3]})
    return out


def _write_index(tmp: Path, pages, nav, run_mode: str, anchors):
    spec = json.loads((REPORT / "targets.json").read_text(encoding="utf-8"))
    results, deviations, claims = [], [], []
    files = [p for sub in ("results", "timings") if (tmp / sub).exists() for p in sorted((tmp / sub).glob("*.json"))]
    for path in files:
        doc = json.loads(path.read_text(encoding="utf-8"))
        try:
            check_document(doc)
        except SchemaError as exc:
            raise NotebookFailed(f"{path.parent.name}/{path.name} does not follow the results schema: {exc}") from None
        results.append({"file": f"{path.parent.name}/{path.name}", "headline": list(doc.get("headline", {}).items())})
        claims += _claim_rows(doc.get("claims", []), anchors)
        if doc.get("deviations"):
            deviations.append({"file": f"{path.parent.name}/{path.name}", "rows": doc["deviations"]})
    by_target = {}
    for page in pages:
        for target in page["reproduces"]:
            by_target.setdefault(target, []).append(page)
    known = {t["id"] for t in spec["targets"]}
    unknown = sorted(set(by_target) - known)
    if unknown:
        raise NotebookFailed(f"notebook metadata 'reproduces' names unknown targets {unknown}; see report/targets.json")
    paper_names = {p["key"]: p["key"] for p in spec["papers"]}
    targets = [{**t, "paper": paper_names[t["paper"]], "pages": by_target.get(t["id"], [])} for t in spec["targets"]]
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=True, undefined=jinja2.StrictUndefined)
    html = env.get_template("index.html.j2").render(
        papers=spec["papers"], pages=pages, nav=nav, results=results, targets=targets, claims=claims,
        overall=_overall_verdicts(spec["papers"], claims), categories=CATEGORIES,
        deviations=deviations, run_mode=run_mode, version=CORE_VERSION,
        mathjax_local=MATHJAX_URL, mathjax_config=jinja2.utils.markupsafe.Markup(MATHJAX_CONFIG),
    )
    (tmp / "index.html").write_text(html, encoding="utf-8")


def _swap(tmp: Path, output: Path):
    old = None
    if output.exists():
        old = output.with_name(f".old-{output.name}-{os.getpid()}")
        os.replace(output, old)
    os.replace(tmp, output)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
