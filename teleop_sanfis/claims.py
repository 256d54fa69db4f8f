"""Verdicts on the teleoperation paper's claims (Tables 1-4, "within 15 s").

:func:`claims` turns the Monte Carlo payload of :func:`teleop_sanfis.tables.results_payload`
into :class:`repro_core.claims.Claim` records, one per printed claim, with the readings tried
(headline first) and one verdict category of :data:`repro_core.claims.CATEGORIES`. The paper's
values come from :mod:`teleop_sanfis.paper`; the criteria for claims the paper states without
a test are :data:`teleop_sanfis.paper.CRITERIA`.

Rules
-----
* Tables 2-4 ("SANFIS error smaller than ANFIS by the printed factor |ANFIS| / |SANFIS|"): if
  the quantity barely responds to compensation at all (the RMS of the uncompensated baseline and
  of ANFIS differ by less than ``CRITERIA["response_rel"]``), it cannot show a difference between
  two compensators: ``untestable as printed``. Otherwise the printed factor is compared with our
  ratios RMS(ANFIS) / RMS(reading) (:func:`repro_core.claims.judge_value`, within
  ``CRITERIA["ratio_rel_tol"]``), over the SANFIS readings run (Simpson 1/3 along time per series
  headline; Layer 1 as printed, trapezoid, Simpson 3/8 where run) and the ratio of |signed means|.
* Table 1 ranges: the mean convergence time against the printed range (its centre, with half
  its width as tolerance). The ordering (SANFIS faster): the paired difference of convergence
  times (:func:`repro_core.claims.judge_effect`).
* "within 15 s": the upper end of the interval of SANFIS' convergence time below 15 s, every
  seed converged (:func:`repro_core.claims.judge_threshold`).
* the same convergence claims on settling per manoeuvre (:func:`settling_claims`, separate rows
  ``*:settling``; the payload's ``"settling"`` entry, :func:`teleop_sanfis.tables.settling_summary`):
  Table 1 ranges against the mean settling time over the manoeuvres; the ordering on the paired
  difference of those means; "within 15 s" on the slowest manoeuvre over all seeds (every
  manoeuvre must settle within its hold). Each row states the power: the smallest paired difference
  detectable at 80 % power, or the interval's half-width.
* passivity of (4)-(6) (:func:`passivity_claim`): the smallest energy the master-slave channel
  absorbs, over the delays, delay kinds, operator grips and layers of the delay study
  (:mod:`teleop_sanfis.channel`), must stay above ``-cfg.channel_energy_tolerance``
  (:func:`repro_core.claims.judge_threshold`). Headline: the paper's coupling (no passivity layer),
  worst case over the runs; then every run of it. The wave-variable and time-domain passivity
  layers (beyond the paper) are notes with their energy, stability and tracking cost.
"""

from __future__ import annotations


from repro_core.claims import Claim, Reading, judge_effect, judge_threshold, judge_value, untestable

from repro_core.stats import minimal_detectable_difference

from .metrics import confidence_interval
from .montecarlo import MonteCarloResult
from .paper import CRITERIA, PAPER_TABLES, claim
from .tables import error_tables, table1

__all__ = ["verdicts", "claims", "passivity_claim", "settling_claims"]

#: The SANFIS readings (method of :data:`teleop_sanfis.controller.METHODS`, words), headline first;
#: why this one is the headline: :func:`teleop_sanfis.config.deviations`, entry "SANFIS".
_SANFIS_READINGS = (
    ("SANFIS", "Simpson 1/3 along time, weights restarted on each wheel's series (the headline SANFIS)"),
    ("layer1_printed", "Layer 1 as printed: h/3 [e_R^2 + 3 e_L^2], a weighting of the two wheels' squared errors"),
    ("trapezoid", "trapezoid rule along time, per series"),
    ("simpson38", "Simpson 3/8 rule along time, per series"),
)


