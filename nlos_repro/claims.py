"""Verdicts on the H-infinity paper's claims, assembled from what the notebooks measured.

Each function takes the measured quantities of one notebook step, builds the readings tried
(:class:`repro_core.claims.Reading`, headline reading first), applies a verdict rule of
:mod:`repro_core.claims` to the paper's claim from :mod:`nlos_repro.paper`, and returns
:class:`repro_core.claims.Claim` records; ``claim.to_row()`` is the row of the report's claims
table. Criteria for qualitative claims come from :data:`nlos_repro.paper.CRITERIA`.
"""

from __future__ import annotations

import numpy as np

from repro_core.claims import (
    Claim,
    Reading,
    claims_frame,
    judge_effect,
    judge_threshold,
    judge_value,
    not_reproducible_as_stated,
    untestable,
)
from repro_core.stats import bootstrap_interval, paired_difference

from .paper import CRITERIA, claim

__all__ = [
    "claims_frame",
    "average_error_claims",
    "crossing_claim",
    "smoothing_benefit_claim",
    "bias_estimation_claim",
    "theorem1_claim",
    "theorem2_claim",
    "eq61_claim",
    "bias_transient_claim",
    "fig7_claim",
    "remark1_claim",
    "best_shot_claim",
    "controller_fuzzy_claim",
]

_PROPOSED = "H-inf smoothing (predicted)"


