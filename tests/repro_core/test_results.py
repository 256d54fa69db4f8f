"""Results JSON: deterministic, rounded, refuses NaN, never half-written."""

import json
from functools import partial

import numpy as np
import pytest

from repro_core import results as core_results
from repro_core.results import SchemaError, check_document, read_results, to_jsonable

write_results = partial(core_results.write_results, package="demo_pkg", version="9.9")


def test_roundtrip_and_determinism(tmp_path):
    payload = {"b": np.arange(3.0), "a": {"x": np.float64(1 / 3), "n": np.int64(4)}, "flag": np.bool_(True)}
    p1 = write_results("demo", payload, headline={"rho": 0.5}, directory=tmp_path / "one")
    p2 = write_results("demo", dict(reversed(list(payload.items()))), headline={"rho": 0.5}, directory=tmp_path / "two")
    assert p1.read_bytes() == p2.read_bytes()
    doc = read_results("demo", directory=tmp_path / "one")
    assert doc["a"]["x"] == pytest.approx(1 / 3, rel=1e-11) and doc["b"] == [0.0, 1.0, 2.0]
    assert doc["headline"] == {"rho": 0.5} and doc["flag"] is True


def test_rounding_hides_last_bit_noise():
    assert to_jsonable(0.1 + 0.2) == to_jsonable(0.3)


def test_refuses_nan_and_keeps_old_file(tmp_path):
    write_results("keep", {"x": 1.0}, directory=tmp_path)
    with pytest.raises(ValueError, match=r"payload.x"):
        write_results("keep", {"x": float("nan")}, directory=tmp_path)
    assert json.loads((tmp_path / "keep.json").read_text())["x"] == 1.0
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize("name", ["", "../evil", "a b"])
def test_bad_name(tmp_path, name):
    with pytest.raises(ValueError, match="name"):
        write_results(name, {}, directory=tmp_path)


def test_missing_file_message(tmp_path):
    with pytest.raises(FileNotFoundError, match="run the notebook"):
        read_results("nothing", directory=tmp_path)


def test_documents_say_which_package_wrote_them(tmp_path):
    doc = read_results(write_results("stamp", {"x": 1}, directory=tmp_path).stem, directory=tmp_path)
    assert (doc["package"], doc["package_version"], doc["name"]) == ("demo_pkg", "9.9", "stamp")


def test_paper_packages_stamp_their_own_name(tmp_path):
    from nlos_repro.results import write_results as hinf_write
    from teleop_sanfis.results import write_results as teleop_write

    assert read_results(hinf_write("a", {}, directory=tmp_path).stem, directory=tmp_path)["package"] == "nlos_repro"
    assert read_results(teleop_write("b", {}, directory=tmp_path).stem, directory=tmp_path)["package"] == "teleop_sanfis"


@pytest.mark.parametrize("key", ["name", "package", "headline"])
def test_reserved_keys_are_refused(tmp_path, key):
    with pytest.raises(ValueError, match=key):
        write_results("bad", {key: "x"}, directory=tmp_path)


def test_schema_names_the_bad_field(tmp_path):
    good = {"name": "n", "package": "p", "package_version": "1"}
    check_document(good)
    with pytest.raises(SchemaError, match="package_version"):
        check_document({"name": "n", "package": "p"})
    with pytest.raises(SchemaError, match=r"deviations\[0\]"):
        check_document({**good, "deviations": [{"field": "x"}]})
    with pytest.raises(SchemaError, match=r"claims\[0\].*verdict"):
        write_results("bad", {"claims": [_row(verdict="partly")]}, directory=tmp_path)
    assert not (tmp_path / "bad.json").exists()


def test_reading_a_tampered_file_fails_loudly(tmp_path):
    path = write_results("t", {"claims": [_row()]}, directory=tmp_path)
    doc = json.loads(path.read_text())
    doc["claims"][0]["verdict"] = "sort of"
    path.write_text(json.dumps(doc))
    with pytest.raises(SchemaError, match="t.json.*verdict"):
        read_results("t", directory=tmp_path)


def _row(**changes):
    row = {"target": "x:y", "claim": "c", "paper_value": "1", "quantity": "q", "ours": "2", "ci95": None,
           "verdict": "not reproduced", "reason": "r", "evidence": "", "readings": [],
           "closest": {"label": "a", "value": 2.0}, "page": "01_x", "cell_tag": None}
    return {**row, **changes}