def verdicts(mc: MonteCarloResult, t1=None, tables=None):
    """One verdict per claim of the paper (Tables 1-4, 'convergent within 15 s').

    Rules (paired over seeds, 95 % Student-t intervals):

    * error tables: the paper claims SANFIS < ANFIS for every quantity, by the factor
      |ANFIS| / |SANFIS| of its printed values (6 to 2e5). "contradicted" if the interval of
      RMS(SANFIS) - RMS(ANFIS) lies above 0; "not reproduced (no difference resolved)" if it
      contains 0; if it lies below 0, "reproduced" when our ratio RMS(ANFIS) / RMS(SANFIS) is at
      least half the paper's factor, else "direction only" (SANFIS smaller, but by far less
      than the paper's factor).
    * Table 1: the ranges (ANFIS 20-25 s, SANFIS 15-20 s) are "reproduced" if the interval of
      our mean convergence time lies inside the range; the ordering claim (SANFIS faster)
      uses the paired difference like the error tables.
    * conv15: "reproduced" if every seed's SANFIS run converged and the upper end of the
      interval of the convergence time is <= 15 s.
    """
    t1 = table1(mc) if t1 is None else t1
    tables = error_tables(mc) if tables is None else tables
    out = {}
    both = "ANFIS" in mc.methods and "SANFIS" in mc.methods
    if both:
        for table, entries in tables.items():
            for key, entry in entries.items():
                diff = entry["SANFIS_minus_ANFIS_rms"]
                pa, ps = entry["methods"]["ANFIS"]["paper"], entry["methods"]["SANFIS"]["paper"]
                ma, ms = entry["methods"]["ANFIS"]["mean"]["mean"], entry["methods"]["SANFIS"]["mean"]["mean"]
                ra, rs = entry["methods"]["ANFIS"]["rms"]["mean"], entry["methods"]["SANFIS"]["rms"]["mean"]
                paper_ratio = abs(pa) / abs(ps) if ps else None
                our_ratio = ra / rs if rs else None
                verdict = _difference_verdict(diff)
                if verdict == "reproduced" and paper_ratio is not None and our_ratio is not None \
                        and our_ratio < 0.5 * paper_ratio:
                    verdict = "direction only"
                out[f"{table}:{key}"] = {
                    "claim": f"SANFIS error in {entry['symbol']} smaller than ANFIS "
                             f"(paper {pa:.4g} vs {ps:.4g})",
                    "verdict": verdict,
                    "paper_ratio_abs": paper_ratio,
                    "our_ratio_abs_mean": abs(ma) / abs(ms) if ms else None,
                    "our_ratio_rms": our_ratio,
                    "difference_rms": diff,
                }
        conv_a = mc.values("ANFIS", lambda s, m: s.convergence[m])
        conv_s = mc.values("SANFIS", lambda s, m: s.convergence[m])
        out["table1:order"] = {"claim": "SANFIS needs less (pre-training) convergence time than ANFIS",
                               "verdict": _difference_verdict(confidence_interval(conv_s - conv_a)),
                               "difference": confidence_interval(conv_s - conv_a)}
        for name in ("ANFIS", "SANFIS"):
            lo, hi = PAPER_TABLES["table1"][name]
            ci = t1[name]["convergence_time_s"]
            inside = (ci["low"] is not None and ci["n_missing"] == 0
                      and lo <= ci["low"] and ci["high"] <= hi)
            out[f"table1:{name}"] = {
                "claim": f"{name} convergence time {lo:g}-{hi:g} s",
                "verdict": "reproduced" if inside else "not reproduced",
                "ours": ci,
            }
    if "SANFIS" in mc.methods:
        ci = t1["SANFIS"]["convergence_time_s"]
        ok = ci["n_missing"] == 0 and ci["high"] is not None and ci["high"] <= PAPER_TABLES["conv15"]
        out["conv15"] = {"claim": "with SANFIS all trajectories converge within 15 s",
                         "verdict": "reproduced" if ok else "not reproduced", "ours": ci}
    return out