def average_error_claims(summaries, per_run, rng, *, alternatives=None, pf_sweep=(), pcrlb=None, bounds=None,
                         page="02_localization_filter", cell_tag="claims"):
    """The three claims about (62): 0.2874 for filter (15), 3.0207 for the PF, "about 90 % lower".

    Parameters
    ----------
    summaries : dict
        ``{filter label: MeanInterval}`` of the per-run average error (62) (labels as in
        :func:`nlos_repro.localization.pose_errors`, e.g. ``"PF pose (predicted)"``).
    per_run : dict
        ``{filter label: (R,) array}`` of the same per-run values (paired across filters).
    rng : numpy.random.Generator
        For the bootstrap interval of the reduction 1 - (62)_proposed / (62)_PF.
    alternatives : dict, optional
        ``{reading label: {filter label: value or MeanInterval}}`` from other readings of the
        set-up (the reading space of :mod:`nlos_repro.readings`, the heading noise read as 1 rad).
    pf_sweep : sequence of dict
        Tidy rows of :func:`nlos_repro.sweeps.pf_sweep` (reading, model, filter, particles,
        roughening, bandwidth, estimate, mean error with its interval): one reading each.
    pcrlb : dict, optional
        Time-averaged PCRLB rows (position RMSE), quoted as context in the reasons.
    bounds : dict, optional
        ``{reading label: bound row}`` of :func:`nlos_repro.readings.reading_space`: says under
        how many readings the predicted bound (mean-error form) lies below the printed value,
        i.e. where a miss is the filter's and not the information's.

    Returns
    -------
    list of Claim
    """
    alternatives = alternatives or {}
    rel = CRITERIA["avgerr_rel_tol"][0]
    hinf = [k for k in summaries if k.startswith("H-inf")]
    readings = [_reading(_PROPOSED, summaries[_PROPOSED], "filter (15) with the smoothing model: a one-step predictor")]
    readings += [_reading(k, summaries[k]) for k in hinf if k != _PROPOSED]
    readings += [_alternative(k, alt, v) for alt, vals in alternatives.items() for k, v in vals.items() if k.startswith("H-inf")]
    context = "" if pcrlb is None else (f"context: the predicted PCRLB on the position RMSE is "
                                         f"{pcrlb['PCRLB pose model, predicted']:.3f} m (an RMSE, not a mean error)")
    if bounds:
        key = "PCRLB predicted, mean-error form"
        value = claim("avgerr_proposed").value
        below = [r for r, b in bounds.items() if b[key] < value]
        lowest = min(bounds, key=lambda r: bounds[r][key])
        context += (f"; the one-step predicted PCRLB in mean-error form lies below {value:g} m under {len(below)} of "
                    f"{len(bounds)} noise readings (lowest {bounds[lowest][key]:.3f} m, {lowest}): there the miss is "
                    "filter (15)'s, not the information's")
    proposed = _claim("avgerr_proposed", readings, judge_value(claim("avgerr_proposed"), readings, rel_tol=rel),
                      page, cell_tag, context.lstrip("; "))

    pf_labels = [k for k in summaries if k.startswith(("PF ", "PF/FIR "))]
    head = "PF pose (filtered)"
    pf_read = [_reading(head, summaries[head], "regularized PF, pose model, filtered estimate")]
    pf_read += [_reading(k, summaries[k]) for k in pf_labels if k != head]
    tracking, lost = _split_by_tracking(pf_sweep)
    pf_read += [_sweep_reading(r) for r in tracking]
    pf_read += [_alternative(k, alt, v) for alt, vals in alternatives.items() for k, v in vals.items() if k.startswith("PF")]
    pf_context = ""
    if pf_sweep:
        target = claim("avgerr_pf")
        lost_hits = [r for r in lost if _sweep_reading(r).reaches(target.value, rel_tol=rel)]
        pf_context = (f"a search over {len(pf_sweep)} sweep settings; {len(lost)} of them lose track (RMSE above "
                      f"{CRITERIA['pf_track_rmse_ratio'][0]:g} x the best of their reading) and are not readings of "
                      f"the paper's comparison: {len(lost_hits)} of those reach {target.printed}; the sweep readings "
                      "judged are the ones that keep track (a few runs per setting, wide intervals)")
    pf = _claim("avgerr_pf", pf_read, judge_value(claim("avgerr_pf"), pf_read, rel_tol=rel), page, cell_tag, pf_context)

    def reduction(a, b, axis=-1):
        return 1.0 - np.mean(a, axis=axis) / np.mean(b, axis=axis)

    pairs = [(_PROPOSED, "PF pose (predicted)", "predictor against predictor (like with like)")]
    pairs += [(_PROPOSED, "PF pose (filtered)", "the predictor (15) against the PF's filtered estimate")]
    pairs += [(k, "PF pose (predicted)", "predictor against predictor") for k in hinf if k != _PROPOSED]
    red = []
    for a, b, note in pairs:
        iv = bootstrap_interval((per_run[a], per_run[b]), rng, statistic=reduction, paired=True)
        red.append(Reading(f"{a} vs {b}", iv.mean, iv.ci, f"{note}; paired BCa bootstrap over runs"))
    for alt, vals in alternatives.items():
        for a, b in ((_PROPOSED, "PF pose (predicted)"), (_PROPOSED, "PF pose (filtered)")):
            if a in vals and b in vals:
                red.append(Reading(f"{a} vs {b}, {alt}", 1.0 - _value(vals[a]) / _value(vals[b]), None,
                                   "ratio of the Monte Carlo means"))
    verdict = judge_value(claim("avgerr_reduction"), red, abs_tol=CRITERIA["reduction_abs_tol"][0])
    reduction_claim = Claim(claim("avgerr_reduction"), verdict, tuple(red), f"{100 * red[0].value:.0f}%", page, cell_tag)
    return [proposed, pf, reduction_claim]


def crossing_claim(errors, states, *, page="02_localization_filter", cell_tag="quadrants"):
    """Fig. 9: the proposed filter is better than the PF when the robot crosses quadrants.

    ``errors`` is ``{filter label: (R, T+1) position errors}``; the effect of a reading is the
    per-run mean error of the PF minus that of filter (15) within the crossing window
    (positive: the proposed filter is better), with a paired t-interval over runs.
    """
    from .metrics import crossing_mask, masked_run_means

    mask = crossing_mask(states, CRITERIA["crossing_window_steps"][0])
    near = {k: masked_run_means(v, mask) for k, v in errors.items()}
    pooled = {k: float(np.asarray(v)[mask].mean()) for k, v in errors.items()}
    readings = []
    for other, note in (("PF pose (predicted)", "predictor against predictor (like with like: the headline)"),
                        ("PF pose (filtered)", "the predictor (15) against the PF's filtered estimate")):
        d = paired_difference(near[other], near[_PROPOSED], missing="drop")
        readings.append(Reading(f"{other} minus {_PROPOSED}", d.mean, d.ci, note))
    ours = (f"near crossings: proposed {pooled[_PROPOSED]:.3f} m, PF predicted {pooled['PF pose (predicted)']:.3f} m, "
            f"PF filtered {pooled['PF pose (filtered)']:.3f} m")
    return Claim(claim("quadrant_crossing"), judge_effect(claim("quadrant_crossing"), readings), tuple(readings),
                 ours, page, cell_tag)


