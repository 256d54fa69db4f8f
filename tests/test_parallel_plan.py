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


def test_the_notebooks_come_first_and_the_quick_report_after_them(request):
    items = request.session.items
    groups = plan._fixture_groups(items)
    order = plan._unit_order(items, groups)
    notebooks = sorted(order[groups.get(item.nodeid, item.nodeid)] for item in items if plan._is_notebook(item))
    report = {order[groups[item.nodeid]] for item in items if _uses(item, "quick_report", "report_under_test")}
    if not notebooks:
        pytest.skip("this session collected no notebook")
    assert notebooks == list(range(len(notebooks)))  # each its own unit, holding the first ranks
    seconds = plan.json.loads(plan._REFERENCE_TIMINGS.read_text(encoding="utf-8"))["quick"]
    by_rank = [item.path.name for item in sorted((i for i in items if plan._is_notebook(i)),
                                                 key=lambda i: order[i.nodeid])]
    assert [seconds.get(n, 60.0) for n in by_rank] == sorted((seconds.get(n, 60.0) for n in by_rank), reverse=True)
    if report:
        (rank,) = report                                 # one unit
        units = len(set(order.values()))
        assert rank == min(len(notebooks) + plan._UNITS_BEFORE_REPORT, units - 1)


def test_the_quick_report_waits_for_the_notebooks_of_a_parallel_session(tmp_path, monkeypatch):
    monkeypatch.setenv(plan._PLAN_ENV, str(tmp_path))
    marker = plan._notebook_marker("01_model.ipynb")
    marker.with_suffix(".running").touch()
    assert plan.wait_for_notebooks(["01_model.ipynb"], timeout=0.3, poll=0.05) == ["01_model.ipynb"]
    marker.with_suffix(".running").replace(marker.with_suffix(".done"))
    assert plan.wait_for_notebooks(["01_model.ipynb"], timeout=5.0, poll=0.05) == []
    monkeypatch.delenv(plan._PLAN_ENV)
    assert plan.wait_for_notebooks(["01_model.ipynb"], timeout=5.0) == []   # serial session: nothing to wait for


def test_a_missing_plan_fails_loudly(tmp_path, monkeypatch):
    monkeypatch.setenv(plan._PLAN_ENV, str(tmp_path))
    with pytest.raises(RuntimeError, match=plan._PLAN_ENV):
        plan._read_plan()
    (tmp_path / "units-gw0.json").write_text('{"a.py::t": "unit"}', encoding="utf-8")
    assert plan._read_plan() == {"a.py::t": "unit"}