def claims(payload, *, page, cell_tag):
    """Every claim of the teleoperation paper with its verdict, from the Monte Carlo payload.

    Returns
    -------
    list of Claim
    """
    out = []
    for table in ("table2", "table3", "table4"):
        for key, entry in payload[table].items():
            out.append(_error_claim(table, key, entry, page, cell_tag))
    out += _table1_claims(payload, page, cell_tag)
    if "settling" in payload:
        out += settling_claims(payload["settling"], page=page, cell_tag=cell_tag)
    return out


def settling_claims(settling, *, page, cell_tag):
    """The convergence claims of Table 1 and Sec. 5 judged on settling per manoeuvre.

    Parameters
    ----------
    settling : dict
        :func:`teleop_sanfis.tables.settling_summary` (with ANFIS and SANFIS).

    Returns
    -------
    list of Claim
        ``table1:ANFIS:settling``, ``table1:SANFIS:settling``, ``table1:order:settling``,
        ``conv15:settling`` (those whose methods are present).
    """
    methods = settling["methods"]
    band = settling["band"]
    words = (f"band {band:g} x step on Theta_s, {len(settling['manoeuvres'])} manoeuvres per seed, unsettled "
             f"censored at the {settling['censor_s']:g} s hold")
    out = []
    for name in ("ANFIS", "SANFIS"):
        if name not in methods:
            continue
        paper = claim(f"table1:{name}:settling")
        ci = methods[name]["mean_settling_s"]
        lo, hi = PAPER_TABLES["table1"][name]
        reading = Reading("mean settling time over the manoeuvres, interval over seeds", ci["mean"], _interval(ci),
                          words)
        verdict = judge_value(paper, [reading], abs_tol=(hi - lo) / 2)
        half = None if ci.get("low") is None else (ci["high"] - ci["low"]) / 2
        verdict = verdict.with_note(
            f"power: the interval's half-width is {half:.3g} s against the {lo:g}-{hi:g} s range"
            if half is not None else "power: fewer than 2 seeds")
        out.append(Claim(paper, verdict, (reading,), _fmt(ci), page, cell_tag))
    diff = settling["differences"].get("SANFIS_minus_ANFIS")
    if diff is not None:
        paper = claim("table1:order:settling")
        periods, why = CRITERIA["settling_resolution_periods"]
        grid = periods * settling["control_period_s"]
        ci = None if diff.get("low") is None else (diff["low"] - grid, diff["high"] + grid)
        reading = Reading("SANFIS minus ANFIS mean settling time, paired over seeds", diff["mean"], ci,
                          f"{words}; interval widened by {grid:g} s: {why}")
        verdict = judge_effect(paper, [reading], direction=-1)
        verdict = verdict.with_note(_settling_power(diff, settling))
        out.append(Claim(paper, verdict, (reading,), _fmt(diff), page, cell_tag))
    if "SANFIS" in methods:
        paper = claim("conv15:settling")
        row = methods["SANFIS"]
        # a manoeuvre that never settles has no settling time: the reading has no value (it fails)
        value = row["longest_s"] if row["all_settled"] else None
        reading = Reading("slowest SANFIS manoeuvre over all seeds (every manoeuvre must settle)", value, None,
                          f"{100 * row['settled_fraction']:.0f} % of manoeuvres settled"
                          + ("" if row["all_settled"] else " (no settling time: an unsettled manoeuvre)") + f"; {words}")
        verdict = judge_threshold(paper, [reading], paper.value,
                                  criterion="every manoeuvre settled, the slowest below 15 s")
        notes = [f"the manoeuvre window is {settling['censor_s']:g} s, so an unsettled manoeuvre counts as not "
                 "converged within 15 s"]
        for other in ("ANFIS", "baseline"):
            if other in methods:
                o = methods[other]
                notes.append(f"{other}: {100 * o['settled_fraction']:.0f} % settled, slowest "
                             f"{'n/a' if o['longest_s'] is None else format(o['longest_s'], '.3g')} s")
        out.append(Claim(paper, verdict.with_note("; ".join(notes)), (reading,),
                         "not every manoeuvre settled" if not row["all_settled"] else f"{value:.3g} s",
                         page, cell_tag))
    return out