def smoothing_benefit_claim(per_run, *, alternatives=None, page="02_localization_filter", cell_tag="claims"):
    """The smoothing model makes filter (15) NLOS-tolerant: (62) without minus with it, paired over runs.

    ``per_run`` is ``{filter label: (R,) per-run (62)}`` with the two H-infinity filters;
    ``alternatives`` is ``{reading label: {filter label: MeanInterval}}`` (other readings,
    compared through their Monte Carlo means).
    """
    without = "H-inf no_smoothing (predicted)"
    d = paired_difference(per_run[without], per_run[_PROPOSED])
    readings = [Reading("main Monte Carlo, paired over runs", d.mean, d.ci, "positive: the smoothing model helps")]
    for label, vals in (alternatives or {}).items():
        if without in vals and _PROPOSED in vals:
            readings.append(Reading(label, _value(vals[without]) - _value(vals[_PROPOSED]), None))
    verdict = judge_effect(claim("smoothing_benefit"), readings)
    return Claim(claim("smoothing_benefit"), verdict, tuple(readings),
                 f"(62) without - with: {d.mean:.3g} m", page, cell_tag)


def bias_estimation_claim(estimated, true, nlos_steps, *, page="02_localization_filter", cell_tag="claims"):
    """Filter (15) estimates the NLOS biases s(t): RMS error of s_hat against the RMS of s on NLOS steps.

    Parameters
    ----------
    estimated, true : array_like, shape (R, T+1, 3)
        s_hat(t) of the filter and the scenario's s(t).
    nlos_steps : array_like of bool, shape (T+1,)
        Steps where some receiver is in NLOS.
    """
    threshold, words = CRITERIA["bias_estimation"]
    e = np.asarray(estimated, dtype=float)[:, nlos_steps]
    s = np.asarray(true, dtype=float)[:, nlos_steps]
    per_channel = np.sqrt(np.mean((e - s) ** 2, axis=(0, 1))) / np.sqrt(np.mean(s**2, axis=(0, 1)))
    overall = float(np.sqrt(np.mean((e - s) ** 2)) / np.sqrt(np.mean(s**2)))
    readings = [Reading("all three TDOA biases", overall, None, words)]
    readings += [Reading(f"s_{k + 1} alone", float(v)) for k, v in enumerate(per_channel)]
    verdict = judge_threshold(claim("bias_estimation"), readings, threshold, criterion=words)
    return Claim(claim("bias_estimation"), verdict, tuple(readings),
                 f"RMS error / RMS bias on NLOS steps: {overall:.2f}", page, cell_tag)


def theorem1_claim(as_stated, rho, *, blocking_mode="", variant_label="coefficients x 0.95, Q = diag(0.01 I, I)",
                   page="02_localization_filter", cell_tag="claims"):
    """Theorem 1 for the Section V example: infeasible as stated (an unobservable mode on the unit circle)."""
    variant = Reading(variant_label, rho, None, "verified on all 729 pairs")
    if not as_stated.startswith("infeasible"):
        raise ValueError(f"as_stated: expected the as-stated design to be infeasible, got {as_stated!r}; "
                         "re-derive this verdict")
    verdict = not_reproducible_as_stated(
        "sum a_i = 1 leaves an unobservable eigenvalue 1 weighted by Q, so LMI (22) has no solution",
        evidence=blocking_mode or "PBH test of (A_bar, C_bar_j) at z = 1 (notebook 2)", variant=variant)
    return Claim(claim("theorem1"), verdict, (Reading("as printed (sum a_i = 1)", None, None, as_stated), variant),
                 f"as stated: infeasible; scaled 0.95: rho* = {rho:.4g}", page, cell_tag)


