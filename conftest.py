"""Test-session set-up shared by the unit tests and the notebooks run through nbmake.

Notebooks executed by the tests must not overwrite the real report: their results go to a
temporary build directory, and they run in quick mode (small Monte Carlo counts), which
each notebook reports in its parameters cell.

Parallel sessions (``make test`` runs ``pytest -n 2 --dist loadgroup``, pytest-xdist): every
worker is a separate process with its own session- and module-scoped fixtures. So that nothing
is computed twice or by two processes at once:

- each worker writes into a build directory of its own;
- tests linked through a shared fixture of scope module, class, package or session that is
  defined in this project (``quick_report``, the LMI designs of a test module, the teleoperation
  ``study``, ...) form one work unit and run in one worker, one after another, with the fixture
  built once (the connected components of the tests and those fixtures; the session fixtures of
  one conftest count as one, since they may call each other through ``request.getfixturevalue``;
  stateless fixtures, :data:`STATELESS_FIXTURES`, link nothing);
- the units are ordered longest first (the quick report build and the notebooks by the reference
  timings of ``report/timings-reference.json``, then the larger groups, then the single tests),
  so that the long items start at once on both workers and the short tests fill in at the end.

The workers compute this plan from their collection (they have the fixtures; the controller
sees only test ids) and write it to a directory the controller created; the controller's
scheduler (:func:`pytest_xdist_make_scheduler`, replacing xdist's ``loadgroup`` scheduler, whose
``xdist_group`` marks no longer reach the controller under pytest 9.2) reads it and hands out whole
units. A serial session (no ``-n``) keeps the collection order, except that the notebooks run first.

A notebook that nbmake executed successfully also becomes the report cache's entry for it
(:func:`pytest_runtest_call`): the kernel gets the environment a report build gives it (its own
build directory, the report's matplotlib style, no ``MPLBACKEND``, so figures are drawn inline),
and the executed notebook and the files it wrote are stored under the key the builder computes
(:func:`repro_core.cache.plan_keys`; stored only if neither the package code nor the notebook
changed while it ran, and only if no build holds the cache). The session's quick report
(``tests/report/conftest.py``) then executes nothing that nbmake ran: the notebooks are the first
work units (longest first, on both workers), the quick report's unit comes after them and a few
more large units, and its build first waits for the notebooks this session still runs
(:func:`wait_for_notebooks`: each nbmake run leaves a marker in the plan directory).
"""

import json
import os
import shutil
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import pytest

from repro_core.paths import BUILD_ENV, QUICK_ENV, ROOT

#: Fixtures of wider than function scope that hold no computed state: sharing them is no reason
#: to run two tests in the same worker.
STATELESS_FIXTURES = frozenset({"run_builder", "notebooks_done"})

_OWN_BUILD = "NLOS_REPRO_TEST_SESSION_BUILD_DIR"  # the build directory this conftest made (not the user's)
_PLAN_ENV = "NLOS_REPRO_TEST_PLAN_DIR"  # where the xdist workers write the work units for the controller
_SHARED_SCOPES = ("session", "package", "module", "class")
_REFERENCE_TIMINGS = ROOT / "report" / "timings-reference.json"
#: Work units (the largest groups) handed out between the last notebook and the quick report's unit,
#: so that the notebooks are done when its build starts.
_UNITS_BEFORE_REPORT = 4


def pytest_configure(config):
    os.environ.setdefault(QUICK_ENV, "1")
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    made_here = os.environ.get(_OWN_BUILD)
    if BUILD_ENV not in os.environ or (worker and made_here == os.environ[BUILD_ENV]):
        # a fresh directory per process: an xdist worker does not share the controller's
        made_here = tempfile.mkdtemp(prefix=f"nlos-repro-test-build-{worker or 'main'}-")
        os.environ[BUILD_ENV] = os.environ[_OWN_BUILD] = made_here
        config.add_cleanup(lambda: shutil.rmtree(made_here, ignore_errors=True))
    os.environ.setdefault("MPLBACKEND", "Agg")
    os.environ.setdefault("MATPLOTLIBRC", str(ROOT / "repro_core" / "matplotlibrc"))  # the report's one style
    if not worker and config.pluginmanager.hasplugin("xdist") and config.getvalue("dist") == "loadgroup" \
            and config.getvalue("numprocesses"):
        # the controller, before it starts the workers (they inherit the environment)
        os.environ[_PLAN_ENV] = tempfile.mkdtemp(prefix="nlos-repro-test-plan-")
        config.add_cleanup(lambda: shutil.rmtree(os.environ.pop(_PLAN_ENV), ignore_errors=True))


