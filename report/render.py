"""Render the report from executed notebooks: one HTML page per notebook and the index.

:func:`write_report` is called by ``report/build.py`` once every notebook has been executed
(or taken from the cache) and gathered, with the files it wrote, into the build directory.
It only reads notebooks and results files; it executes nothing.

Pages: the JupyterLab stylesheet and the report's own CSS/JS are written once into
``static/`` and linked from every page. Before conversion the outputs are cleaned
(:func:`clean_outputs`: no file-system paths, no pandas ``Name: ..., dtype`` footers); after
it each page gets a table of contents of its headings, left-aligned text cells in tables and
right-aligned numbers (:func:`finish_page`).
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import jinja2
import nbformat
from bs4 import BeautifulSoup
from nbconvert import HTMLExporter
from nbconvert.preprocessors import TagRemovePreprocessor

from repro_core import __version__ as CORE_VERSION
from repro_core.cache import MATPLOTLIBRC as _MATPLOTLIBRC
from repro_core.paths import REPORT
from repro_core.results import SchemaError, check_document

import front  # report/front.py: verdicts, sentences and tables of the front page

__all__ = ["ReportError", "write_report", "clean_outputs", "finish_page"]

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


class ReportError(RuntimeError):
    """The executed notebooks or their results cannot be rendered (a broken link, a bad file)."""




#: The report's one matplotlib style (every kernel gets it through ``MATPLOTLIBRC``).
MATPLOTLIBRC = _MATPLOTLIBRC
#: Screen pixels per inch of figure at which the pages show every PNG figure.
DISPLAY_PX_PER_INCH = 96  # the CSS inch: a font of s pt in a figure shows at s CSS pt
_LAB_CSS = ("index.css", "theme-light.css")
# the lab template's own small additions, kept in the shared stylesheet
_LAB_EXTRA_CSS = """
* { -webkit-print-color-adjust: exact; }
a.anchor-link { display: none; }
.jp-InputArea { overflow: hidden; }
.jp-InputArea-editor { overflow: hidden; }
.cm-editor.cm-s-jupyter .highlight pre { padding: var(--jp-code-padding) 4px; margin: 0; font-family: inherit;
  font-size: inherit; line-height: inherit; color: inherit; }