def theorem2_claim(rho, *, as_stated_note, range_check=None, sector=None, running=None, robust=None, bound=None,
                   page="03_tracking_control", cell_tag="claims"):
    """Theorem 2's rho* = 0.8: no finite Step 1 solution as printed; our well-posed variant's rho*.

    ``range_check`` (:func:`nlos_repro.tracking.operating_range_check` with the exact
    linearisation) adds whether the variant's certificate covers the operating range.
    ``sector`` is ``(rho, range_check, smoothing)`` of the design with the exact sector
    construction (``TrackingDesign(construction="sector")``): a second reading, whose certificate
    covers the range by construction; ``smoothing`` says whether it was designed on (26) (the
    quick build designs it without the smoothing models).
    ``running`` is ``(point_check, certificate, residual_rms)`` for the sector design's loop that runs
    (:func:`nlos_repro.tracking.running_loop_point_check`, :func:`nlos_repro.tracking.running_loop_certificate`,
    the RMS of the T-S output's fitting residual along the run, ns): what the certificate says about the
    TDOA output and the observer's premises at the estimate.
    ``robust`` is the summary of the robust redesign for the loop that runs
    (:func:`nlos_repro.tracking.robust_loop.robust_loop_sweep`): ``{"rows": [...], "d_star": smallest feasible
    d_min or None, "rho", "gain_sq", "points_failed", "n_points", "cells_passing", "cells_in_domain", "radius",
    "nominal_min_distance_m"}``; it adds a reading and says on which domain the certificate covers that loop.
    ``bound`` is the list of :class:`nlos_repro.tracking.bound.BoundRow` of the covering design variants
    (:func:`nlos_repro.tracking.bound_table`), the first being the sector design with Step 1's P1 and the
    triangle; the note says which relaxation buys what and how far the quoted rho* is from the worst-case
    gain of the loop that runs.
    """
    variant = Reading("robot-frame tracking error variant, interpolated rules (notebook 3)", rho, None,
                      "(43) verified on every rule block")
    readings = [Reading("as printed", None, None, as_stated_note), variant]
    verdict = not_reproducible_as_stated(
        "for a fixed heading the lateral direction and the bias states are uncontrollable, so (46) with Q1 > 0 fails",
        evidence=as_stated_note, variant=variant)
    if range_check is not None:
        r = range_check.report
        verdict = verdict.with_note(
            f"the interpolated design's certificate {'covers' if range_check.covered else 'does not cover'} the operating "
            f"range: with the exact linearization (43) is violated by up to {r.worst_rel:.2g} (relative; tolerance "
            f"{r.rtol:g}) at {r.worst_label} (heading deg, turn, speed, rule)" if not range_check.covered else
            f"the interpolated design's certificate holds on the whole grid of headings and turns (worst {r.worst_rel:.2g})")
    if sector is not None:
        s_rho, s_rc, smoothing = sector
        what = "on (26)" if smoothing else "without the smoothing models (quick build)"
        readings.append(Reading(f"variant with the exact sector construction, {what}", s_rho, None,
                                "(43) on every vertex block covers every heading, turn in range and speed in range"))
        verdict = verdict.with_note(
            f"with the exact sector construction ({what}) rho* = {s_rho:.4g} and the grid check "
            + ("passes" if s_rc.covered else "FAILS") + f" (worst relative {s_rc.report.worst_rel:.2g})")
    if bound:
        best = min((r for r in bound if r.covers), key=lambda r: r.rho)
        verdict = verdict.with_note(
            f"the covering design quoted is '{best.name}': rho* = {best.rho:.4g} against a worst-case gain of "
            f"{best.running_gain:.4g} for the loop that runs along its own nominal run (ratio {best.ratio:.2f}, "
            + ("within" if best.ratio <= 2 else "not within") + " a factor 2); relaxations measured against the sector "
            f"design with Step 1's P1 and the heading triangle (rho* = {bound[0].rho:.4g}, ratio {bound[0].ratio:.2f}): "
            + "; ".join(f"{r.name}: rho* = {r.rho:.4g}, ratio {r.ratio:.2f}" for r in bound[1:])
            + " (one common quadratic Lyapunov function in every variant; a parameter-dependent one was not tried)")
    if running is not None:
        pts, cert, res_rms = running
        verdict = verdict.with_note(
            f"for the loop that runs (TDOA output, observer premises at the estimate) (43) with the sector design's "
            f"P_bar and rho* holds at {pts['n_points'] - pts['n_failed']} of {pts['n_points']} random points at least "
            f"{pts.get('d_min', 0):g} m from every receiver, but the vertex certificate over {cert.cells.shape[0]} cells "
            f"covers {100 * cert.area_share:.0f} % of the room at rho = {cert.rho_cert:.4g}"
            + (" (the whole room)" if cert.passed.all() else
               ": no certificate of that loop on the room with this P_bar (failing cells fail in the state part, "
               "for every rho, or need a larger rho)")
            + "; the T-S output's fitting "
            f"residual, which the linearization counts as TDOA noise, has RMS {res_rms:.3g} ns along the run")
    if robust is not None:
        tried = ", ".join(f"{r['d_min']:g} m {'feasible' if r['feasible'] else 'infeasible'}" for r in robust["rows"])
        if robust.get("d_star") is None:
            verdict = verdict.with_note(
                "a robust Step 2 for the loop that runs (TDOA Jacobian as the T-S output plus a norm-bounded deviation, "
                f"observer premises at any estimate; pose-only observer) has no verified solution on any domain tried ({tried})")
        else:
            readings.append(Reading(f"robust redesign for the loop that runs (pose-only observer), domain min_k ||p - r_k|| >= "
                                    f"{robust['d_star']:g} m", robust["rho"], None,
                                    "(43) for the TDOA output and premises at any estimate, S-procedure, verified"))
            tail = (f"the nominal run stays {robust['nominal_min_distance_m']:.1f} m from every receiver, inside the "
                    "certified domain" if robust["nominal_min_distance_m"] >= robust["d_star"] else
                    f"the nominal run comes within {robust['nominal_min_distance_m']:.1f} m of a receiver, outside the "
                    "certified domain")
            verdict = verdict.with_note(
                f"a robust Step 2 (TDOA Jacobian = T-S output + deviation of norm <= delta(d_min), observer premises at "
                f"any estimate), solved on the pose-only observer (3 states; the 23-state loop of (26) is not redesigned "
                f"here), certifies the loop that runs on min_k ||p - r_k|| >= {robust['d_star']:g} m with rho = "
                f"{robust['rho']:.4g} (worst-case gain of that loop along its nominal run {robust['gain_sq']:.4g}; "
                f"(43) fails at {robust['points_failed']} of {robust['n_points']} random points of the domain; cell-vertex "
                f"check: {robust['cells_passing']} of {robust['cells_in_domain']} cells meeting the domain pass); domains "
                f"tried: {tried} (where delta >= min_j sigma_min(J_j) = {robust['radius']:.3g} the deviation ball holds an "
                "output that does not see a position direction, so no certificate of this form exists; the bound is "
                f"conservative there, not the loop); {tail}")
    return Claim(claim("theorem2_rho"), verdict, tuple(readings),
                 f"as stated: no finite Step 1 solution; variant rho* = {rho:.4g}", page, cell_tag)


