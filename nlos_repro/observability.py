"""Observability of the augmented systems: Lemma 1 (12)-(13) and Lemma 3 (27)-(31).

Both lemmas give sufficient rank conditions built from the blocks of (11) and (26). This
module evaluates each condition as printed, *and* the exact Popov-Belevitch-Hautus test
on the assembled pair (A_bar_i, C_bar_i) (rank [zI - A; C] = n for every eigenvalue z of
A), so a reader can see which condition fails and what it costs.

The decisive failure with the paper's coefficients: sum a_i = 1 gives A_s an eigenvalue
exactly at 1, the eigenvalue of the pose block I_3. At z = 1 the PBH matrix loses rank 2:
a constant bias s = -G (dx, dy) and a constant position offset (dx, dy) produce the same
TDOAs, for every rule. No filter gain can move that mode, so Theorem 1 with a weight on
these states is infeasible.

Ranks use the singular values with the tolerance ``tol * max(1, sigma_max)``
(default ``tol = 1e-9``, :data:`repro_core.linsys.RANK_TOL`), stated in every result. The
PBH tests themselves are :func:`repro_core.linsys.pbh_modes`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from repro_core import linsys
from repro_core.linsys import RANK_TOL, PBHMode

from .augmented import FilterSystem, TrackingSystem

__all__ = [
    "PBHMode",
    "pbh_modes",
    "unobservable_modes",
    "lemma1_table",
    "lemma3_table",
    "unobservable_direction",
    "margin_vs_scale",
    "RANK_TOL",
]


def pbh_modes(A, C, *, tol=RANK_TOL):
    """PBH test of (A, C) at every distinct eigenvalue of A.

    :func:`repro_core.linsys.pbh_modes` for observability.

    Parameters
    ----------
    A : array_like, shape (n, n)
    C : array_like, shape (p, n)
    tol : float, optional
        Relative rank tolerance.

    Returns
    -------
    list of repro_core.linsys.PBHMode
        One per distinct eigenvalue (eigenvalues closer than ``1e-7`` are merged).
    """
    return linsys.pbh_modes(A, C, kind="observability", tol=tol, cluster_atol=1e-7)


def unobservable_modes(A, C, *, tol=RANK_TOL):
    """Eigenvalues of A at which (A, C) fails the PBH test.

    Returns
    -------
    list of repro_core.linsys.PBHMode
        Empty when (A, C) is observable.
    """
    return linsys.unobservable_modes(A, C, tol=tol, cluster_atol=1e-7)


def unobservable_direction(A, C, z):
    """Right singular vector of [zI - A; C] for its smallest singular value.

    At an unobservable eigenvalue this is a state direction that produces no output:
    for (11) with sum a_i = 1 and z = 1, a constant bias plus a constant position offset.

    Returns
    -------
    vector : numpy.ndarray, shape (n,)
        Unit vector (sign fixed so that its largest entry is positive).
    sigma_min : float
        The smallest singular value.
    """
    A = np.asarray(A, dtype=float)
    M = np.vstack([z * np.eye(A.shape[0]) - A, np.asarray(C, dtype=float)])
    _, s, vh = np.linalg.svd(M)
    v = np.real_if_close(vh[-1].conj())
    v = v * np.sign(v[np.argmax(np.abs(v))])
    return v, float(s[-1])


def margin_vs_scale(cfg, scales, *, ts=None):
    """Smallest PBH singular value of (11) and (26) as the coefficients are scaled.

    Parameters
    ----------
    cfg : SectionV
        Base configuration; ``coefficient_scale`` is replaced by each entry of ``scales``.
    scales : array_like
        Values in (0, 1].
    ts : TSModel, optional
        Fuzzy model (it does not depend on the coefficients; built once when omitted).

    Returns
    -------
    dict
        ``{"(11) filter": array, "(26) tracking": array}`` of
        min over rules and eigenvalues of sigma_min[zI - A_bar_i; C_bar_i].
    """
    from dataclasses import replace

    from .augmented import filter_system, tracking_system
    from .fuzzy import build_ts_model

    ts = build_ts_model(cfg) if ts is None else ts
    out = {"(11) filter": [], "(26) tracking": []}
    for scale in np.asarray(scales, dtype=float):
        c = replace(cfg, coefficient_scale=float(scale))
        fs, tr = filter_system(c, ts), tracking_system(c, ts)
        firsts, _ = linsys.group_identical(ts.C_local)
        out["(11) filter"].append(min(m.sigma_min for k in firsts for m in pbh_modes(fs.A_bar, fs.C_bar[k])))
        out["(26) tracking"].append(min(m.sigma_min for k in range(ts.n_rules)
                                        for m in pbh_modes(tr.A_bar[k], tr.C_bar[k])))
    return {k: np.array(v) for k, v in out.items()}


def lemma1_table(system: FilterSystem, *, tol=RANK_TOL) -> pd.DataFrame:
    """Evaluate Lemma 1 (12)-(13) and the exact PBH test of (11) for every rule.

    Parameters
    ----------
    system : FilterSystem
        The augmented localization system (11).
    tol : float, optional
        Relative rank tolerance.

    Returns
    -------
    pandas.DataFrame
        One row per condition (rule-independent conditions once, rule-dependent ones
        aggregated over the rules): ``condition``, ``equation``, ``holds`` and ``detail``.
    """
    A_s, D_Ms = system.A_s, system.C_bar[0][:, system.bias_slice]
    n_s = A_s.shape[0]
    eig_s = linsys.distinct_eigenvalues(np.linalg.eigvals(A_s))
    rows = []
    ranks12 = [linsys.numerical_rank(np.vstack([np.zeros((3, 3)), C[:, system.pose_slice]]), tol)[0] for C in system.C_bar]
    rows.append(_row("rank [zI_3 - I_3; C_i] = 3 at z = 1, all rules", "(12)", min(ranks12) == 3,
                     f"min rank over {len(ranks12)} rules: {min(ranks12)}"))
    overlap = [z for z in eig_s if abs(z - 1.0) < 1e-7]
    rows.append(_row("eig(A_s) and eig(I_3) disjoint", "(13)", not overlap,
                     f"eigenvalues of A_s nearest 1: {_nearest_one(eig_s)}"))
    ranks13 = [linsys.numerical_rank(np.vstack([z * np.eye(n_s) - A_s, D_Ms]), tol)[0] for z in eig_s]
    rows.append(_row("rank [zI - A_s; D M_s^T] = 3(d+1) for z in eig(A_s)", "(13)", min(ranks13) == n_s,
                     f"min rank {min(ranks13)} of {n_s}"))
    rows.append(_pbh_row(system.A_bar[None], system.C_bar, tol, "(11) PBH"))
    return pd.DataFrame(rows)


def lemma3_table(system: TrackingSystem, *, tol=RANK_TOL) -> pd.DataFrame:
    """Evaluate Lemma 3 (27)-(31) and the exact PBH test of (26) for every rule.

    Condition (29) asks that the column spaces of [-B_i M_f^T; 0] and [zI_3 - I_3; C_i]
    intersect only in 0 for z in eig(A_f); it is tested as
    rank[both] = rank[first] + rank[second].

    Parameters
    ----------
    system : TrackingSystem
        The augmented tracking system (26).
    tol : float, optional
        Relative rank tolerance.

    Returns
    -------
    pandas.DataFrame
        Columns ``condition``, ``equation``, ``holds``, ``detail``.
    """
    A_f, M_f, A_s = system.A_f, system.M_f, system.A_s
    n_f, n_s = A_f.shape[0], A_s.shape[0]
    eig_f = linsys.distinct_eigenvalues(np.linalg.eigvals(A_f))
    eig_s = linsys.distinct_eigenvalues(np.linalg.eigvals(A_s))
    pose = system.pose_slice
    C_pose = system.C_bar[:, :, pose]
    D_Ms = system.C_bar[0][:, system.bias_slice]
    B_loc = system.A_bar[:, pose, system.actuator_slice] @ M_f  # B_i (since B_i M_f^T M_f = B_i)
    rows = []
    ranks27 = [linsys.numerical_rank(np.vstack([np.zeros((3, 3)), C]), tol)[0] for C in C_pose]
    rows.append(_row("rank [zI_3 - I_3; C_i] = 3 at z = 1, all rules", "(27)", min(ranks27) == 3,
                     f"min rank {min(ranks27)}"))
    for name, e1, e2 in (("eig(I_3), eig(A_f)", [1.0], eig_f), ("eig(A_f), eig(A_s)", eig_f, eig_s),
                         ("eig(I_3), eig(A_s)", [1.0], eig_s)):
        common = [z for z in e1 if np.min(np.abs(np.asarray(e2) - z)) < 1e-7]
        rows.append(_row(f"{name} disjoint", "(28)", not common,
                         "common: " + (", ".join(_fmt(z) for z in common) if common else "none")))
    ok29, worst29 = True, ""
    for Bi, C in zip(B_loc, C_pose):
        left = np.vstack([-Bi @ M_f.T, np.zeros((4, n_f))])
        for z in eig_f:
            right = np.vstack([z * np.eye(3) - np.eye(3), C])
            r_l, r_r = linsys.numerical_rank(left, tol)[0], linsys.numerical_rank(right, tol)[0]
            r_both = linsys.numerical_rank(np.hstack([left, right]), tol)[0]
            if r_both < r_l + r_r:
                ok29, worst29 = False, f"non-trivial intersection at z = {_fmt(z)}"
    rows.append(_row("col[-B_i M_f^T; 0] and col[zI_3 - I_3; C_i] meet only in 0, z in eig(A_f)",
                     "(29)", ok29, worst29 or "trivial for all rules and z"))
    ranks30 = [linsys.numerical_rank(np.vstack([z * np.eye(n_f) - A_f, -Bi @ M_f.T]), tol)[0] for Bi in B_loc for z in eig_f]
    rows.append(_row("rank [zI - A_f; -B_i M_f^T] = 2(d_f+1) for z in eig(A_f)", "(30)", min(ranks30) == n_f,
                     f"min rank {min(ranks30)} of {n_f}"))
    ranks31 = [linsys.numerical_rank(np.vstack([z * np.eye(n_s) - A_s, D_Ms]), tol)[0] for z in eig_s]
    rows.append(_row("rank [zI - A_s; D M_s^T] = 3(d+1) for z in eig(A_s)", "(31)", min(ranks31) == n_s,
                     f"min rank {min(ranks31)} of {n_s}"))
    rows.append(_pbh_row(system.A_bar, system.C_bar, tol, "(26) PBH"))
    return pd.DataFrame(rows)


# ----------------------------------------------------------------------------- helpers


def _fmt(z):
    z = complex(z)
    return f"{z.real:.6g}" if abs(z.imag) < 1e-12 else f"{z.real:.4g}{z.imag:+.4g}j"


def _nearest_one(eigs):
    dist = sorted(eigs, key=lambda z: abs(z - 1.0))
    return ", ".join(_fmt(z) for z in dist[:1]) + f" (|z - 1| = {abs(dist[0] - 1.0):.3g})"


def _row(condition, equation, holds, detail):
    return {"condition": condition, "equation": equation, "holds": bool(holds), "detail": detail}


def _pbh_row(As, Cs, tol, label):
    worst = None
    for k, C in enumerate(Cs):
        A = As[k if As.shape[0] > 1 else 0]
        for mode in unobservable_modes(A, C, tol=tol):
            if worst is None or mode.rank < worst[1].rank:
                worst = (k, mode)
    if worst is None:
        margins = [min(m.sigma_min for m in pbh_modes(As[k if As.shape[0] > 1 else 0], C, tol=tol))
                   for k, C in enumerate(Cs)]
        return _row("(A_bar_i, C_bar_i) observable, all rules (exact PBH test)", label, True,
                    f"smallest sigma_min of [zI - A; C] over rules and eigenvalues: {min(margins):.3g}")
    k, mode = worst
    return _row("(A_bar_i, C_bar_i) observable, all rules (exact PBH test)", label, False,
                f"rule {k + 1}: rank {mode.rank} of {mode.n} at z = {_fmt(mode.eigenvalue)} "
                f"(rank deficiency {mode.n - mode.rank})")
