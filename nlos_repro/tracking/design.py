"""Two-step design of Theorem 2 for the variant and its check of (43).

:class:`TrackingController` holds the gains K_l (Step 1, (49)), the observer gains L_i
(Step 2, (53)-(55) or (43) in Schur form), P_bar = diag(P1, P2, P3) of (44) and rho;
:func:`closed_loop_combinations` assembles the closed loop (41) for every (controller
pair, observer pair); :func:`design_tracking` runs both steps and :func:`verify_design`
checks (43) on every combination with :func:`nlos_repro.lmi.theorem2.verify_theorem2`.
:meth:`TrackingController.certificate` gives (43) as plain matrices (P, rho, per block A, H,
W = Q_bar + F^T R F) for a check with numpy alone; :func:`operating_range_check` checks (43)
with the designed P, K, L at the exact linearization between and beyond the rule points (a
diagnostic); :func:`gain_spread` measures how different the rule gains and memberships are, and
(:mod:`~nlos_repro.tracking.fuzziness`: how fuzzy the controller is); :func:`step2_inputs` gives Step 2's inputs
exactly as the design passes them (for the as-stated diagnostics).
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass, field

import numpy as np

from repro_core.linsys import VerificationReport, block_report, group_identical, hinf_norm_squared, symmetrize

from ..config import SectionV
from ..fuzzy import TSModel, build_ts_model, sector_heading_model
from ..lmi.step2_joint import design_step2_joint
from ..lmi.theorem2 import (ClosedLoop, Step1Result, Step2Result, design_step1, design_step2, theorem2_block,
                            verify_theorem2)
from ..lmi.verify import LMIVerificationError
from ..model import input_matrix
from .error_model import (coupling_matrix, disturbance_matrix, linear_error_model, vertex_coupling_matrix,
                          vertex_disturbance_matrix)
from .observer import ObserverSystem, controller_memberships, controller_rules, controller_vertices, observer_system
from .settings import TrackingDesign

__all__ = [
    "TrackingController",
    "OperatingRangeCheck",
    "closed_loop_combinations",
    "operating_range_check",
    "design_tracking",
    "verify_design",
    "frozen_loop_hinf_norms",
    "loop_matrices",
    "step2_inputs",
    "check_certificate_blocks",
]


@dataclass(frozen=True)
class TrackingController:
    """Result of :func:`design_tracking`: gains, Lyapunov matrices, rho and the check of (43)."""

    design: TrackingDesign
    observer: ObserverSystem = field(repr=False)
    ts: TSModel = field(repr=False)
    rule_points: np.ndarray = field(repr=False)
    A_e: np.ndarray = field(repr=False)
    B_e: np.ndarray = field(repr=False)
    K: np.ndarray = field(repr=False)          # (Kc, 2, 3)
    L: np.ndarray = field(repr=False)          # (J, n, 4), L_i = L_{group(i)}
    P1: np.ndarray = field(repr=False)
    P2: np.ndarray = field(repr=False)
    P3: np.ndarray = field(repr=False)
    Q1: np.ndarray = field(repr=False)
    Q2: np.ndarray = field(repr=False)
    R: np.ndarray = field(repr=False)
    A_r: np.ndarray = field(repr=False)
    B_r: np.ndarray = field(repr=False)
    rho: float = float("nan")
    step1: Step1Result = field(repr=False, default=None)
    step2: Step2Result = field(repr=False, default=None)
    verification: VerificationReport = field(repr=False, default=None)
    design_time: float = 0.0
    verify_time: float = 0.0
    design_cpu: float = 0.0    # CPU seconds of the design, this process and the solver's subprocesses

    @property
    def P_bar(self) -> np.ndarray:
        """diag(P1, P2, P3) of (44)."""
        n = self.P1.shape[0] + self.P2.shape[0] + self.P3.shape[0]
        out = np.zeros((n, n))
        a, b = self.P1.shape[0], self.P1.shape[0] + self.P2.shape[0]
        out[:a, :a], out[a:b, a:b], out[b:, b:] = self.P1, self.P2, self.P3
        return out

    @property
    def Q_bar(self) -> np.ndarray:
        """diag(Q1, 0, Q2) on the closed-loop state [e; X_r; e_bar] (the role of (38))."""
        n1, n2 = self.Q1.shape[0], self.Q2.shape[0]
        out = np.zeros((n1 + 3 + n2, n1 + 3 + n2))
        out[:n1, :n1] = self.Q1
        out[n1 + 3:, n1 + 3:] = self.Q2
        return out

    def summary(self) -> dict:
        """The design in words and numbers, for a notebook table (wall-clock times included)."""
        return {"rho*": self.rho, "Step 1 solver": f"{self.step1.solver} ({self.step1.status})",
                "Step 1 check of (46)": self.step1.verification.message,
                "min eig W1 / cond W1": f"{self.step1.min_eig_W1:.4g} / {self.step1.cond_W1:.4g}",
                "Step 2 solver": f"{self.step2.solver} ({self.step2.status}), {self.step2.n_lmis} LMI blocks",
                "check of (43)": self.verification.message,
                "design time s": self.design_time, "verification time s": self.verify_time}

    def certificate(self, grid=None) -> dict:
        """(43) as plain matrices, checkable with numpy alone (``theorem2.json`` key ``certificate``).

        With ``grid`` (a dict of ``headings`` (rad), ``turns``, ``speeds``) the certificate also
        carries ``grid_blocks``: at every grid point the closed loop at the exact linearization
        (:func:`loop_matrices`) for the output rule with the largest relative eigenvalue, as
        ``{theta_deg, turn, speed, output_rule, A, H, W}`` -- a sample of the operating range on
        which anyone can check whether the certificate covers it.

        For every distinct rule combination of :func:`closed_loop_combinations` (``all_pairs=False``)
        the closed-loop matrix ``A``, the disturbance input ``H`` and the state weight
        ``W = Q_bar + F^T R F`` (the K^T R K term included), so that (43) reads::

            [[A^T P A - P + W, A^T P H], [H^T P A, H^T P H - rho I]] <= 0

        with ``P = P_bar = diag(P1, P2, P3)``. A block passes if its largest eigenvalue is
        ``<= rtol * max(1, ||block||_2)``. ``represents`` lists, per block, every
        (k, l, i, j) of the K^2 J^2 combinations whose matrices are identical to it.
        """
        loops = closed_loop_combinations(self, all_pairs=False)
        obs = self.observer
        rep_of = {}
        for b, lp in enumerate(loops):
            k, l, i, j = lp.label
            rep_of[(k, l, int(obs.gain_group[i]), obs.A[i].tobytes(), obs.C[j].tobytes())] = b
        represents = [[] for _ in loops]
        J, Kc = obs.A.shape[0], self.K.shape[0]
        common = self.design.uses_common_gain
        for k in range(Kc):
            for l in range(Kc):
                for i in range(J):
                    for j in range(J):
                        key = (k, 0 if common else l, int(obs.gain_group[i]), obs.A[i].tobytes(), obs.C[j].tobytes())
                        represents[rep_of[key]].append([k, l, i, j])
        return {
            "P": self.P_bar, "rho": self.rho, "rtol": self.design.verify_rtol,
            "inequality": "[[A^T P A - P + W, A^T P H], [H^T P A, H^T P H - rho I]] <= 0, i.e. lambda_max <= "
                          "rtol * max(1, ||block||_2)",
            "state": ["e (3)", "X_r (3)", f"e_bar ({obs.n_states})"],
            "disturbance": [f"v_bar ({obs.H.shape[1]})", "r (3)"],
            "pair_order": "[k, l, i, j]: controller rules (k: model, l: gain), observer rules (i: model and gain, "
                          "j: output), 0-based",
            "construction": self.design.construction, "common_gain": self.design.uses_common_gain,
            "n_combinations": Kc * Kc * J * J,
            "blocks": [{"pair": list(lp.label), "A": lp.A, "H": lp.H, "W": self.Q_bar + lp.F.T @ self.R @ lp.F,
                        "represents": represents[b]} for b, lp in enumerate(loops)],
            **({} if grid is None else {"grid_blocks": _grid_blocks(self, **grid)}),
        }

    def to_payload(self) -> dict:
        """Everything needed to re-check (43) outside the package, for ``theorem2.json``
        (schema in ``report/README.md``; no wall-clock times)."""
        obs = self.observer
        return {
            "rho": self.rho,
            "A_bar": obs.A, "B_bar": obs.B, "C_bar": obs.C, "c_offset": obs.c_offset, "H_bar": obs.H, "N_bar": obs.N,
            "error_model": {"rule_points": self.rule_points, "A": self.A_e, "B": self.B_e,
                            "premises": ["dd_r (m/step)", "dth_r (rad/step)"]},
            "K": self.K, "L": self.L, "A_r_bar": self.A_r, "B_r_bar": self.B_r,
            "P1": self.P1, "P2": self.P2, "P3": self.P3, "Q1": self.Q1, "Q2": self.Q2, "R": self.R,
            "closed_loop_state": ["e (3)", "X_r (3)", "e_bar (23)"], "closed_loop_disturbance": ["v_bar (12)", "r (3)"],
            "pairs": {"controller": "all (k, l)", "observer": "all (i, j)", "n_blocks": self.verification.n_blocks,
                      "observer_gain_groups": obs.gain_group},
            "solver": {"step1": self.step1.solver, "step1_status": self.step1.status, "step2": self.step2.solver,
                       "step2_status": self.step2.status, "step2_method": self.design.step2_method},
            "verification": self.verification.as_dict(),
            "step1_verification": self.step1.verification.as_dict(),
        }


def closed_loop_combinations(ctrl: "TrackingController | dict", *, all_pairs=True):
    """Matrices of (41) for every (controller pair (k, l), observer pair (i, j)).

    Parameters
    ----------
    ctrl : TrackingController
    all_pairs : bool
        True: every one of K^2 x J^2 combinations (the check of (43)); False: only the
        distinct ones (observer pairs reduced to (heading group of i, output of j)). With a
        common gain (``design.uses_common_gain``) the pairs (k, l) are identical to (k, 0) and
        only l = 0 is assembled.

    Returns
    -------
    list of ClosedLoop
        State [e (3); X_r (3); e_bar (n)], disturbance [v_bar (nv); r (3)]; labels
        (k, l, i, j) with 0-based rule numbers.
    """
    obs, ts = ctrl.observer, ctrl.ts
    A_e, B_e, K, L = ctrl.A_e, ctrl.B_e, ctrl.K, ctrl.L
    Kc = A_e.shape[0]
    J, n = obs.A.shape[0], obs.n_states
    nv = obs.H.shape[1]
    A_r, B_r = ctrl.A_r, ctrl.B_r
    v0 = 5 if obs.smoothing else 0
    if all_pairs:
        obs_pairs = [(i, j) for i in range(J) for j in range(J)]
    else:
        seen, obs_pairs = set(), []
        for i in range(J):
            for j in range(J):
                key = (int(obs.gain_group[i]), obs.A[i].tobytes(), obs.C[j].tobytes())
                if key not in seen:
                    seen.add(key)
                    obs_pairs.append((i, j))
    hv = ts.heading_cos_sin[obs.gain_group]          # (c, s) each rule's heading stands for
    cv = controller_vertices(ctrl.design)            # (dd, c, s) each controller rule stands for
    gains = [0] if ctrl.design.uses_common_gain else range(Kc)
    out = []
    cache = {}
    for i, j in obs_pairs:
        Ao = obs.A[i] - L[i] @ obs.C[j]
        H3 = obs.H - L[i] @ obs.N
        for k in range(Kc):
            Hv = vertex_disturbance_matrix(*hv[i], *cv[k, 1:])
            for l in gains:
                key = (i, k, l)
                if key not in cache:
                    Gam = np.zeros((3, n))
                    Gam[:, obs.pose_slice] = vertex_coupling_matrix(*hv[i])
                    Sig = np.zeros((2, n))
                    if obs.smoothing and ctrl.design.cancel_actuator_bias:
                        Sig[:, :2] = np.eye(2)
                    cache[key] = (A_e[k] + B_e[k] @ K[l], B_e[k] @ (K[l] @ Gam + Sig), K[l] @ Gam)
                A11, A13, F3 = cache[key]
                A = np.zeros((6 + n, 6 + n))
                A[:3, :3] = A11
                A[:3, 6:] = A13
                A[3:6, 3:6] = A_r
                A[6:, 6:] = Ao
                H = np.zeros((6 + n, nv + 3))
                H[:3, v0 : v0 + 3] = Hv
                H[3:6, nv:] = B_r
                H[6:, :nv] = H3
                F = np.zeros((2, 6 + n))
                F[:, :3] = K[l]
                F[:, 6:] = F3
                out.append(ClosedLoop(A, H, F, (k, l, i, j)))
    return out


def design_tracking(cfg: SectionV, design: TrackingDesign | None = None, *, ts: TSModel | None = None,
                    smoothing=True, solver=None, verify=True) -> TrackingController:
    """Two-step design of the variant (Step 1 (49) on the error model, Step 2 (53)-(55)).

    With ``design.step2_p1 == "free"`` Step 2 treats P1 as an unknown too
    (:func:`nlos_repro.lmi.step2_joint.design_step2_joint`); the gains K stay Step 1's.

    Parameters
    ----------
    cfg : SectionV
    design : TrackingDesign, optional
    ts : TSModel, optional
    smoothing : bool
        With the smoothing models (observer on (26)); False for the Fig. 7 comparison.
    solver : str or sequence, optional
    verify : bool
        Check (43) on every combination and raise LMIVerificationError if it fails.

    Returns
    -------
    TrackingController
    """
    design = TrackingDesign() if design is None else design
    ts = _design_ts(cfg, design, ts)
    t0, c0 = time.perf_counter(), _cpu_seconds()
    prob = _step2_problem(cfg, design, ts, smoothing, solver)
    proto, ctrl_list, obs_list, obs = prob["proto"], prob["ctrl"], prob["obs"], prob["observer"]
    s1, Q1, Q2, R, A_r, B_r = proto.step1, proto.Q1, proto.Q2, proto.R, proto.A_r, proto.B_r

    def accept(L_list, P2, P3, rho):
        Lr = np.stack([L_list[g] for g in obs.gain_group])
        rep = verify_design(dataclasses.replace(proto, L=Lr, P2=P2, P3=P3, rho=rho), all_pairs=False)
        return rep.passed, rep.message, rep

    if design.step2_p1 == "free":
        def accept_joint(P1, L_list, P2, P3, rho):
            Lr = np.stack([L_list[g] for g in obs.gain_group])
            rep = verify_design(dataclasses.replace(proto, P1=P1, L=Lr, P2=P2, P3=P3, rho=rho), all_pairs=False)
            return rep.passed, rep.message, rep
        s2 = design_step2_joint(ctrl_list, obs_list, Q1, Q2, R, A_r, B_r, n_obs_gains=obs.n_groups, accept=accept_joint
                                if verify else None, solver=design.step2_solver if solver is None else solver)
        P1 = s2.P1
    else:
        s2 = design_step2(ctrl_list, obs_list, s1.P1, Q1, Q2, R, A_r, B_r, method=design.step2_method,
                          n_obs_gains=obs.n_groups, solver=design.step2_solver if solver is None else solver,
                          accept=accept if verify else None)
        P1 = s1.P1
    L = np.stack([s2.L[g] for g in obs.gain_group])
    t_design = time.perf_counter() - t0
    ctrl = dataclasses.replace(proto, P1=P1, L=L, P2=s2.P2, P3=s2.P3, rho=s2.rho, step2=s2, design_time=t_design,
                               design_cpu=_cpu_seconds() - c0)
    if verify:
        t1 = time.perf_counter()
        rep = verify_design(ctrl)
        ctrl = dataclasses.replace(ctrl, verification=rep, verify_time=time.perf_counter() - t1)
        if not rep.passed:
            raise LMIVerificationError(f"Theorem 2 check (43) failed for the designed gains: {rep.message}",
                                       report=rep)
    return ctrl


def step2_inputs(cfg: SectionV, design: TrackingDesign | None = None, *, ts: TSModel | None = None, smoothing=True,
                 solver=None) -> dict:
    """Step 1 solved and the inputs of Step 2 exactly as :func:`design_tracking` passes them.

    Returns
    -------
    dict
        ``ctrl``, ``obs`` (the combinations of :func:`nlos_repro.lmi.theorem2.design_step2`), ``P1``,
        ``Q1``, ``Q2``, ``R``, ``A_r``, ``B_r``, ``n_obs_gains`` and ``step1`` (the Step1Result).
    """
    design = TrackingDesign() if design is None else design
    ts = _design_ts(cfg, design, ts)
    prob = _step2_problem(cfg, design, ts, smoothing, solver)
    p = prob["proto"]
    return {"ctrl": prob["ctrl"], "obs": prob["obs"], "P1": p.P1, "Q1": p.Q1, "Q2": p.Q2, "R": p.R, "A_r": p.A_r,
            "B_r": p.B_r, "n_obs_gains": prob["observer"].n_groups, "step1": p.step1}


def _design_ts(cfg, design, ts):
    if not isinstance(design, TrackingDesign):
        raise TypeError(f"design: expected a TrackingDesign, got {type(design).__name__}")
    if ts is None:
        if design.construction == "sector" and len(cfg.theta_points_deg) != design.heading_vertices:
            k = design.heading_vertices
            cfg = dataclasses.replace(cfg, theta_points_deg=tuple(90.0 + 360.0 * i / k for i in range(k)))
        ts = build_ts_model(cfg)
    if design.construction == "sector" and ts.heading_vertices is None:
        ts = sector_heading_model(ts)
    if design.construction == "sector" and ts.heading_vertices.shape[0] != design.heading_vertices:
        raise ValueError(f"ts: has {ts.heading_vertices.shape[0]} heading vertices, design.heading_vertices = "
                         f"{design.heading_vertices}")
    elif design.construction == "interpolation" and ts.heading_vertices is not None:
        raise ValueError("ts: has sector heading vertices, but design.construction is 'interpolation'")
    return ts


def _step2_problem(cfg, design, ts, smoothing, solver):
    """Step 1, and the controller/observer combinations of Step 2 (shared by the design and as_stated)."""
    obs = observer_system(cfg, ts, smoothing=smoothing)
    pts, A_e, B_e = controller_rules(design)
    Kc = len(pts)
    Q1 = design.q1 * np.eye(3)
    Q2 = design.q2 * np.eye(obs.n_states)
    R = design.r * np.eye(2)
    A_r = design.a_r * np.eye(3)
    B_r = np.eye(3) - A_r
    common = design.uses_common_gain
    pairs = [(k, 0) for k in range(Kc)] if common else [(k, l) for k in range(Kc) for l in range(Kc)]
    s1 = design_step1(list(A_e), list(B_e), Q1, R, pairs, n_gains=1 if common else Kc, lam=design.step1_decay,
                      objective="max_min_eig", solver=solver, strict=True, rtol=design.verify_rtol)
    K = np.repeat(np.stack(s1.K), Kc, axis=0) if common else np.stack(s1.K)
    # controller-side pieces per (k, l, heading group g); observer pieces per distinct (g, C_j)
    hv = ts.heading_cos_sin
    cv = controller_vertices(design)
    n = obs.n_states
    v0 = 5 if obs.smoothing else 0
    nv = obs.H.shape[1]
    ctrl_list = []
    for g in range(obs.n_groups):
        Gam = np.zeros((3, n))
        Gam[:, obs.pose_slice] = vertex_coupling_matrix(*hv[g])
        Sig = np.zeros((2, n))
        if obs.smoothing and design.cancel_actuator_bias:
            Sig[:, :2] = np.eye(2)
        for k in range(Kc):
            H1 = np.zeros((3, nv))
            H1[:, v0 : v0 + 3] = vertex_disturbance_matrix(*hv[g], *cv[k, 1:])
            for l in ([0] if common else range(Kc)):
                ctrl_list.append({"A11": A_e[k] + B_e[k] @ K[l], "A13": B_e[k] @ (K[l] @ Gam + Sig), "H1": H1,
                                  "F1": K[l], "F3": K[l] @ Gam, "g": g})
    obs_list, seen = [], set()
    for i in range(obs.A.shape[0]):
        for j in range(obs.A.shape[0]):
            g = int(obs.gain_group[i])
            key = (g, obs.A[i].tobytes(), obs.C[j].tobytes())
            if key in seen:
                continue
            seen.add(key)
            obs_list.append({"A": obs.A[i], "C": obs.C[j], "H": obs.H, "N": obs.N, "g": g})
    proto = TrackingController(design, obs, ts, pts, A_e, B_e, K, np.zeros((obs.A.shape[0], n, 4)), s1.P1,
                               np.eye(3), np.eye(n), Q1, Q2, R, A_r, B_r, 1.0, s1, None, None, 0.0, 0.0)
    return {"proto": proto, "ctrl": ctrl_list, "obs": obs_list, "observer": obs}


def frozen_loop_hinf_norms(ctrl: TrackingController, loops=None) -> dict:
    """Squared H-infinity norm of every distinct frozen rule combination of (41), by python-control.

    The performance output is ``[Q_bar^(1/2) xi; R^(1/2) u]`` with ``u = F xi``, so each norm is
    the energy gain that (43) bounds by rho; an independent check of the certificate at its
    vertices (not between them).

    Returns
    -------
    dict
        ``{label (k, l, i, j): squared norm}``.
    """
    loops = closed_loop_combinations(ctrl, all_pairs=False) if loops is None else loops
    w, V = np.linalg.eigh(ctrl.Q_bar)
    Qh = (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T
    r, U = np.linalg.eigh(ctrl.R)
    Rh = (U * np.sqrt(r)) @ U.T
    return {lp.label: hinf_norm_squared(lp.A, lp.H, np.vstack([Qh, Rh @ lp.F])) for lp in loops}


def verify_design(ctrl: TrackingController, *, K=None, L=None, rho=None, P=None,
                  all_pairs=True) -> VerificationReport:
    """Check (43) with P_bar = diag(P1, P2, P3) on every (controller pair, observer pair).

    ``K``, ``L``, ``rho``, ``P`` (tuple (P1, P2, P3)) override the designed values (to test
    that perturbed designs are rejected). ``all_pairs=False`` checks only the distinct
    combinations (see :func:`closed_loop_combinations`).

    Returns
    -------
    repro_core.linsys.VerificationReport
        Labels (k, l, i, j) of the blocks.
    """
    c = ctrl
    if K is not None or L is not None:
        c = dataclasses.replace(ctrl, K=ctrl.K if K is None else np.asarray(K, float), L=ctrl.L if L is None else np.asarray(L, float))
    loops = closed_loop_combinations(c, all_pairs=all_pairs)
    Ps = (c.P1, c.P2, c.P3) if P is None else P
    # identical combinations (the same A, H, F bytes) give identical blocks: eigenvalues once per distinct one
    first, index = {}, []
    for b, lp in enumerate(loops):
        index.append(first.setdefault(lp.A.tobytes() + lp.H.tobytes() + lp.F.tobytes(), b))
    uniq = sorted(set(index))
    rep = verify_theorem2([loops[b] for b in uniq], Ps, c.Q_bar, c.R, c.rho if rho is None else rho,
                          rtol=c.design.verify_rtol)
    if len(uniq) == len(loops):
        return rep
    pos = {b: u for u, b in enumerate(uniq)}
    lam = np.asarray(rep.block_max_eig, float).ravel()[[pos[b] for b in index]]
    return dataclasses.replace(rep, n_blocks=len(loops), block_max_eig=lam, worst_index=uniq[rep.worst_index],
                               message=rep.message.replace(f"{len(uniq)} blocks of", f"{len(loops)} blocks "
                                                           f"({len(uniq)} distinct) of", 1))


# ----------------------------------------------------------------------------- beyond the rule points


@dataclass(frozen=True)
class OperatingRangeCheck:
    """(43) with the designed P_bar, K, L at the exact linearization on a grid of operating points.

    Attributes
    ----------
    headings : (nh,) rad           true headings theta
    turns : (nt,) rad/step         reference turns dth_r
    speeds : (ns,) m/step          reference step lengths dd_r
    rel : (nh, nt, ns)             worst lambda_max / max(1, ||block||) over the position rules C_j
    lam : (nh, nt, ns)             lambda_max of that worst block
    report : VerificationReport    over every block; labels (heading deg, turn, speed, j)
    rule_points_rel : float        the same check at the rule points only (must pass: a self-test);
                                   nan for the sector construction (its vertices are not operating points)
    """

    headings: np.ndarray
    turns: np.ndarray
    speeds: np.ndarray
    rel: np.ndarray
    lam: np.ndarray
    report: VerificationReport = field(repr=False)
    rule_points_rel: float = float("nan")

    @property
    def covered(self) -> bool:
        """True when (43) holds at every grid point."""
        return bool(self.report.passed)

    def table(self) -> list[dict]:
        """One row per (turn, speed): worst relative violation, where, and the share of headings that pass."""
        rows = []
        rtol = self.report.rtol
        for a, w in enumerate(self.turns):
            for b, d in enumerate(self.speeds):
                r = self.rel[:, a, b]
                h = int(np.argmax(r))
                rows.append({"turn dth_r (rad/step)": float(w), "speed dd_r (m/step)": float(d),
                             "worst lambda_max / max(1, ||block||)": float(r[h]),
                             "its lambda_max": float(self.lam[h, a, b]),
                             "at heading (deg)": float(np.rad2deg(self.headings[h])),
                             "headings passing": f"{int(np.sum(r <= rtol))}/{r.size}"})
        return rows

    def as_dict(self) -> dict:
        """Plain dict for results files."""
        return {"headings_deg": np.rad2deg(self.headings), "turns": self.turns, "speeds": self.speeds,
                "worst_rel": self.rel, "worst_lambda_max": self.lam, "covered": self.covered,
                "rule_points_rel": None if np.isnan(self.rule_points_rel) else self.rule_points_rel,
                "report": self.report.as_dict()}


def loop_matrices(ctrl: TrackingController, theta, dth_r, dd_r, C, *, model="exact") -> ClosedLoop:
    """Closed loop (41) at one operating point, with the gains the loop actually uses there.

    Parameters
    ----------
    ctrl : TrackingController
    theta : float
        True heading (rad).
    dth_r, dd_r : float
        Reference turn (rad/step) and step length (m/step).
    C : array_like, shape (4, n)
        Output matrix of the observer's error dynamics (a position rule C_j, or their
        membership-weighted sum at a position).
    model : {"exact", "fuzzy"}
        "exact": A(dd_r, dth_r), B(dd_r, dth_r), H_v(theta, dth_r), G(theta) and B(theta) in
        the observer matrix at the point; "fuzzy": every matrix interpolated with the
        memberships as the T-S model does, which the rule blocks of (43) cover by convexity.
        Both use the controller gain sum_l beta_l(dd_r, dth_r) K_l and the observer gain
        sum_g mu_g(theta) L_g. Neither is the loop the simulation runs (the observer runs
        B_TS = sum_i alpha_i B_i, not B(theta), on the TDOA output with premises at its estimate):
        that is :func:`nlos_repro.tracking.running_loop.running_loop_matrices`.

    Returns
    -------
    ClosedLoop
        State [e; X_r; e_bar], disturbance [v_bar; r], feedback row F (u_fb = F xi).
    """
    if model not in ("exact", "fuzzy"):
        raise ValueError(f"model: must be 'exact' or 'fuzzy', got {model!r}")
    obs, design = ctrl.observer, ctrl.design
    n = obs.n_states
    C = np.asarray(C, float)
    if C.shape != (obs.C.shape[1], n):
        raise ValueError(f"C: expected shape {(obs.C.shape[1], n)}, got {C.shape}")
    nv = obs.H.shape[1]
    v0 = 5 if obs.smoothing else 0
    beta = controller_memberships(design, dd_r, dth_r)
    Kb = np.einsum("k,kmn->mn", beta, ctrl.K)
    groups = [int(np.flatnonzero(obs.gain_group == g)[0]) for g in range(obs.n_groups)]
    hv = ctrl.ts.heading_cos_sin
    cv = controller_vertices(design)
    mu = ctrl.ts.heading_memberships(np.array([theta]))[0]
    if model == "exact":
        A_e, B_e = linear_error_model(dd_r, dth_r)
        G = coupling_matrix(theta)
        Hv = disturbance_matrix(theta, dth_r)
        B_th = input_matrix(theta)
    else:  # the T-S interpolation of every matrix, which the rule blocks cover by convexity
        A_e, B_e = np.einsum("k,kij->ij", beta, ctrl.A_e), np.einsum("k,kij->ij", beta, ctrl.B_e)
        G = sum(m * vertex_coupling_matrix(*h) for m, h in zip(mu, hv))
        Hv = sum(m * b * vertex_disturbance_matrix(*h, *c[1:]) for m, h in zip(mu, hv) for b, c in zip(beta, cv))
        B_th = np.einsum("g,gij->ij", mu, ctrl.ts.B_local[groups])
    Gam = np.zeros((3, n))
    Gam[:, obs.pose_slice] = G
    Sig = np.zeros((2, n))
    if obs.smoothing and design.cancel_actuator_bias:
        Sig[:, :2] = np.eye(2)
    A_o0 = obs.A[0].copy()
    if obs.smoothing:
        A_o0[obs.pose_slice, : obs.n_f] = B_th @ obs.H[: obs.n_f, :2].T  # B(theta) M_f^T
    L_th = np.einsum("g,gij->ij", mu, ctrl.L[groups])
    A = np.zeros((6 + n, 6 + n))
    A[:3, :3] = A_e + B_e @ Kb
    A[:3, 6:] = B_e @ (Kb @ Gam + Sig)
    A[3:6, 3:6] = ctrl.A_r
    A[6:, 6:] = A_o0 - L_th @ C
    H = np.zeros((6 + n, nv + 3))
    H[:3, v0 : v0 + 3] = Hv
    H[3:6, nv:] = ctrl.B_r
    H[6:, :nv] = obs.H - L_th @ obs.N
    F = np.zeros((2, 6 + n))
    F[:, :3] = Kb
    F[:, 6:] = Kb @ Gam
    return ClosedLoop(A, H, F, (float(theta), float(dth_r), float(dd_r), model))


def check_certificate_blocks(cert: dict, key="blocks") -> dict:
    """Check (43) on the matrices of a certificate dict with numpy alone (what an outside reader does).

    Parameters
    ----------
    cert : dict
        :meth:`TrackingController.certificate` or its JSON form (``P``, ``rho``, ``rtol``, ``key``).
    key : {"blocks", "grid_blocks"}

    Returns
    -------
    dict
        ``n_blocks``, ``n_failed`` (lambda_max > rtol max(1, ||block||)), ``worst_rel``.
    """
    if key not in cert:
        raise ValueError(f"key: the certificate has no {key!r}")
    P = np.asarray(cert["P"], float)
    rho, rtol = float(cert["rho"]), float(cert["rtol"])
    rel = []
    for b in cert[key]:
        A, H, W = (np.asarray(b[k], float) for k in ("A", "H", "W"))
        M = np.block([[A.T @ P @ A - P + W, A.T @ P @ H], [H.T @ P @ A, H.T @ P @ H - rho * np.eye(H.shape[1])]])
        ev = np.linalg.eigvalsh(symmetrize(M))
        rel.append(ev[-1] / max(1.0, np.abs(ev).max()))
    rel = np.asarray(rel)
    return {"n_blocks": int(rel.size), "n_failed": int(np.sum(rel > rtol)), "worst_rel": float(rel.max())}


def _grid_blocks(ctrl: TrackingController, headings, turns, speeds):
    """Worst exact-linearization loop per grid point, for :meth:`TrackingController.certificate`."""
    reps, _ = group_identical(list(ctrl.observer.C))
    out = []
    for th in np.atleast_1d(np.asarray(headings, float)):
        for w in np.atleast_1d(np.asarray(turns, float)):
            for d in np.atleast_1d(np.asarray(speeds, float)):
                loops = [loop_matrices(ctrl, th, w, d, ctrl.observer.C[j]) for j in reps]
                ev = [np.linalg.eigvalsh(theorem2_block(lp.A, lp.H, ctrl.P_bar, ctrl.Q_bar, lp.F, ctrl.R, ctrl.rho))
                      for lp in loops]
                k = int(np.argmax([e[-1] / max(1.0, np.abs(e).max()) for e in ev]))
                lp = loops[k]
                out.append({"theta_deg": float(np.rad2deg(th)), "turn": float(w), "speed": float(d),
                            "output_rule": int(reps[k]), "A": lp.A, "H": lp.H, "W": ctrl.Q_bar + lp.F.T @ ctrl.R @ lp.F})
    return out


def _range_blocks(ctrl: TrackingController, theta, dth, dd, C_list, model="exact"):
    """(43) blocks at (theta, dth_r, dd_r), one per output matrix C_j (:func:`loop_matrices`)."""
    P_bar = ctrl.P_bar
    out = []
    for C in C_list:
        lp = loop_matrices(ctrl, theta, dth, dd, C, model=model)
        out.append(theorem2_block(lp.A, lp.H, P_bar, ctrl.Q_bar, lp.F, ctrl.R, ctrl.rho))
    return out


def operating_range_check(ctrl: TrackingController, *, headings=None, turns=None, speeds=None,
                          model="exact") -> OperatingRangeCheck:
    """Check (43) with the designed P_bar, K_l, L_g between and beyond the rule points.

    At each true heading theta, reference turn dth_r and step length dd_r the closed loop (41) is
    assembled from the exact linearization instead of the rule vertices: A(dd_r, dth_r),
    B(dd_r, dth_r) of the error model, H_v(theta, dth_r), G(theta), the observer matrix with
    B(theta) in the F -> X coupling, the controller gain sum_l beta_l(dd_r, dth_r) K_l and the
    observer gain sum_g mu_g(theta) L_g that the controller and observer actually use there;
    the output matrices C_j stay the (distinct) position rules. A diagnostic: the certificate
    is proven only on the rule blocks.

    Parameters
    ----------
    ctrl : TrackingController
    headings : array_like, optional
        Radians (default: 0..355 deg in steps of 5 deg).
    turns, speeds : array_like, optional
        Default: the design's turn and speed points.
    model : {"exact", "fuzzy"}
        "exact": the linearization at the point; "fuzzy": every matrix interpolated with the
        memberships as the T-S model does (A_e, B_e, H_v over the controller rules, G, H_v,
        B(theta) over the heading rules), which the rule blocks cover by convexity of the
        Schur form of (43) -- a self-test of the assembly that must pass everywhere.

    Returns
    -------
    OperatingRangeCheck
    """
    if model not in ("exact", "fuzzy"):
        raise ValueError(f"model: must be 'exact' or 'fuzzy', got {model!r}")
    headings = np.deg2rad(np.arange(0.0, 360.0, 5.0)) if headings is None else np.atleast_1d(np.asarray(headings, float))
    turns = np.asarray(ctrl.design.turn_points if turns is None else turns, float).ravel()
    speeds = np.asarray(ctrl.design.speed_points if speeds is None else speeds, float).ravel()
    reps, _ = group_identical(list(ctrl.observer.C))
    C_list = [ctrl.observer.C[r] for r in reps]
    lam, scale, labels = [], [], []
    for th in headings:
        for w in turns:
            for d in speeds:
                ev = np.linalg.eigvalsh(np.stack(_range_blocks(ctrl, th, w, d, C_list, model)))
                lam.extend(ev[:, -1])
                scale.extend(np.maximum(1.0, np.abs(ev).max(axis=1)))
                labels.extend((float(np.rad2deg(th)), float(w), float(d), int(j)) for j in reps)
    lam, scale = np.asarray(lam), np.asarray(scale)
    shape = (headings.size, turns.size, speeds.size, len(reps))
    rel_all = (lam / scale).reshape(shape)
    worst_j = rel_all.argmax(axis=-1)[..., None]
    rel = np.take_along_axis(rel_all, worst_j, -1)[..., 0]
    lam_w = np.take_along_axis(lam.reshape(shape), worst_j, -1)[..., 0]
    min_eig_P = float(np.linalg.eigvalsh(ctrl.P_bar)[0])
    rep = block_report(lam, scale, labels, min_eig_P, ctrl.design.verify_rtol,
                       f"(43) at the {'exact linearization' if model == 'exact' else 'T-S interpolation'} "
                       "(heading deg, turn, speed, output rule)")
    # self-test: at the rule points with the rule gain (beta = e_k) the grid blocks are stored blocks
    # (interpolation only: the vertices of the sector construction are not operating points)
    self_rel = [float("nan")]
    if ctrl.design.construction == "interpolation":
        self_rel = []
        for th in ctrl.ts.theta_points:
            for s_, w in ctrl.rule_points:
                ev = np.linalg.eigvalsh(np.stack(_range_blocks(ctrl, th, w, s_, C_list)))
                self_rel.append(float(np.max(ev[:, -1] / np.maximum(1.0, np.abs(ev).max(axis=1)))))
    return OperatingRangeCheck(headings, turns, speeds, rel, lam_w, rep, max(self_rel))


def _cpu_seconds() -> float:
    """CPU seconds of this process and of its finished children (the SDPA subprocesses)."""
    return sum(os.times()[:4])