def eq61_claim(ratios, *, gains=None, rho=None, random_vs_worst=None, initial_term=None, page="03_tracking_control",
               cell_tag="claims"):
    """(61) about 0.7, over every reading of the ratio (printed, corrected, without the initial term,
    over v_bar only, from zero initial state); ``ratios`` is ``{reading label: MeanInterval}``, the
    corrected form first, the printed form second.

    ``gains`` (``{label: squared gain}``) are the worst-case energy gains of the linearized closed
    loop (:func:`nlos_repro.tracking.worst_case_gain`), what rho* bounds; they are quoted in the
    reason beside ``rho`` (a ratio of one random run is not a worst case).

    ``random_vs_worst`` = (mean ratio of random runs from zero initial state, worst-case gain over
    the same disturbance channels) and ``initial_term`` = mean V(0) / D of the runs from (58) put
    the arguments of the reason in numbers: every reading depends on the variant's P_bar (through
    V(0) = xi(0)^T P_bar xi(0)) and weights, the printed form subtracts V(0) twice, and a random
    disturbance reaches only a small fraction of the worst case, so a random run at 0.7 = 0.875
    rho* (the paper's rho* = 0.8) is itself implausible.
    """
    readings = [_reading(k, v) for k, v in ratios.items()]
    verdict = judge_value(claim("eq61"), readings, rel_tol=CRITERIA["eq61_rel_tol"][0])
    notes = ["every reading depends on the variant's P_bar (the initial-state term V(0) = xi(0)^T P_bar xi(0)) and "
             "on its weights Q1, Q2, R, which the paper's dimensions do not fix; the printed (61) subtracts V(0) twice"]
    if initial_term is not None:
        notes.append(f"here V(0) / D = {float(initial_term):.3g} on average")
    if random_vs_worst is not None:
        r_, w_ = (float(x) for x in random_vs_worst)
        notes.append(f"a random run from zero initial state reaches {r_:.3g}, {r_ / w_:.2g} of the worst case {w_:.4g} over "
                     "the same channels, so the paper's 0.7 = 0.875 of its rho* = 0.8 would need a near-worst-case "
                     "disturbance, not the random noise of Section V")
    verdict = verdict.with_note("; ".join(notes))
    if gains:
        if rho is None:
            raise ValueError("rho: needed to quote the worst-case gains")
        verdict = verdict.with_note("worst-case energy gain of the linearized loop from zero initial state (what rho* "
                                    "bounds): " + ", ".join(f"{k} {v:.4g}" for k, v in gains.items())
                                    + f", against rho* = {rho:.4g}")
    labels = list(ratios)
    ours = f"printed form {ratios[labels[1]].mean:.3g}, corrected {ratios[labels[0]].mean:.3g}"
    return Claim(claim("eq61"), verdict, tuple(readings), ours, page, cell_tag)