def _settling_power(diff, settling):
    if diff.get("mdd") is None:
        return "power: fewer than 2 paired seeds"
    text = (f"power ({diff['n']} paired seeds): the smallest |SANFIS - ANFIS| mean settling difference detectable "
            f"at 80 % power (two-sided 5 %) is {diff['mdd']:.3g} s")
    base = settling["differences"].get("ANFIS_minus_baseline")
    if base is not None and base.get("low") is not None:
        text += (f"; for scale, ANFIS minus no compensation: {base['mean']:.3g} s "
                 f"[{base['low']:.3g}, {base['high']:.3g}]")
    return text


# ----------------------------------------------------------------------------- private


def _rms(entry, method):
    m = entry["methods"].get(method)
    return None if m is None else m["rms"]["mean"]


def _error_claim(table, key, entry, page, cell_tag):
    paper = claim(f"{table}:{key}")
    base, anfis = _rms(entry, "baseline"), _rms(entry, "ANFIS")
    readings = []
    for method, words in _SANFIS_READINGS:
        rms = _rms(entry, method)
        if rms:
            readings.append(Reading(f"RMS(ANFIS) / RMS({method})", anfis / rms, None, words))
    ma = entry["methods"]["ANFIS"]["mean"]["mean"]
    ms = entry["methods"]["SANFIS"]["mean"]["mean"]
    if ms:
        readings.append(Reading("|mean(ANFIS)| / |mean(SANFIS)|", abs(ma) / abs(ms), None,
                                "the tables' unlabelled statistic read as a signed mean"))
    diff = entry["SANFIS_minus_ANFIS_rms"]
    ours = f"RMS ratio ANFIS/SANFIS {readings[0].value:.3f}"
    if base is not None and anfis is not None:
        response = abs(anfis - base) / abs(base)
        limit, words = CRITERIA["response_rel"]
        if response < limit:
            verdict = untestable(
                f"{entry['symbol']} barely responds to compensation: RMS without compensation {base:.4g}, with ANFIS "
                f"{anfis:.4g} ({100 * response:.2g} %, below {100 * limit:g} %: {words}); it cannot show a "
                f"factor {paper.value:.3g} between two compensators", readings)
            return Claim(paper, verdict.with_note(_power_note(diff, anfis, paper.value)), tuple(readings), ours,
                         page, cell_tag)
    verdict = judge_value(paper, readings, rel_tol=CRITERIA["ratio_rel_tol"][0])
    if diff.get("low") is not None:
        verdict = verdict.with_note(f"paired RMS(SANFIS) - RMS(ANFIS): {diff['mean']:.3g} "
                                    f"[{diff['low']:.3g}, {diff['high']:.3g}]")
    verdict = verdict.with_note(_power_note(diff, anfis, paper.value))
    return Claim(paper, verdict, tuple(readings), ours, page, cell_tag)


def _power_note(diff, anfis_rms, paper_factor):
    """What the Monte Carlo can resolve: the paired interval's half-width and the smallest
    RMS(SANFIS) - RMS(ANFIS) a paired t-test detects at 80 % power (two-sided 5 %), also as a
    fraction of RMS(ANFIS), against the difference the paper's factor implies."""
    if diff.get("low") is None or diff.get("std") is None or not anfis_rms:
        return "power: fewer than 2 paired seeds, no resolvable difference can be stated"
    half = (diff["high"] - diff["low"]) / 2.0
    mdd = minimal_detectable_difference(diff["std"], diff["n"])
    implied = anfis_rms * (1.0 / paper_factor - 1.0) if paper_factor else None
    text = (f"power ({diff['n']} paired seeds): the 95 % interval's half-width is {half:.3g}; the smallest "
            f"|RMS(SANFIS) - RMS(ANFIS)| detectable at 80 % power (two-sided 5 %) is {mdd:.3g} "
            f"= {100 * mdd / anfis_rms:.3g} % of RMS(ANFIS)")
    if implied is not None:
        text += f"; the printed factor implies a difference of {implied:.3g}"
    return text