@pytest.hookimpl(optionalhook=True)  # a hook of pytest-xdist: only called when it distributes the tests
def pytest_xdist_make_scheduler(config, log):
    if config.getvalue("dist") != "loadgroup":
        return None
    from xdist.scheduler import LoadScopeScheduling

    class FixtureGroupScheduling(LoadScopeScheduling):
        """xdist's scope scheduling with the work units the workers planned (module docstring)."""

        def __init__(self, config, log=None):
            super().__init__(config, log)
            config.option.loadscopereorder = False  # keep the plan's order (longest first), not by size
            self._units = None

        def _split_scope(self, nodeid):
            if self._units is None:  # first called once every worker has collected: the plan is there
                self._units = _read_plan()
            return self._units.get(nodeid, nodeid)

    return FixtureGroupScheduling(config, log)


def pytest_collection_modifyitems(config, items):
    plan_dir = os.environ.get(_PLAN_ENV)
    if not (hasattr(config, "workerinput") and plan_dir):
        if not hasattr(config, "workerinput"):  # serial session: the notebooks first (module docstring)
            items.sort(key=lambda item: not _is_notebook(item))
        return  # another xdist mode: the collection order stays as it is
    groups = _fixture_groups(items)
    order = _unit_order(items, groups)
    items.sort(key=lambda item: order[groups.get(item.nodeid, item.nodeid)])  # stable: a unit keeps its order
    # every worker collects the same tests and so writes the same plan; the controller reads one
    target = Path(plan_dir) / f"units-{config.workerinput['workerid']}.json"
    partial = target.with_suffix(".part")
    partial.write_text(json.dumps(groups, sort_keys=True), encoding="utf-8")
    partial.replace(target)  # atomic: the controller never reads half a plan


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    """Run an nbmake notebook as a report build would, and cache the execution (module docstring)."""
    if not _is_notebook(item):
        return (yield)
    from nbmake.nb_run import NotebookRun

    from repro_core.cache import code_digest, kernel_environment

    path = Path(item.path)
    before = (code_digest(), path.read_bytes())
    work = Path(tempfile.mkdtemp(prefix=f"nbmake-{path.stem}-"))
    (work / "files").mkdir()
    captured, real_execute = {}, NotebookRun.execute

    def execute(run):
        captured["started"], clock = datetime.now(UTC), time.perf_counter()
        captured["result"] = real_execute(run)
        captured["seconds"] = time.perf_counter() - clock
        return captured["result"]

    marker = _notebook_marker(path.name)
    if marker is not None:
        marker.with_suffix(".running").touch()
    saved = dict(os.environ)
    os.environ.update(kernel_environment(work / "files"))
    os.environ.pop("MPLBACKEND", None)
    NotebookRun.execute = execute
    try:
        outcome = yield
        result = captured.get("result")
        if result is not None and result.error is None and (code_digest(), path.read_bytes()) == before:
            _store_execution(path, result.nb, work, before[0], captured)
        return outcome
    finally:
        NotebookRun.execute = real_execute
        os.environ.clear()
        os.environ.update(saved)
        shutil.rmtree(work, ignore_errors=True)
        if marker is not None:
            marker.with_suffix(".running").replace(marker.with_suffix(".done"))


def wait_for_notebooks(names, *, timeout=1800.0, poll=1.0):
    """Wait until nbmake finished the notebooks ``names`` in this parallel session (cached or failed).

    Used by the quick report's build, so that it finds in the cache what nbmake executes in the
    other worker instead of executing it a second time. Returns at once in a serial session (the
    notebooks ran first) and after ``timeout`` seconds at the latest (the build then executes what
    is missing). Returns the names still not finished.
    """
    pending = {name for name in names if _notebook_marker(name) is not None}
    deadline = time.monotonic() + timeout
    while pending and time.monotonic() < deadline:
        pending = {name for name in pending if not _notebook_marker(name).with_suffix(".done").exists()}
        if pending:
            time.sleep(poll)
    return sorted(pending)


def _notebook_marker(name):
    """Stem of the plan-directory markers of notebook ``name`` (None outside a parallel session)."""
    plan_dir = os.environ.get(_PLAN_ENV)
    return Path(plan_dir) / f"notebook-{name}.marker" if plan_dir else None


def _store_execution(path, nb, work, code, captured):
    """Store an nbmake execution of ``path`` in the report cache, as the builder would (not if a build holds it)."""
    import nbformat

    from repro_core.cache import CACHE_DIR, Entry, NotebookCache, plan_keys
    from repro_core.paths import NOTEBOOKS, quick_mode

    if path.resolve().parent != NOTEBOOKS.resolve():
        return  # not one of the report's notebooks
    mode = "quick" if quick_mode() else "full"
    planned = {p.name: (key, needs) for p, key, needs in plan_keys(sorted(NOTEBOOKS.glob("[0-9]*.ipynb")),
                                                                   code=code, mode=mode)}
    key, needs = planned.get(path.name, (None, ()))
    if key is None or needs:
        return  # a notebook reading another's results runs in the builder, with those results copied in
    nbformat.write(nb, work / "notebook.ipynb")
    meta = {"notebook": path.name, "mode": mode, "seconds": round(captured["seconds"], 1),
            "executed_at": captured["started"].strftime("%Y-%m-%d %H:%M:%S UTC")}
    (work / "meta.json").write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
    with NotebookCache(CACHE_DIR).lock(blocking=False) as cache:
        if cache is not None:
            cache.store(key, Entry(work))


