"""The work units of a parallel test session (root ``conftest.py``), checked on this session's tests.

``make test`` distributes the tests over pytest-xdist workers in units that ``conftest.py`` plans
from the fixtures: a shared fixture (scope module or wider) must be built in one worker only, and
the long items must come first. These tests take the items this session collected (so in
``make test``: every test and notebook) and check the plan on them.
"""

import importlib.util
from collections import defaultdict

import pytest

from repro_core.paths import ROOT


def _root_conftest():
    spec = importlib.util.spec_from_file_location("_root_conftest_under_test", ROOT / "conftest.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


plan = _root_conftest()


def _uses(item, *names):
    return bool(set(names) & set(getattr(item, "fixturenames", ())))


def _items_using(request, *names):
    found = [item for item in request.session.items if _uses(item, *names)]
    if not found:
        pytest.skip(f"this session collected no test using {' or '.join(names)}")
    return found


def test_every_test_of_the_session_quick_report_runs_in_one_unit(request):
    items = _items_using(request, "quick_report", "report_under_test")
    groups = plan._fixture_groups(request.session.items)
    assert {groups.get(item.nodeid) for item in items} == {"session(tests/report)"}
    assert len({item.path.name for item in items}) >= 2  # pages, browser, warm rebuild: several files


def test_tests_sharing_a_module_fixture_run_in_one_unit(request):
    groups = plan._fixture_groups(request.session.items)
    by_fixture = defaultdict(set)
    for item in request.session.items:
        for key in plan._shared_fixture_keys(item):
            by_fixture[key].add(groups[item.nodeid])
    if not by_fixture:
        pytest.skip("this session collected no test with a shared fixture")
    split = {key: units for key, units in by_fixture.items() if len(units) != 1}
    assert not split, f"fixtures whose tests fall into several work units: {split}"
    modules = [key for key in by_fixture if key.startswith("module|")]
    assert modules  # the LMI designs of the test modules are module-scoped fixtures


def test_stateless_fixtures_link_nothing(request):
    items = _items_using(request, "run_builder")
    keys = {key for item in items for key in plan._shared_fixture_keys(item)}
    assert not any(key.endswith("|run_builder") for key in keys)
    groups = plan._fixture_groups(request.session.items)
    assert any(item.nodeid not in groups for item in items)  # builder tests without other sharing stay single


def test_the_long_units_come_first(request):
    items = request.session.items
    groups = plan._fixture_groups(items)
    order = plan._unit_order(items, groups)
    notebooks = [order[groups.get(item.nodeid, item.nodeid)] for item in items if item.path.suffix == ".ipynb"]
    report = [order[groups[item.nodeid]] for item in items
              if _uses(item, "quick_report", "report_under_test")]
    if not notebooks and not report:
        pytest.skip("this session collected neither the notebooks nor the quick report tests")
    known = sorted(set(notebooks + report))
    assert known == list(range(len(known)))  # they hold the first ranks
    if report and notebooks:
        assert set(notebooks) == set(report) == {0}  # one unit, the longest: the notebooks, then the build


def test_the_notebooks_run_first_in_the_quick_report_unit(request):
    items = request.session.items
    report = _items_using(request, "quick_report", "report_under_test")
    notebooks = [item for item in items if item.path.suffix == ".ipynb"]
    if not notebooks:
        pytest.skip("this session collected no notebook")
    groups = plan._fixture_groups(items)
    unit = groups[report[0].nodeid]
    assert {groups.get(item.nodeid) for item in notebooks} == {unit}
    order = plan._unit_order(items, groups)
    ranked = sorted(items, key=lambda item: (order[groups.get(item.nodeid, item.nodeid)], not plan._is_notebook(item)))
    members = [item for item in ranked if groups.get(item.nodeid) == unit]
    first = members[:len(notebooks)]
    assert all(plan._is_notebook(item) for item in first)  # the build then finds every notebook cached


def test_a_missing_plan_fails_loudly(tmp_path, monkeypatch):
    monkeypatch.setenv(plan._PLAN_ENV, str(tmp_path))
    with pytest.raises(RuntimeError, match=plan._PLAN_ENV):
        plan._read_plan()
    (tmp_path / "units-gw0.json").write_text('{"a.py::t": "unit"}', encoding="utf-8")
    assert plan._read_plan() == {"a.py::t": "unit"}
