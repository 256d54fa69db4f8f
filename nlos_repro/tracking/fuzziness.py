"""How fuzzy the tracking controller is, and how much (49) leaves open.

:func:`gain_spread` measures how different the rule gains and the memberships are along a run;
:func:`step1_rule_gains` solves Step 1 (49) with one gain per controller rule;
:func:`step1_gain_freedom` measures how different the rule gains of valid (49) points may be.
"""

from __future__ import annotations

import numpy as np

from repro_core.config import require_generator

from ..lmi.theorem2 import design_step1
from .design import TrackingController
from .observer import controller_rules
from .settings import TrackingDesign

__all__ = ["gain_spread", "step1_rule_gains", "step1_gain_freedom"]


def step1_rule_gains(design: TrackingDesign, *, solver=None):
    """Step 1 (49) on the controller rules with one gain per rule (no common-gain restriction).

    The evidence for :attr:`TrackingDesign.common_gain`: Step 1 depends only on the error model
    (A_k, B_k, Q1, R), so this is the Step 1 of any design with these rules; if its rule gains
    come out equal, a common gain loses nothing.

    Returns
    -------
    Step1Result
        ``K`` one gain per controller rule, ``min_eig_W1``.
    """
    _, A_e, B_e = controller_rules(design)
    Kc = A_e.shape[0]
    return design_step1(list(A_e), list(B_e), design.q1 * np.eye(3), design.r * np.eye(2),
                        [(k, l) for k in range(Kc) for l in range(Kc)], n_gains=Kc, lam=design.step1_decay,
                        objective="max_min_eig", solver=solver, strict=True, rtol=design.verify_rtol)


def step1_gain_freedom(design: TrackingDesign, rng: np.random.Generator, *, fraction=0.9, n_directions=4,
                       solver=None) -> dict:
    """How different the rule gains of valid Step 1 (49) points may be: the fuzziness (49) leaves open.

    With every pair (k, l) of (49) imposed, each K_l must satisfy the block of every model k, so
    (49) by itself never asks the gains to differ; which point a solver returns is set by the
    objective. This measures the freedom: over the points of (49) (one gain per rule) with
    ``lambda_min(W1) >= fraction`` times the optimum of :func:`step1_rule_gains`, it maximizes
    random linear functionals of ``Y_1 - Y_2`` (``n_directions`` of them) and reports the spread
    max ||K_k - K_l|| / max ||K_k|| of each point found (every point checked on (46)).

    Returns
    -------
    dict
        ``optimum_min_eig_W1``, ``fraction``, ``spreads`` (one per direction), ``max_spread``,
        ``optimum_spread`` (the spread at the max-min-eig optimum).
    """
    require_generator(rng)
    if not (0 < fraction < 1):
        raise ValueError(f"fraction: must lie in (0, 1), got {fraction!r}")
    if int(n_directions) != n_directions or n_directions < 1:
        raise ValueError(f"n_directions: must be a positive integer, got {n_directions!r}")
    _, A_e, B_e = controller_rules(design)
    Kc = A_e.shape[0]
    if Kc < 2:
        raise ValueError("design: needs at least two controller rules to compare gains")
    best = step1_rule_gains(design, solver=solver)
    pairs = [(k, l) for k in range(Kc) for l in range(Kc)]

    def spread(K):
        ref = max(np.linalg.norm(k, 2) for k in K)
        return max(np.linalg.norm(a - b, 2) for a in K for b in K) / ref

    out = []
    for _ in range(int(n_directions)):
        D = np.zeros((Kc, 2, 3))
        d = rng.standard_normal((2, 3))
        D[0], D[1] = d, -d
        res = design_step1(list(A_e), list(B_e), design.q1 * np.eye(3), design.r * np.eye(2), pairs, n_gains=Kc,
                           lam=design.step1_decay, objective="direction", direction=D,
                           t_min=fraction * best.min_eig_W1, solver=solver, strict=True, rtol=design.verify_rtol)
        out.append(float(spread(res.K)))
    return {"optimum_min_eig_W1": float(best.min_eig_W1), "fraction": float(fraction), "spreads": out,
            "max_spread": float(max(out)), "optimum_spread": float(spread(best.K))}


def gain_spread(ctrl: TrackingController, beta=None, *, K=None) -> dict:
    """How fuzzy the controller and the observer are: spread of the rule gains and of the memberships.

    Parameters
    ----------
    ctrl : TrackingController
    beta : array_like (T, K), optional
        Controller memberships along a run (e.g. ``reference_plan(cfg, design).beta``).
    K : array_like (K, 2, 3), optional
        Rule gains to measure instead of ``ctrl.K`` (e.g. those of :func:`step1_rule_gains`
        when ``ctrl`` was designed with a common gain).

    Returns
    -------
    dict
        ``controller_gain_spread`` = max_{k,l} ||K_k - K_l||_2 / max_k ||K_k||_2;
        ``observer_gain_spread`` the same over the heading groups' L_g; with ``beta``:
        ``membership_min``, ``membership_max`` (per rule), ``membership_spread`` (largest
        max - min over rules) and ``effective_gain_spread`` = max_{t,t'} ||K(t) - K(t')|| /
        max_k ||K_k|| with K(t) = sum_l beta_l(t) K_l.
    """
    def spread(G):
        G = np.asarray(G, float)
        ref = max(np.linalg.norm(g, 2) for g in G)
        return max(np.linalg.norm(a - b, 2) for a in G for b in G) / ref

    obs = ctrl.observer
    Ks = ctrl.K if K is None else np.asarray(K, float)
    if Ks.shape != ctrl.K.shape:
        raise ValueError(f"K: expected shape {ctrl.K.shape}, got {Ks.shape}")
    groups = [int(np.flatnonzero(obs.gain_group == g)[0]) for g in range(obs.n_groups)]
    out = {"controller_gain_spread": float(spread(Ks)), "observer_gain_spread": float(spread(ctrl.L[groups])),
           "n_controller_rules": int(Ks.shape[0]), "n_observer_gains": len(groups),
           "controller_gain_norm": float(max(np.linalg.norm(k, 2) for k in Ks))}
    if beta is not None:
        beta = np.asarray(beta, float)
        Kt = np.einsum("tk,kmn->tmn", beta, Ks)
        diff = np.linalg.norm(Kt[:, None] - Kt[None, :], 2, axis=(-2, -1))
        out.update({"membership_min": beta.min(axis=0), "membership_max": beta.max(axis=0),
                    "membership_spread": float((beta.max(axis=0) - beta.min(axis=0)).max()),
                    "effective_gain_spread": float(diff.max() / out["controller_gain_norm"])})
    return out