def _is_notebook(item):
    return bool(getattr(item, "nbmake", False))


def _read_plan():
    """The workers' ``{test id: work unit}`` (tests not in it are units of their own)."""
    plans = sorted(Path(os.environ[_PLAN_ENV]).glob("units-*.json"))
    if not plans:
        raise RuntimeError(f"no work-unit plan from the xdist workers in ${_PLAN_ENV}: "
                           "conftest.py's pytest_collection_modifyitems did not run in a worker")
    return json.loads(plans[0].read_text(encoding="utf-8"))


def _shared_fixture_keys(item):
    """Keys of the project's wider-scoped fixtures that ``item`` uses (its whole closure)."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:  # an nbmake notebook: no fixtures
        return []
    keys = []
    for name in info.names_closure:
        defs = info.name2fixturedefs.get(name)
        if not defs or name in STATELESS_FIXTURES:
            continue
        fixturedef = defs[-1]
        if fixturedef.scope not in _SHARED_SCOPES or not fixturedef.baseid:
            continue  # function scope, or a plugin's fixture (tmp_path_factory, ...)
        if fixturedef.scope == "module":
            where = item.nodeid.split("::")[0]  # the test file
        elif fixturedef.scope == "class":
            cls = getattr(item, "cls", None)
            where = f"{item.nodeid.split('::')[0]}::{cls.__qualname__}" if cls else fixturedef.baseid
        else:  # session fixtures of one conftest may call each other through request.getfixturevalue
            where, name = fixturedef.baseid, "*"  # (report_under_test -> quick_report): one key for all
        keys.append(f"{fixturedef.scope}|{where}|{name}")
    return keys


def _fixture_groups(items):
    """``{nodeid: group}`` for the tests linked through shared fixtures (connected components)."""
    parent = {}

    def find(key):
        while parent.setdefault(key, key) != key:
            parent[key] = parent[parent[key]]
            key = parent[key]
        return key

    keys_of = {}
    for item in items:
        keys = _shared_fixture_keys(item)
        if keys:
            keys_of[item.nodeid] = keys
            for key in keys[1:]:
                parent[find(key)] = find(keys[0])
    members = {}
    for keys in keys_of.values():
        members.setdefault(find(keys[0]), set()).update(keys)
    # name each component by its widest-scoped fixture key (then alphabetically): the same in every worker
    names = {root: _group_name(min(keys, key=lambda k: (_SHARED_SCOPES.index(k.split("|")[0]), k)))
             for root, keys in members.items()}
    return {nodeid: names[find(keys[0])] for nodeid, keys in keys_of.items()}


def _group_name(key):
    scope, where, name = key.split("|")
    label = f"{name}({where})" if name != "*" else f"{scope}({where})"
    return label.replace("@", "_").replace("[", "(").replace("]", ")")  # xdist splits unit names at "@"


def _unit_order(items, groups):
    """Rank of every work unit: the notebooks (longest first), then the largest groups, the quick
    report's unit (after the notebooks, which it takes from the cache: module docstring), the rest."""
    try:
        notebook_seconds = json.loads(_REFERENCE_TIMINGS.read_text(encoding="utf-8"))["quick"]
    except (OSError, ValueError, KeyError):
        notebook_seconds = {}
    size, first_seen, seconds, report = {}, {}, {}, set()
    for position, item in enumerate(items):
        unit = groups.get(item.nodeid, item.nodeid)
        size[unit] = size.get(unit, 0) + 1
        first_seen.setdefault(unit, position)
        if {"quick_report", "report_under_test"} & set(getattr(item, "fixturenames", ())):
            report.add(unit)
        elif _is_notebook(item):
            seconds[unit] = notebook_seconds.get(item.path.name, 60.0)
    ranked = sorted(size, key=lambda unit: (unit not in seconds, -seconds.get(unit, 0.0), -size[unit],
                                            first_seen[unit]))
    later = [unit for unit in ranked if unit not in report]
    at = min(len(seconds) + _UNITS_BEFORE_REPORT, len(later))
    ranked = later[:at] + sorted(report, key=first_seen.get) + later[at:]
    return {unit: rank for rank, unit in enumerate(ranked)}