def _interval(ci):
    return None if ci.get("low") is None else (ci["low"], ci["high"])


def _table1_claims(payload, page, cell_tag):
    t1 = payload["table1"]
    out = []
    for name in ("ANFIS", "SANFIS"):
        if name not in t1:
            continue
        paper = claim(f"table1:{name}")
        lo, hi = t1[name]["paper_s"]
        ci = t1[name]["convergence_time_s"]
        reading = Reading("simulated time until the error stays in the band (seeds that converged)", ci["mean"],
                          _interval(ci), f"{ci['n_missing']} seeds did not converge")
        verdict = judge_value(paper, [reading], abs_tol=(hi - lo) / 2).with_note(_DEGENERATE)
        if name == "SANFIS":
            verdict = verdict.with_note(_TABLE1_INCONSISTENCY)
        out.append(Claim(paper, verdict, (reading,), _fmt(ci), page, cell_tag))
    order = payload["verdicts"].get("table1:order")
    if order is not None:
        d = order["difference"]
        reading = Reading("SANFIS minus ANFIS convergence time, paired over seeds", d["mean"], _interval(d))
        out.append(Claim(claim("table1:order"), judge_effect(claim("table1:order"), [reading], direction=-1),
                         (reading,), _fmt(d), page, cell_tag))
    if "SANFIS" in t1:
        ci = t1["SANFIS"]["convergence_time_s"]
        value = None if ci["n_missing"] else ci["mean"]   # a seed that never converges has no convergence time
        reading = Reading("SANFIS convergence time (every seed must converge)", value,
                          None if ci["n_missing"] else _interval(ci), f"{ci['n_missing']} seeds did not converge")
        verdict = judge_threshold(claim("conv15"), [reading], claim("conv15").value,
                                  criterion="the whole interval below 15 s").with_note(_TABLE1_INCONSISTENCY)
        out.append(Claim(claim("conv15"), verdict, (reading,), _fmt(ci), page, cell_tag))
    return out


_DEGENERATE = ("the paper's reading: the test command moves until 38 s, so the time to stay in the band until the "
               "end is set by the scenario, not the controller; see the ':settling' row")

_TABLE1_INCONSISTENCY = ("the paper contradicts itself here: Table 1 gives SANFIS 15-20 s, Sec. 6 'almost within "
                         "15 seconds'; its training wall time (machine dependent) is in timings/teleop_training.json")


def _fmt(ci):
    if ci.get("mean") is None:
        return "n/a"
    if ci.get("low") is None:
        return f"{ci['mean']:.3g} s"
    return f"{ci['mean']:.3g} s [{ci['low']:.3g}, {ci['high']:.3g}]"


def _difference_verdict(ci):
    if ci["low"] is None:
        return "undecided (fewer than 2 seeds)"
    if ci["high"] < 0:
        return "reproduced"
    if ci["low"] > 0:
        return "contradicted"
    return "not reproduced (no difference resolved)"


