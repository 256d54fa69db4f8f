"""Step 1 of Theorem 2 exactly as printed, run as a diagnostic: (46), (49) on (26).

For a fixed heading theta_i the lateral direction of the pose block of (26) and the bias
states F, S (eigenvalue 1 when sum b_i = 1) cannot be moved by u, so (46) with Q_1 > 0 has
no solution with finite P_1. :func:`as_stated_step1` solves (49) as printed and reports
the solver's outcome and the uncontrollable modes (PBH test, :func:`uncontrollable_modes`).
"""

from __future__ import annotations

import time

import numpy as np

from repro_core import linsys

from ..augmented import tracking_system
from ..config import SectionV
from ..fuzzy import build_ts_model
from ..lmi.theorem2 import design_step1

__all__ = ["uncontrollable_modes", "as_stated_step1", "as_stated_table"]


def uncontrollable_modes(A, B, *, rtol=1e-9):
    """PBH test: the eigenvalues z of A with rank [z I - A, B] < n, largest |z| first.

    :func:`repro_core.linsys.uncontrollable_modes` with eigenvalues closer than 1e-6 taken
    as one.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    rtol : float
        Relative rank tolerance (singular values below ``rtol * max(1, s_max)`` are zero).

    Returns
    -------
    list of repro_core.linsys.PBHMode
        ``eigenvalue``, ``modulus`` and ``deficiency`` (dimension of the uncontrollable
        eigenspace) of each mode.
    """
    return linsys.uncontrollable_modes(A, B, tol=rtol, cluster_atol=1e-6)


def as_stated_step1(cfg: SectionV, *, rules="all", q1=None, r=None, w_floor=0.0, objective="feasibility",
                    solver=None):
    """Step 1 (49) on the 23-state system (26) exactly as printed, as a diagnostic.

    Parameters
    ----------
    cfg : SectionV
        Coefficients (``cfg.b``, ``cfg.a``) and weights (``cfg.q1``, ``cfg.r``).
    rules : "all" or "one"
        "one": the LMI of rule 1 only (i = j = 0). "all": every pair (i, j); the block
        depends on (i, j) only through (A_i, B_i) -- three distinct headings -- and Y_j, and
        every Y_j faces the same constraints, so the problem is solved exactly with one Y and
        the three distinct (A_i, B_i).
    w_floor : float
        ``W1 >= w_floor I`` (0: the printed W1 > 0 read as W1 >= 0).
    objective : "feasibility" or "max_min_eig"

    Returns
    -------
    dict
        ``step1`` (Step1Result), ``uncontrollable`` (per distinct rule, the PBH modes
        (:class:`repro_core.linsys.PBHMode`) with |z| >= 1 - 1e-9), ``n_states``, ``Q1``,
        ``R``.
    """
    ts = build_ts_model(cfg)
    sysm = tracking_system(cfg, ts)
    n = sysm.n_states
    Q1 = (cfg.q1 if q1 is None else q1) * np.eye(n)
    R = (cfg.r if r is None else r) * np.eye(2)
    if rules == "one":
        A_list, B_list = [sysm.A_bar[0]], [sysm.B_bar[0]]
    elif rules == "all":
        idx = [int(np.flatnonzero(ts.rules[:, 2] == g)[0]) for g in range(ts.theta_points.size)]
        A_list, B_list = [sysm.A_bar[i] for i in idx], [sysm.B_bar[i] for i in idx]
    else:
        raise ValueError(f"rules: must be 'one' or 'all', got {rules!r}")
    pairs = [(i, 0) for i in range(len(A_list))]
    res = design_step1(A_list, B_list, Q1, R, pairs, n_gains=1, lam=1.0, w_floor=w_floor, objective=objective,
                       solver=solver, strict=False, margin=0.0)
    modes = [[m for m in uncontrollable_modes(A, B) if m.modulus >= 1 - 1e-9] for A, B in zip(A_list, B_list)]
    return {"step1": res, "uncontrollable": modes, "n_states": n, "Q1": Q1, "R": R}


def as_stated_table(cases):
    """Step 1 (49) as printed for several cases, one row each (the notebook's table).

    Parameters
    ----------
    cases : sequence of (str, SectionV, str, float)
        ``(coefficients label, configuration, rules ("one" or "all"), lower bound on W1)``.

    Returns
    -------
    list of dict
        Per case: the solver attempts and accepted status, min eig and condition number of W1,
        the outcome of the independent check of (46), the uncontrollable modes with |z| >= 1,
        and the wall-clock time (``"time s"``; shown, never stored).
    """
    rows = []
    for name, cfg, rules, floor in cases:
        t0 = time.perf_counter()
        out = as_stated_step1(cfg, rules=rules, w_floor=floor)
        s1 = out["step1"]
        check = ("passed" if s1.ok else "FAILED") + (f", worst lambda_max = {s1.verification.worst_eig:.3g}"
                                                     if s1.verification else ", W1 singular: no P1")
        rows.append({
            "coefficients": name, "rules": rules, "W1 floor": floor,
            "attempts": "; ".join(f"{a.solver}: {a.status}" for a in s1.attempts),
            "accepted status": s1.status, "min eig W1": s1.min_eig_W1, "cond W1": s1.cond_W1, "(46) check": check,
            "uncontrollable |z|>=1 (z, dim)": "; ".join(f"{m.eigenvalue.real:.4g} (dim {m.deficiency})"
                                                        for m in out["uncontrollable"][0]),
            "time s": time.perf_counter() - t0,
        })
    return rows