.jp-OutputArea-output pre { line-height: inherit; font-family: inherit; }
.jp-RenderedText pre { color: var(--jp-content-font-color1); font-size: var(--jp-code-font-size); }
.jp-Collapser { display: none; }
@page { margin: 0.5in; }
@media print { .jp-Cell-inputWrapper, .jp-Cell-outputWrapper { display: block; } }
"""


def write_report(tmp: Path, outcomes: dict, run_mode: str):
    """Write MathJax, the shared stylesheets, one page per notebook and the index into ``tmp``.

    ``tmp/notebooks/<stem>.ipynb`` are the executed notebooks (linked from their pages) and
    ``tmp/results``, ``tmp/timings`` the files they wrote; ``outcomes`` maps each stem to its
    cache outcome (``entry.meta["executed_at"]``, ``cached``).
    """
    _copy_mathjax(tmp / "mathjax")
    _write_static(tmp / "static")
    executed = {stem: nbformat.read(tmp / "notebooks" / f"{stem}.ipynb", as_version=4) for stem in outcomes}
    pages = [_page_info(Path(f"{stem}.ipynb"), nb, outcomes[stem]) for stem, nb in executed.items()]
    anchors = {stem: _tag_anchors(nb) for stem, nb in executed.items()}
    nav = [{"href": p["href"], "label": p["label"]} for p in pages]
    for k, (nb, page) in enumerate(zip(executed.values(), pages)):
        pager = {"prev": nav[k - 1] if k > 0 else None, "next": nav[k + 1] if k + 1 < len(nav) else None}
        _write_page(nb, page, nav, pager, tmp, run_mode)
    _write_index(tmp, pages, nav, run_mode, anchors)


def clean_outputs(nb):
    """Clean the outputs of an executed notebook in place before it becomes a page.

    File-system paths become paths relative to the report (``results/x.json``) or the
    repository; ``PosixPath('...')`` becomes the quoted path; an exception's repr
    (``SolverError('...')``) becomes ``SolverError: ...``; pandas ``Name: ..., dtype: ...``
    footers are dropped; PNG figures get the display width of :data:`DISPLAY_PX_PER_INCH`.
    A cell tagged ``hide-input`` whose outputs are only text keeps its input (hidden by the
    page's code toggle like every other input), so no text output appears without its code.
    Returns ``nb``.
    """
    for cell in nb.cells:
        tags = cell.get("metadata", {}).get("tags", [])
        if cell.get("outputs") and not all(_text_only(o) for o in cell.outputs):
            # a figure cell: drop the repr of the last matplotlib call (``[Text(...)]``), which says nothing
            cell.outputs = [o for o in cell.outputs if not (_text_only(o) and _MPL_REPR.match(_plain(o)))]
        if "hide-input" in tags and cell.get("outputs") and all(_text_only(o) for o in cell.outputs):
            cell.metadata["tags"] = [t for t in tags if t != "hide-input"]
        for out in cell.get("outputs", []):
            if "text" in out:
                out["text"] = _scrub(out["text"], plain=True)
            data = out.get("data", {})
            for mime in ("text/plain", "text/html", "text/markdown", "text/latex"):
                if mime in data:
                    text = data[mime] if isinstance(data[mime], str) else "".join(data[mime])
                    data[mime] = _scrub(text, plain=mime == "text/plain")
            if "image/png" in data:
                meta = out.setdefault("metadata", {}).setdefault("image/png", {})
                if "width" not in meta:
                    inches = _png_inches(data["image/png"])
                    if inches:
                        meta["width"] = round(inches * DISPLAY_PX_PER_INCH)
    return nb


def finish_page(html: str) -> str:
    """Post-process a converted page: the table of contents of its headings, and numbers in
    table cells marked ``num`` (right-aligned; text cells are left-aligned by the stylesheet)."""
    soup = BeautifulSoup(html, "html.parser")
    items = []
    for h in soup.select(".jp-MarkdownCell h1, .jp-MarkdownCell h2, .jp-MarkdownCell h3, .jp-MarkdownCell p > strong"):
        if h.name == "strong":  # a figure caption: **Figure N.k.** ...
            number = _FIGURE.match(h.get_text(strip=True))
            if not number or h.parent.get("id") or h.previous_sibling not in (None, ""):
                continue
            h.parent["id"] = f"figure-{number.group(1)}"
            items.append(("fig", h.parent["id"], f"Figure {number.group(1)}"))
            continue
        if not h.get("id"):
            continue
        text = h.get_text(" ", strip=True).rstrip("¶").strip()
        items.append((h.name, h["id"], text))
    for td in soup.select(".jp-OutputArea-output td"):
        if _NUMBER.match(td.get_text(strip=True)):
            td["class"] = [*td.get("class", []), "num"]
    html = str(soup)
    toc = ""
    if items:
        lis = "".join(f'<li class="{name}"><a href="#{_attr(hid)}">{_text(text)}</a></li>'
                      for name, hid, text in items if name != "h1")
        toc = (f'<details class="repro-toc" id="repro-toc" open><summary>Contents of this page</summary>'
               f'<ul>{lis}</ul></details>')
    return html.replace("<!-- repro-toc -->", toc, 1)


def _copy_mathjax(target: Path):
    import mathjax  # the django-static-mathjax distribution: MathJax 3 static files

    source = Path(mathjax.__file__).parent / "static" / "mathjax"
    script = source / "es5" / "tex-svg.js"
    if not script.exists():
        raise ReportError(f"MathJax not found at {script}; is django-static-mathjax installed?")
    target.mkdir(parents=True)
    shutil.copy2(script, target / "tex-svg.js")
    shutil.copy2(source / "LICENSE", target / "LICENSE")


def _write_static(target: Path):
    """The JupyterLab stylesheet (light theme) and the report's CSS and JS, once for all pages."""
    import jupyter_core.paths

    lab = next((Path(d) / "lab" / "static" for d in jupyter_core.paths.jupyter_path("nbconvert", "templates")
                if (Path(d) / "lab" / "static" / "index.css").exists()), None)
    if lab is None:
        raise ReportError("the JupyterLab template of nbconvert (lab/static/index.css) was not found")
    target.mkdir(parents=True)
    css = "\n".join((lab / name).read_text(encoding="utf-8") for name in _LAB_CSS) + _LAB_EXTRA_CSS
    (target / "jupyterlab.css").write_text(css, encoding="utf-8")
    shutil.copy2(TEMPLATES / "report.css", target / "report.css")
    shutil.copy2(TEMPLATES / "report.js", target / "report.js")


def _page_info(path: Path, nb, outcome):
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


def _write_page(nb, page, nav, pager, tmp: Path, run_mode: str):
    exporter = HTMLExporter(template_name="repro", extra_template_basedirs=[str(TEMPLATES)])
    remover = TagRemovePreprocessor(remove_input_tags={"hide-input"}, remove_cell_tags={"remove-cell"})
    exporter.register_preprocessor(remover, enabled=True)
    resources = {"mathjax_local": MATHJAX_URL, "mathjax_config": MATHJAX_CONFIG, "nav": nav, "current_page": page["href"],
                 "source_name": page["source"], "run_mode": run_mode, "executed_at": page["executed_at"],
                 "cached": page["cached"], **pager}
    body, _ = exporter.from_notebook_node(clean_outputs(nbformat.from_dict(nb)), resources=resources)
    (tmp / page["href"]).write_text(finish_page(body), encoding="utf-8")


def _tag_anchors(nb):
    """Map every cell tag of a notebook to the HTML anchor of its first cell."""
    out = {}
    for cell in nb.cells:
        for tag in cell.metadata.get("tags", []):
            if cell.get("id"):
                out.setdefault(tag, f"cell-id={cell.id}")
    return out


_CATEGORY_CSS = front.CATEGORY_CSS


def _claim_rows(claims, anchors):
    rows = []
    for c in claims:
        page, tag = c.get("page"), c.get("cell_tag")
        if page not in anchors:
            raise ReportError(f"claim {c.get('claim')!r} names page {page!r}, which is not a notebook of this build")
        if tag and tag not in anchors[page]:
            raise ReportError(f"claim {c.get('claim')!r} names cell tag {tag!r}, not found in {page}")
        ci = c.get("ci95")
        closest = c.get("closest")
        value = closest and closest.get("value")
        ci_text = f"[{ci[0]:.3g}, {ci[1]:.3g}]" if ci else ""
        rows.append({**c, "main": bool(c.get("main", False)),
                     "href": f"{page}.html" + (f"#{anchors[page][tag]}" if tag else ""),
                     "ci_text": "" if "[" in (c.get("ours") or "") else ci_text,
                     "closest_text": "" if not closest else
                     f"{closest['label']}" + (f": {value:.4g}" if isinstance(value, int | float) else ""),
                     "n_readings": len(c.get("readings", [])),
                     "short": front.short_reason(c), "claim_short": front.short_claim(c["claim"]),
                     "ours_short": front.short_ours(c.get("ours") or ""),
                     "paper_short": front.short_ours(c.get("paper_value") or "", limit=28),
                     "css": _CATEGORY_CSS[c["verdict"]]})
    return rows


def _overall_verdicts(papers, claims):
    """Per paper: the verdict from its main claims (:func:`repro_core.claims.overall_verdict`
    with ``main_only``) and the plain sentences of :func:`front.paper_summary`."""
    out = []
    for paper in papers:
        mine = [c for c in claims if c["target"].split(":")[0] == paper["key"]]
        summary = front.paper_summary(mine, paper["short"])
        out.append({"key": paper["key"], "title": paper["title"], "short": paper["short"], **summary,
                    "counts": sorted(summary["counts"].items(), key=lambda kv: -kv[1])})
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
            raise ReportError(f"{path.parent.name}/{path.name} does not follow the results schema: {exc}") from None
        results.append({"file": f"{path.parent.name}/{path.name}", "headline": list(doc.get("headline", {}).items())})
        claims += _claim_rows(doc.get("claims", []), anchors)
        if doc.get("deviations"):
            deviations.append({"file": f"{path.parent.name}/{path.name}", "rows": doc["deviations"]})
    try:
        front.check_unique(claims)
    except ValueError as exc:
        raise ReportError(str(exc)) from None
    by_target = {}
    for page in pages:
        for target in page["reproduces"]:
            by_target.setdefault(target, []).append(page)
    known = {t["id"] for t in spec["targets"]}
    unknown = sorted(set(by_target) - known)
    if unknown:
        raise ReportError(f"notebook metadata 'reproduces' names unknown targets {unknown}; see report/targets.json")
    short = {p["key"]: p["short"] for p in spec["papers"]}
    targets = [{**t, "paper_short": short[t["paper"]], "pages": by_target.get(t["id"], [])} for t in spec["targets"]]
    order = {t["id"]: k for k, t in enumerate(spec["targets"])}
    main = sorted((c for c in claims if c["main"]), key=lambda c: (c["target"].split(":")[0] != spec["papers"][0]["key"],
                                                                    order.get(c["target"], 1e9)))
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=True, undefined=jinja2.StrictUndefined)
    html = env.get_template("index.html.j2").render(
        papers=spec["papers"], short=short, pages=pages, nav=nav, results=results, targets=targets, claims=claims,
        main_claims=main, grouped=front.group_rows([c for c in claims if not c["main"]], spec["targets"]),
        overall=_overall_verdicts(spec["papers"], claims), glossary=front.glossary(),
        references=spec.get("references", []),
        deviations=deviations, run_mode=run_mode, version=CORE_VERSION,
        mathjax_local=MATHJAX_URL, mathjax_config=jinja2.utils.markupsafe.Markup(MATHJAX_CONFIG),
    )
    (tmp / "index.html").write_text(html, encoding="utf-8")