def bias_transient_claim(bias_errors, *, alternatives=None, information=None, page="03_tracking_control",
                         cell_tag="bias_transient"):
    """Fig. 3: the bias estimates converge in a short transient.

    ``bias_errors`` is ``{"f": (rms error, rms bias), "s": (...)}`` after the transient (the
    paper's observer). The headline reading is the worse of the two ratios; the claim holds if
    it is below the criterion of :data:`nlos_repro.paper.CRITERIA`.

    Parameters
    ----------
    alternatives : dict, optional
        ``{reading label: bias_errors}`` of other estimators or noise readings (e.g. the
        extended Kalman filter on (26) of :func:`nlos_repro.tracking.kalman_bias_estimates`):
        extra readings, so the verdict says whether any estimator reaches the criterion.
    information : dict, optional
        ``{bias label: predicted std / bias RMS}`` of :func:`nlos_repro.tracking.bias_information`,
        quoted in the reason (how observable each bias is).
    """
    threshold, words = CRITERIA["bias_transient"]

    def worst_of(errs):
        r = {k: e / b for k, (e, b) in errs.items()}
        w = max(r, key=r.get)
        return w, r

    worst, ratios = worst_of(bias_errors)
    readings = [Reading(f"H-inf observer (32): worse of f and s ({worst})", ratios[worst], None,
                        "both biases must converge")]
    readings += [Reading(f"H-inf observer (32): {k} alone", v) for k, v in ratios.items()]
    for label, errs in (alternatives or {}).items():
        w, r = worst_of(errs)
        readings.append(Reading(f"{label}: worse of f and s ({w})", r[w], None, ", ".join(f"{k} {v:.2f}" for k, v in r.items())))
    verdict = judge_threshold(claim("bias_transient"), readings, threshold, criterion=words)
    if information:
        verdict = verdict.with_note("Kalman-predicted std / bias RMS per bias (how observable it is along the run): "
                                    + ", ".join(f"{k} {v:.2f}" for k, v in information.items()))
    ours = "RMS error / RMS bias after 50 s: " + ", ".join(f"{k} {v:.2f}" for k, v in ratios.items())
    return Claim(claim("bias_transient"), verdict, tuple(readings), ours, page, cell_tag)


def fig7_claim(difference, clean_difference, *, page="03_tracking_control", cell_tag="claims"):
    """Fig. 7: tracking is worse without the smoothing models (paired RMSE difference, without - with)."""
    readings = [_reading("same noise draws, paired over runs", difference),
                Reading("no noise, biases only (one run)", clean_difference, None)]
    verdict = judge_effect(claim("fig7_smoothing"), readings)
    return Claim(claim("fig7_smoothing"), verdict, tuple(readings),
                 f"RMSE difference (without - with) {difference.mean:.3g} m", page, cell_tag)