def passivity_claim(rows, cfg, *, page, cell_tag):
    """The claim 'the coordination (4)-(6) makes the teleoperator passive', from the delay study.

    Parameters
    ----------
    rows : list of dict
        :func:`teleop_sanfis.channel.study_rows` (``layer``, ``kind``, ``delay_s``, ``grip``,
        ``min_energy_J``, ``diverged``, ``divergence_time_s``, ``max_abs_q_m_m``).
    cfg : TeleopConfig
        Supplies ``channel_energy_tolerance``.

    Returns
    -------
    Claim
    """
    paper = claim("passivity")
    tol = cfg.channel_energy_tolerance
    plain = [r for r in rows if r["layer"] == "plain"]
    wave = [r for r in rows if r["layer"] == "wave"]
    tdpa = [r for r in rows if r["layer"] == "tdpa"]
    if not plain:
        raise ValueError("rows: the delay study must include the plain coupling (the paper's scheme)")

    def span(sel):
        return ", ".join(f"{d:g}" for d in sorted({r["delay_s"] for r in sel}))

    readings = [Reading(f"paper's coupling (no passivity layer), worst over delays {span(plain)} s",
                        min(r["min_energy_J"] for r in plain), None,
                        f"{sum(r['diverged'] for r in plain)} of {len(plain)} runs diverged")]
    for r in plain:  # the readings are the paper's scheme only; the wave and TDPA layers are beyond the paper (notes)
        note = (f"diverged at {r['divergence_time_s']:g} s" if r["diverged"]
                else f"bounded, max |q_m| = {r['max_abs_q_m_m']:.3g} m")
        readings.append(Reading(f"{r['layer']}, {r['kind']} delay {r['delay_s']:g} s, operator {r['grip']}",
                                r["min_energy_J"], None, note))
    verdict = judge_threshold(paper, readings, -tol, below=False,
                              criterion=f"channel energy >= -{tol:g} J: passive")
    zero = [r for r in plain if r["delay_s"] == 0.0]
    delayed = [r for r in plain if r["delay_s"] > 0.0]
    released = [r for r in delayed if r["grip"] == "released"]
    note = []
    if zero:
        note.append(f"without delay the paper's coupling is passive (min E = {min(r['min_energy_J'] for r in zero):.3g} J)")
    if delayed:
        worst = [r for r in delayed if r["min_energy_J"] < -tol]
        note.append(f"with a delay it generates energy in {len(worst)} of {len(delayed)} runs (min E down to "
                    f"{min(r['min_energy_J'] for r in delayed):.3g} J)")
    if released:
        div = sorted({r["delay_s"] for r in released if r["diverged"]})
        note.append("after the operator lets go it diverges at delays " + (", ".join(f"{d:g}" for d in div) + " s"
                                                                        if div else "none"))
    if wave:
        note.append(f"the wave-variable layer, which the paper does not have, keeps E >= {min(r['min_energy_J'] for r in wave):.3g} J "
                    f"and {'every run bounded' if not any(r['diverged'] for r in wave) else 'some runs diverge'}")
    if tdpa:
        leak = max(r["tdpa_leak_J"] for r in tdpa)
        note.append(f"the time-domain passivity observer/controller, also beyond the paper, keeps E >= "
                    f"{min(r['min_energy_J'] for r in tdpa):.3g} J (its start-up floor lets at most {leak:.3g} J past "
                    f"the observers) and {'every run bounded' if not any(r['diverged'] for r in tdpa) else 'some runs diverge'}")
        cost = _tracking_at_largest_delay(rows)
        if cost:
            note.append("the price is tracking: RMS master-slave position error at the largest delay (operator "
                        "holding, constant delay) " + ", ".join(f"{layer} {v:.3g} rad" for layer, v in cost))
    if wave or tdpa:
        note.append("these layers are beyond the paper and do not change the verdict on its claim")
    verdict = verdict.with_note("; ".join(note))
    ours = (f"min E: plain {readings[0].value:.3g} J"
            + (f", wave {min(r['min_energy_J'] for r in wave):.3g} J" if wave else "")
            + (f", TDPA {min(r['min_energy_J'] for r in tdpa):.3g} J" if tdpa else "")
            + f"; plain runs diverged: {sum(r['diverged'] for r in plain)}/{len(plain)}")
    return Claim(paper, verdict, tuple(readings), ours, page, cell_tag)


def _tracking_at_largest_delay(rows):
    """``[(layer, rms_position_error_rad)]`` of the held, constant-delay runs at the largest delay."""
    sel = [r for r in rows if r["grip"] == "held" and r["kind"] == "constant"
           and r.get("rms_position_error_rad") is not None]
    if not sel:
        return []
    largest = max(r["delay_s"] for r in sel)
    order = {"plain": 0, "wave": 1, "tdpa": 2}
    return [(r["layer"], r["rms_position_error_rad"])
            for r in sorted((r for r in sel if r["delay_s"] == largest), key=lambda r: order.get(r["layer"], 9))]
