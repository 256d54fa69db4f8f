"""The pieces of ``repro_core.cache`` that the report builder and the test session share."""

import json

import pytest

from repro_core.cache import BLAS_THREADS, MATPLOTLIBRC, NotebookCache, kernel_environment, notebook_key, plan_keys
from repro_core.paths import BUILD_ENV


def _notebook(path, source):
    cells = [{"cell_type": "code", "source": source, "metadata": {}, "outputs": [], "execution_count": None}]
    path.write_text(json.dumps({"cells": cells, "metadata": {}, "nbformat": 4, "nbformat_minor": 5}), encoding="utf-8")
    return path


def test_plan_keys_orders_readers_after_writers_and_chains_their_keys(tmp_path):
    writer = _notebook(tmp_path / "02_writer.ipynb", "write_results('x', {})")
    reader = _notebook(tmp_path / "01_reader.ipynb", "y = read_results('x')")
    plain = _notebook(tmp_path / "03_plain.ipynb", "z = 1")
    planned = plan_keys([reader, writer, plain], code="c", mode="quick")
    names = [p.name for p, _, _ in planned]
    assert names.index("02_writer.ipynb") < names.index("01_reader.ipynb")
    keys = {p.name: (key, needs) for p, key, needs in planned}
    assert keys["01_reader.ipynb"][1] == ("02_writer",)
    assert keys["01_reader.ipynb"][0] == notebook_key(reader, code="c", mode="quick", upstream=[keys["02_writer.ipynb"][0]])
    assert keys["03_plain.ipynb"] == (notebook_key(plain, code="c", mode="quick"), ())
    assert keys["03_plain.ipynb"][0] != plan_keys([plain], code="c", mode="full")[0][1]   # the mode enters the key


def test_plan_keys_refuses_a_cycle(tmp_path):
    a = _notebook(tmp_path / "01_a.ipynb", "write_results('a', {})\nread_results('b')")
    b = _notebook(tmp_path / "02_b.ipynb", "write_results('b', {})\nread_results('a')")
    with pytest.raises(ValueError, match="cycle"):
        plan_keys([a, b], code="c", mode="quick")


def test_kernel_environment_sets_the_build_directory_and_defaults_only_what_is_unset(tmp_path):
    env = kernel_environment(tmp_path, base={"OPENBLAS_NUM_THREADS": "4", "PATH": "/bin"})
    assert env[BUILD_ENV] == str(tmp_path) and env["PATH"] == "/bin"
    assert env["OPENBLAS_NUM_THREADS"] == "4"                         # the caller's choice is kept
    assert all(env[name] == "1" for name in BLAS_THREADS if name != "OPENBLAS_NUM_THREADS")
    assert env["MATPLOTLIBRC"] == str(MATPLOTLIBRC) and MATPLOTLIBRC.is_file()
    assert kernel_environment(tmp_path, base={BUILD_ENV: "/elsewhere"})[BUILD_ENV] == str(tmp_path)


def test_a_non_blocking_lock_yields_none_while_another_build_holds_the_cache(tmp_path):
    cache = NotebookCache(tmp_path / "cache")
    with cache.lock() as held:
        assert held is cache
        with NotebookCache(tmp_path / "cache").lock(blocking=False) as other:
            assert other is None
    with NotebookCache(tmp_path / "cache").lock(blocking=False) as free:
        assert free is not None