def best_shot_claim(rows, *, page="06_sensitivity", cell_tag="claims"):
    """0.2874 for filter (15) under every alternative of the open choices (its best shot).

    ``rows`` are the results of :func:`nlos_repro.sweeps.sensitivity_task`, the configuration
    as used first. Each alternative is a reading of the proposed filter's (62); the reason
    names the best one and its ratio to the predicted PCRLB in mean-error form.
    """
    readings = [Reading(f"{r['choice']}: {r['label']}", r["proposed"]["mean"], tuple(r["proposed"]["ci95"]),
                        f"predicted PCRLB, mean-error form {r['pcrlb_predicted_mean_error']:.3f} m") for r in rows]
    best = min(rows, key=lambda r: r["proposed"]["mean"])
    verdict = judge_value(claim("avgerr_proposed"), readings, rel_tol=CRITERIA["avgerr_rel_tol"][0]).with_note(
        f"best filter (15) found: {best['proposed']['mean']:.3f} m ({best['choice']}: {best['label']}), "
        f"{best['proposed']['mean'] / best['pcrlb_predicted_mean_error']:.2f} x its predicted bound in mean-error form")
    return Claim(claim("avgerr_proposed"), verdict, tuple(readings), f"{readings[0].value:.3f}", page, cell_tag)


def remark1_claim(fits, *, size_fits=None, page="06_sensitivity", cell_tag="remark1"):
    """Remark 1: design cost proportional to xi^6 J.

    ``fits`` is ``{design label: {"exponent": p, "r2": r2}}`` of the wall time (this machine);
    ``size_fits`` the same of a machine-independent cost of the SDP (the interior-point
    estimate ``ipm_cost`` of :func:`nlos_repro.sweeps.complexity_task`). With ``size_fits``
    the size readings come first (the first of them is the headline reading) and the wall
    times are second readings.
    """
    readings = [Reading(f"{k}: interior-point cost per iteration from the SDP's sizes (machine-independent)",
                        v["exponent"], None, f"fitted exponent against xi^6 J, r^2 = {v['r2']:.2f}")
                for k, v in (size_fits or {}).items()]
    readings += [Reading(f"{k}: wall time on this machine" if size_fits else k, v["exponent"], None,
                         f"fitted exponent of design time against xi^6 J, r^2 = {v['r2']:.2f}" if "r2" in v else
                         "fitted exponent of design time against xi^6 J") for k, v in fits.items()]
    verdict = judge_value(claim("remark1"), readings, abs_tol=CRITERIA["remark1_abs_tol"][0])
    n_size = len(size_fits or {})
    ours = ", ".join(f"p = {r.value:.2f} ({r.label.split(':')[0]})" for r in (readings[:n_size] if n_size else readings))
    if n_size:
        ours = f"SDP size: {ours}; wall time: " + ", ".join(f"p = {r.value:.2f} ({r.label.split(':')[0]})"
                                                          for r in readings[n_size:])
    return Claim(claim("remark1"), verdict, tuple(readings), ours, page, cell_tag)


# ----------------------------------------------------------------------------- private


def _reading(label, summary, note=""):
    return Reading(label, summary.mean, summary.ci, note)


def _split_by_tracking(rows):
    """Sweep rows that keep track and those that lose it (``CRITERIA["pf_track_rmse_ratio"]``)."""
    rows = list(rows)
    limit = CRITERIA["pf_track_rmse_ratio"][0]
    best = {}
    for r in rows:
        key = (r["reading"], r["estimate"])
        best[key] = min(best.get(key, np.inf), r["rmse"])
    keep = [r for r in rows if r["rmse"] <= limit * best[(r["reading"], r["estimate"])]]
    return keep, [r for r in rows if r["rmse"] > limit * best[(r["reading"], r["estimate"])]]


def _sweep_reading(r):
    """A reading from one tidy row of the particle-filter sweep."""
    setting = (f"bandwidth x{r['bandwidth_scale']:g}" if r["roughening"] else "no roughening")
    return Reading(f"{r['filter']} {r['model']} ({r['estimate']}), {r['reading']}, {r['particles']} particles, {setting}",
                   r["mean_error"], (r["low"], r["high"]), f"PF sweep, {r['n_runs']} runs")


