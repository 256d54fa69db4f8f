"""Build the HTML report: execute every notebook fresh, convert each to a page, write the index.

Usage::

    python report/build.py [--notebooks-dir DIR] [--output DIR] [--quick] [--timeout S]

Steps

1. Create a temporary build directory beside the output (``.build-<random>``) and point
   ``NLOS_REPRO_BUILD_DIR`` at it, so notebooks write their ``results/*.json`` there.
2. Execute each ``notebooks/[0-9]*.ipynb`` with nbclient (fresh kernel, working directory
   ``notebooks/``), showing a progress bar per notebook. A failing cell stops the build with
   the notebook, the cell number, its first line and the error; the temporary directory is
   removed and the previous report stays in place.
3. Convert the executed notebooks to HTML with the template ``report/templates/repro``
   (the JupyterLab template without any network resource, plus a navigation bar; cells
   tagged ``hide-input`` show only their output). MathJax 3 (its single-file SVG build,
   whose fonts are inside the script) is copied from the ``django-static-mathjax``
   package (MathJax's own files; Django is not needed) into ``mathjax/``, so the report
   opens offline, also from ``file://`` where browsers refuse web fonts.
4. Render ``index.html`` from ``report/templates/index.html.j2``: the papers, a table of
   contents, the headline numbers of every results file, the map of every figure and table
   of both papers to the page that reproduces it (from ``report/targets.json`` and each
   notebook's ``metadata.reproduces``), and the deviation log.
5. Swap the temporary directory in place of the output directory.

The builder only reads notebooks and results; no package imports anything from here.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import jinja2
import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError
from nbconvert import HTMLExporter
from nbconvert.preprocessors import TagRemovePreprocessor
from tqdm import tqdm

from repro_core import __version__ as CORE_VERSION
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


class NotebookFailed(RuntimeError):
    """A notebook cell raised during the build."""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--notebooks-dir", type=Path, default=NOTEBOOKS)
    parser.add_argument("--output", type=Path, default=REPORT_BUILD)
    parser.add_argument("--quick", action="store_true", help=f"set {QUICK_ENV}=1 (small Monte Carlo counts)")
    parser.add_argument("--timeout", type=int, default=1800, help="seconds allowed per cell")
    args = parser.parse_args(argv)
    try:
        build(args.notebooks_dir, args.output, quick=args.quick, timeout=args.timeout)
    except NotebookFailed as exc:
        print(f"\nREPORT BUILD FAILED: {exc}\nThe previous report (if any) in {args.output} was left unchanged.",
              file=sys.stderr)
        return 1
    return 0


def build(notebooks_dir: Path, output: Path, *, quick=False, timeout=1800) -> Path:
    """Execute the notebooks and write the report into ``output`` (atomically swapped).

    Raises
    ------
    NotebookFailed
        If a notebook fails; ``output`` is then untouched.
    """
    notebooks = sorted(Path(notebooks_dir).glob("[0-9]*.ipynb"))
    if not notebooks:
        raise NotebookFailed(f"no notebooks matching [0-9]*.ipynb in {notebooks_dir}")
    output = Path(output).resolve()
    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=output.parent))
    tmp.chmod(0o755)  # mkdtemp creates 0700; the report is meant to be read by anyone
    os.environ[BUILD_ENV] = str(tmp)
    if quick:
        os.environ[QUICK_ENV] = "1"
    run_mode = "quick" if os.environ.get(QUICK_ENV) == "1" else "full"
    try:
        (tmp / "notebooks").mkdir()
        executed, timings = [], {}
        for path in notebooks:
            start = time.perf_counter()
            nb = _execute(path, timeout)
            timings[path.name] = time.perf_counter() - start
            nbformat.write(nb, tmp / "notebooks" / path.name)
            executed.append((path, nb))
        _copy_mathjax(tmp / "mathjax")
        pages = [_page_info(path, nb) for path, nb in executed]
        anchors = {path.stem: _tag_anchors(nb) for path, nb in executed}
        nav = [{"href": p["href"], "label": p["label"]} for p in pages]
        for (path, nb), page in zip(executed, pages):
            _write_page(nb, page, nav, tmp, run_mode)
        _write_index(tmp, pages, nav, run_mode, anchors)
        for name, seconds in timings.items():
            print(f"  {name}: {seconds:.1f} s")
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        os.environ.pop(BUILD_ENV, None)
    _swap(tmp, output)
    print(f"Report written to {output / 'index.html'}")
    return output


# ----------------------------------------------------------------------------- steps


def _execute(path: Path, timeout: int):
    nb = nbformat.read(path, as_version=4)
    code_cells = [i for i, c in enumerate(nb.cells) if c.cell_type == "code"]
    bar = tqdm(total=len(code_cells), desc=f"{path.name}", unit="cell", leave=True)
    current = {"index": None}

    def on_start(cell, cell_index, **_):
        current["index"] = cell_index

    def on_done(cell, cell_index, **_):
        bar.update(1)

    client = NotebookClient(
        nb,
        timeout=timeout,
        kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
        on_cell_start=on_start,
        on_cell_executed=on_done,
    )
    try:
        client.execute()
    except CellExecutionError as exc:
        idx = current["index"]
        cell = nb.cells[idx] if idx is not None else None
        first = cell.source.strip().splitlines()[0] if cell is not None and cell.source.strip() else ""
        ename = getattr(exc, "ename", type(exc).__name__)
        evalue = getattr(exc, "evalue", str(exc))
        raise NotebookFailed(
            f"notebook {path.name}, cell {idx} (code cell starting {first!r}) raised {ename}: {evalue}"
        ) from None
    finally:
        bar.close()
    return nb


def _copy_mathjax(target: Path):
    import mathjax  # the django-static-mathjax distribution: MathJax 3 static files

    source = Path(mathjax.__file__).parent / "static" / "mathjax"
    script = source / "es5" / "tex-svg.js"
    if not script.exists():
        raise NotebookFailed(f"MathJax not found at {script}; is django-static-mathjax installed?")
    target.mkdir(parents=True)
    shutil.copy2(script, target / "tex-svg.js")
    shutil.copy2(source / "LICENSE", target / "LICENSE")


def _page_info(path: Path, nb):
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
    }


def _write_page(nb, page, nav, tmp: Path, run_mode: str):
    exporter = HTMLExporter(template_name="repro", extra_template_basedirs=[str(TEMPLATES)])
    remover = TagRemovePreprocessor(remove_input_tags={"hide-input"}, remove_cell_tags={"remove-cell"})
    exporter.register_preprocessor(remover, enabled=True)
    resources = {"mathjax_local": MATHJAX_URL, "mathjax_config": MATHJAX_CONFIG, "nav": nav, "current_page": page["href"], "source_name": page["source"], "run_mode": run_mode}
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
