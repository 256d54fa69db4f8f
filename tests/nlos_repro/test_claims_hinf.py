"""Verdicts on the H-infinity paper's claims: known answers from synthetic measurements."""

import numpy as np

from nlos_repro import claims
from nlos_repro.paper import CLAIMS, CRITERIA


def test_every_claim_of_the_table_names_a_target_and_a_quantity():
    assert all(c.target.startswith("hinf:") and c.quantity for c in CLAIMS.values())
    assert all(len(v) == 2 and isinstance(v[1], str) for v in CRITERIA.values())


def test_the_smoothing_benefit_is_reproduced_when_the_filter_without_it_is_worse():
    rng = np.random.default_rng(0)
    base = rng.uniform(1.0, 2.0, size=30)
    better = {"H-inf smoothing (predicted)": base, "H-inf no_smoothing (predicted)": base + 0.2}
    worse = {"H-inf smoothing (predicted)": base + 0.1, "H-inf no_smoothing (predicted)": base}
    assert claims.smoothing_benefit_claim(better).verdict.category == "reproduced"
    v = claims.smoothing_benefit_claim(worse).verdict
    assert v.category == "not reproduced" and "contradicted" in v.reason


def test_bias_estimates_close_to_the_truth_are_reproduced_and_zero_estimates_are_not():
    rng = np.random.default_rng(1)
    s = np.zeros((4, 50, 3))
    s[:, 10:30] = rng.uniform(3.0, 6.0, size=3)
    nlos = np.abs(s[0]).sum(axis=1) > 0
    good = claims.bias_estimation_claim(s + rng.normal(0, 0.1, s.shape), s, nlos)
    none = claims.bias_estimation_claim(np.zeros_like(s), s, nlos)
    assert good.verdict.category == "reproduced"
    assert none.verdict.category == "not reproduced" and none.readings[0].value == 1.0
