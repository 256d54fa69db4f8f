"""Verdict rules: a known answer for every category, and rows that follow the schema."""

import numpy as np
import pytest

from repro_core import claims as C
from repro_core.stats import t_interval

NUMBER = C.PaperClaim("x", "p:x", "the error is 0.3 m", "0.3", 0.3, "mean error, m")
EFFECT = C.PaperClaim("e", "p:e", "A is better than B", "qualitative")


def test_headline_reading_inside_the_interval_is_reproduced():
    v = C.judge_value(NUMBER, [C.Reading("ours", 0.31, (0.28, 0.34)), C.Reading("other", 2.0)])
    assert v.category == "reproduced" and v.closest.label == "ours"


def test_only_another_reading_reaching_the_value_is_partly_reproduced():
    v = C.judge_value(NUMBER, [C.Reading("ours", 1.2, (1.1, 1.3)), C.Reading("sigma read as 0.1", 0.29)])
    assert v.category == "partly reproduced" and v.closest.label == "sigma read as 0.1"


def test_missed_everywhere_is_not_reproduced_and_names_the_closest_reading():
    v = C.judge_value(NUMBER, [C.Reading("a", 1.2, (1.1, 1.3)), C.Reading("b", 0.9), C.Reading("c", 2.0)])
    assert v.category == "not reproduced" and v.closest.label == "b" and "b" in v.reason


def test_a_bound_that_excludes_the_value_refutes_it_and_is_cited():
    bound = C.Bound(1.0, "lower", "information bound on the mean error of any predictor")
    v = C.judge_value(NUMBER, [C.Reading("a", 1.2, (1.1, 1.3))], bound=bound)
    assert v.category == "refuted" and v.evidence == bound.source
    # a bound on the other side of the value does not refute it
    assert C.judge_value(NUMBER, [C.Reading("a", 1.2)], bound=C.Bound(0.1, "lower", "weak")).category == "not reproduced"


def test_a_quantity_that_cannot_respond_is_untestable_as_printed():
    v = C.untestable("theta is the cumulative slip angle; compensation cannot change it")
    assert v.category == "untestable as printed"
    with pytest.raises(ValueError, match="reason"):
        C.untestable("")


def test_an_infeasible_design_is_not_reproducible_as_stated():
    v = C.not_reproducible_as_stated("uncontrollable modes", variant=C.Reading("variant", 249.0))
    assert v.category == "not reproducible as stated" and v.closest.value == 249.0


def test_effects_resolved_contradicted_or_unresolved():
    resolved = C.judge_effect(EFFECT, [C.Reading("paired", 0.2, (0.1, 0.3))])
    against = C.judge_effect(EFFECT, [C.Reading("paired", -0.2, (-0.3, -0.1))])
    unresolved = C.judge_effect(EFFECT, [C.Reading("paired", 0.01, (-0.1, 0.12))])
    other = C.judge_effect(EFFECT, [C.Reading("paired", -0.2, (-0.3, -0.1)), C.Reading("alt", 0.2, (0.1, 0.3))])
    assert resolved.category == "reproduced"
    assert against.category == "not reproduced" and "contradicted" in against.reason
    assert unresolved.category == "not reproduced" and "no difference" in unresolved.reason
    assert other.category == "partly reproduced" and other.closest.label == "alt"
    assert C.judge_effect(EFFECT, [C.Reading("paired", -0.2, (-0.3, -0.1))], direction=-1).category == "reproduced"


def test_threshold_criterion():
    below = C.judge_threshold(EFFECT, [C.Reading("worst", 0.3)], 0.5)
    assert below.category == "reproduced"
    assert C.judge_threshold(EFFECT, [C.Reading("worst", 0.9), C.Reading("f", 0.4)], 0.5).category == "partly reproduced"
    miss = C.judge_threshold(EFFECT, [C.Reading("worst", 1.0), C.Reading("f", 0.9)], 0.5)
    assert miss.category == "not reproduced" and miss.closest.label == "f"
    assert C.judge_threshold(EFFECT, [C.Reading("t", 14.0, (13.0, 16.0))], 15.0).category == "not reproduced"


def test_the_90_percent_claim_comes_out_reproduced_when_the_numbers_say_so():
    from nlos_repro.claims import average_error_claims

    rng = np.random.default_rng(0)
    pf = rng.uniform(2.9, 3.1, size=40)
    per_run = {"H-inf smoothing (predicted)": 0.1 * pf + rng.normal(0, 0.01, 40), "PF pose (predicted)": pf,
               "PF pose (filtered)": pf + 0.01}
    summaries = {k: t_interval(v) for k, v in per_run.items()}
    proposed, pf_claim, reduction = average_error_claims(summaries, per_run, np.random.default_rng(1))
    assert reduction.verdict.category == "reproduced" and reduction.readings[0].ci[0] < 0.9 < reduction.readings[0].ci[1]
    assert pf_claim.verdict.category == "reproduced"  # 3.0 against the printed 3.0207
    assert proposed.verdict.category == "reproduced"  # about 0.30, within 10 % of the printed 0.2874
    row = reduction.to_row()
    assert row["verdict"] == "reproduced" and row["readings"][0]["label"].startswith("H-inf")


def test_verdicts_refuse_incomplete_evidence():
    with pytest.raises(ValueError, match="evidence"):
        C.Verdict("refuted", "no reason cited")
    with pytest.raises(ValueError, match="closest"):
        C.Verdict("not reproduced", "no reading named")
    with pytest.raises(ValueError, match="category"):
        C.Verdict("partly", "old word")


def test_rows_follow_the_schema():
    row = C.Claim(NUMBER, C.judge_value(NUMBER, [C.Reading("a", 1.0, (0.9, 1.1))]), (C.Reading("a", 1.0, (0.9, 1.1)),),
                  "1.0", "01_x", "claims").to_row()
    C.check_row(row)
    assert row["ci95"] == [0.9, 1.1] and row["closest"] == {"label": "a", "value": 1.0}
    with pytest.raises(ValueError, match="unknown keys"):
        C.check_row({**row, "extra": 1})


def test_overall_verdict_per_paper():
    rows = [{"verdict": "reproduced"}, {"verdict": "refuted"}]
    assert C.overall_verdict(rows)["label"] == "[~Re] partial"
    assert C.overall_verdict(rows[:1])["label"] == "[Re]"
    assert C.overall_verdict(rows[1:]) == {"label": "[¬Re]", "n": 1, "counts": {"refuted": 1}}