# ----------------------------------------------------------------------------- private helpers

_FIGURE = re.compile(r"^Figure (\d+\.\d+)\.$")
_NUMBER = re.compile(r"^[-+−]?(\d[\d,]*\.?\d*|\.\d+)(e[-+]?\d+)?\s*%?$|^(nan|NaN|inf|-inf|None|True|False)$", re.I)
_PATHLIKE = re.compile(r"""(?:Posix|Windows|Pure)?Path\((['"])(.*?)\1\)""")
_ABS_PATH = re.compile(r"""(?<![\w:/.)\]>-])(/(?:[\w.+@~-]+/)+[\w.+@~-]*)""")
_BUILD_TAIL = re.compile(r"/\.build-[\w]+/(?:\.work/[\w.-]+/files/)?|/\.cache/entries/[\w]+/files/|/files/(?=results/|timings/)")
_EXC_REPR = re.compile(r"""\b(\w+(?:Error|Exception))\((['"])(.*?)(?:\2\)|(?=<|\n|$))""")
_MPL_REPR = re.compile(r"^\s*\[?\s*(?:<matplotlib\.|Text\(|<Figure size|Line2D\()")
_DTYPE_FOOTER = re.compile(r"^(?:Name: .*, )?(?:Length: \d+, )?dtype: \w+\s*$\n?", re.M)