def _value(v):
    return v.mean if hasattr(v, "mean") else float(v)


def _alternative(filter_label, reading_label, v):
    """A reading of another set-up: a MeanInterval (with its interval) or a bare value."""
    ci = getattr(v, "ci", None)
    return Reading(f"{filter_label}, {reading_label}", _value(v), ci)


def _claim(key, readings, verdict, page, cell_tag, context=""):
    head = readings[0]
    return Claim(claim(key), verdict.with_note(context), tuple(readings), f"{head.value:.3f}", page, cell_tag)


def controller_fuzzy_claim(spread, *, freedom=None, after_step=5, page="03_tracking_control", cell_tag="fuzzy"):
    """(32): the tracking controller is fuzzy, u = sum_j alpha_j K_j with rule-dependent gains K_j.

    ``spread`` is :func:`nlos_repro.tracking.gain_spread` with the controller memberships of the
    run from step ``after_step`` on. The headline reading is the spread of the rule gains,
    max ||K_k - K_l||_2 / max ||K_k||_2; the gain the run actually applies, sum_l beta_l(t) K_l,
    is a second reading. Our criterion (the paper gives none) is
    ``CRITERIA["controller_fuzzy"]``.

    ``freedom`` (:func:`nlos_repro.tracking.step1_gain_freedom`) measures how different the gains of
    valid (49) points near the optimum may be. With it the verdict is ``untestable as printed``: (49)
    imposes every pair (k, l), so each K_l must satisfy the block of every model and nothing in the
    design problem makes the gains rule-dependent; whether they differ is set by the solver's
    objective (the spread at the optimum against the spreads of points with lambda_min(W1) at
    ``fraction`` of it), and (49) on (26) as printed has no solution with W1 > 0 at all.
    """
    paper = claim("controller_fuzzy")
    threshold, words = CRITERIA["controller_fuzzy"]
    lo, hi = np.asarray(spread["membership_min"], float), np.asarray(spread["membership_max"], float)
    members = ", ".join(f"{a:.3f}-{b:.3f}" for a, b in zip(lo, hi))
    readings = (
        Reading(f"rule gains K_1..K_{spread['n_controller_rules']} of Step 1", spread["controller_gain_spread"], None,
                f"largest gain norm {spread['controller_gain_norm']:.4g}"),
        Reading(f"gain applied along the run, sum_l beta_l(t) K_l, t >= {after_step}", spread["effective_gain_spread"],
                None, f"memberships beta_l(t) in [{members}]"),
    )
    verdict = judge_threshold(paper, readings, threshold, below=False, criterion=words)
    if spread["controller_gain_spread"] < threshold:
        verdict = verdict.with_note(
            f"our controller is one linear gain: the rule gains differ by {spread['controller_gain_spread']:.2g} of "
            f"their norm and the memberships along the run stay in [{members}] for t >= {after_step}; the fuzziness "
            f"is in the observer (its heading-rule gains L_g differ by {spread['observer_gain_spread']:.2g} of the "
            "largest)")
    if freedom is not None:
        lo_f, hi_f = min(freedom["spreads"]), max(freedom["spreads"])
        readings = readings + (Reading(f"valid (49) points with lambda_min(W1) >= {freedom['fraction']:g} x optimum, "
                                       "largest spread found", freedom["max_spread"], None,
                                       f"{len(freedom['spreads'])} directions: spreads {lo_f:.2g}-{hi_f:.2g}"),)
        verdict = untestable(
            "(49) imposes every pair (k, l), so each K_l must satisfy the block of every model k: nothing in the design "
            "problem makes the gains rule-dependent, and which valid point a solver returns is set by its objective "
            f"(spread {freedom['optimum_spread']:.2g} at the max lambda_min(W1) optimum, {lo_f:.2g}-{hi_f:.2g} at valid "
            f"points with lambda_min(W1) >= {freedom['fraction']:g} of it); (49) on (26) as printed has no solution with "
            "W1 > 0 at all", readings, evidence=verdict.reason)
    ours = (f"max ||K_k - K_l|| / ||K|| = {spread['controller_gain_spread']:.2g}; memberships [{members}] "
            f"for t >= {after_step}")
    return Claim(paper, verdict, readings, ours, page, cell_tag)