def _scrub(text: str, *, plain: bool) -> str:
    """No file-system path and no pandas dtype footer in an output (see :func:`clean_outputs`)."""
    text = _PATHLIKE.sub(lambda m: repr(m.group(2)), text)
    text = _EXC_REPR.sub(lambda m: f"{m.group(1)}: {m.group(3)}", text)  # SolverError('x') -> SolverError: x
    text = _ABS_PATH.sub(lambda m: _relative(m.group(1)), text)
    if plain:
        text = _DTYPE_FOOTER.sub("", text)
    return text


def _relative(path: str) -> str:
    """A path as the reader of the report needs it: relative to the report or the repository."""
    root = str(REPORT.parent) + "/"
    hit = _BUILD_TAIL.search(path)
    if hit:
        return path[hit.end():]
    if path.startswith(root):
        return path[len(root):]
    for anchor in ("/results/", "/timings/", "/figures/", "/site-packages/"):
        if anchor in path:
            return anchor.strip("/") + "/" + path.split(anchor, 1)[1]
    if path.startswith(("/tmp/", "/var/", "/home/", "/root/", "/work/", "/usr/")):
        return path.rstrip("/").rsplit("/", 1)[-1] or "."
    return path


def _text_only(out) -> bool:
    """Whether an output shows only text (a stream, or a result without a rich representation)."""
    if out.get("output_type") == "stream":
        return True
    rich = set(out.get("data", {})) - {"text/plain"}
    return out.get("output_type") in ("execute_result", "display_data") and not rich


def _plain(out) -> str:
    text = out.get("text") if out.get("output_type") == "stream" else out.get("data", {}).get("text/plain", "")
    return text if isinstance(text, str) else "".join(text or "")


def _png_inches(b64) -> float | None:
    """Width in inches of a base64 PNG: pixel width (IHDR) over its resolution (pHYs, which
    matplotlib writes from the figure's dpi; the style's ``figure.dpi`` when absent), or None
    if it is not a PNG."""
    import base64

    text = b64 if isinstance(b64, str) else "".join(b64)
    try:
        head = base64.b64decode(text[:4096])
    except ValueError:
        return None
    if head[:8] != b"\x89PNG\r\n\x1a\n":
        return None
    width = int.from_bytes(head[16:20], "big")
    dpi, pos = _style_dpi(), 8
    while pos + 8 <= len(head):
        length, kind = int.from_bytes(head[pos:pos + 4], "big"), head[pos + 4:pos + 8]
        if kind == b"pHYs" and pos + 17 <= len(head) and head[pos + 16] == 1:  # unit: metre
            dpi = int.from_bytes(head[pos + 8:pos + 12], "big") * 0.0254
            break
        if kind == b"IDAT":
            break
        pos += 12 + length
    return width / dpi


def _style_dpi() -> float:
    """``figure.dpi`` of the report's style (:data:`MATPLOTLIBRC`)."""
    for line in MATPLOTLIBRC.read_text(encoding="utf-8").splitlines():
        if line.strip().startswith("figure.dpi"):
            return float(line.split(":", 1)[1].split("#")[0])
    return 100.0


def _attr(text: str) -> str:
    return text.replace("&", "&amp;").replace('"', "&quot;")


def _text(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
