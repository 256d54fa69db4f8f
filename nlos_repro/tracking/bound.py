"""How tight rho* of (42) is for designs whose certificate covers the operating range.

The sector construction (:attr:`~nlos_repro.tracking.settings.TrackingDesign.construction` =
"sector") makes every matrix of (41) a convex combination of vertex values, so (43) on the vertex
blocks covers every heading, turn and speed of the range; its price is a larger hull (the heading
triangle reaches radius 2) and one common quadratic Lyapunov function over all vertices. This
module measures what each relaxation buys: for a list of design variants it designs each one, checks
(43) (every block, eigenvalues of the assembled matrices; the design raises otherwise) and the
operating range on a grid, and puts rho* beside the worst-case energy gain of the loop that runs
(:func:`nlos_repro.tracking.running_loop.running_loop_along_run`: TDOA output, observer premises at
the estimate) along the design's own noise-free run from the reference's start pose
(:func:`running_loop_gain`), which is the quantity rho* is meant to bound.

:func:`bound_variants` gives the variants compared (:func:`bound_table` runs them),
:func:`best_covering` picks the design the report quotes: the smallest rho* among the variants whose
certificate is verified and covers the grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from repro_core.config import require_generator

from .design import TrackingController, design_tracking, operating_range_check
from .gain import GainEstimate, worst_case_gain
from .settings import TrackingDesign

__all__ = ["BoundRow", "bound_variants", "running_loop_gain", "bound_table", "best_covering", "RANGE_GRID"]

#: The grid of the range check of each variant: headings every 15 deg, turns and speeds across the range.
RANGE_GRID = dict(headings=np.deg2rad(np.arange(0.0, 360.0, 15.0)), turns=[-0.04, 0.0, 0.04], speeds=[0.4, 0.84, 1.4])


@dataclass(frozen=True)
class BoundRow:
    """One design variant of :func:`bound_table`.

    Attributes
    ----------
    name : str
    design : TrackingDesign
    rho : float                 rho* of the design
    running_gain : float        worst-case squared energy gain of the loop that runs along its own run
    gain_converged : bool       the gain's eigenvalue iteration converged
    design_cpu : float          CPU seconds of the design (solver subprocesses included)
    n_lmis : int                LMI blocks of Step 2
    n_checked : int             blocks of (43) checked after the design (every combination)
    covers : bool               (43) holds on :data:`RANGE_GRID` at the exact linearization
    controller : TrackingController
    """

    name: str
    design: TrackingDesign
    rho: float
    running_gain: float
    gain_converged: bool
    design_cpu: float
    n_lmis: int
    n_checked: int
    covers: bool
    controller: TrackingController = field(repr=False, compare=False)

    @property
    def ratio(self) -> float:
        """rho* / worst-case gain of the loop that runs (1 would be a tight bound)."""
        return self.rho / self.running_gain

    def as_dict(self) -> dict:
        """The row as plain values (a notebook table, a results file)."""
        return {"variant": self.name, "rho*": self.rho, "worst-case gain, loop that runs": self.running_gain,
                "rho* / gain": self.ratio, "design CPU s": self.design_cpu, "LMI blocks (Step 2)": self.n_lmis,
                "(43) blocks checked": self.n_checked, "covers the range grid": self.covers,
                "gain converged": self.gain_converged,
                "heading vertices": self.design.heading_vertices, "P1": self.design.step2_p1}


def bound_variants(*, finer=6) -> dict:
    """The covering design variants compared: ``{name: TrackingDesign}``.

    "sector": today's (3 heading vertices, P1 of Step 1); "sector, P1 free": Step 2 with P1 an
    unknown; "sector, k headings": ``finer`` heading vertices; and both relaxations together.
    """
    if int(finer) != finer or finer < 4:
        raise ValueError(f"finer: must be an integer >= 4, got {finer!r}")
    base = dict(construction="sector")
    return {"sector (3 headings, P1 of Step 1)": TrackingDesign(**base),
            "sector, P1 free in Step 2": TrackingDesign(**base, step2_p1="free"),
            f"sector, {finer} headings": TrackingDesign(**base, heading_vertices=int(finer)),
            f"sector, {finer} headings, P1 free": TrackingDesign(**base, heading_vertices=int(finer), step2_p1="free")}


def running_loop_gain(ctrl: TrackingController, cfg, rng: np.random.Generator, *, max_iterations=2000,
                      rtol=1e-9) -> GainEstimate:
    """Worst-case energy gain of the loop that runs along the design's own noise-free run.

    The run starts on the reference (e(0) = 0, X_hat(0) = X(0)), without biases, so the loop has
    zero initial state as (42) assumes; the loop is linearized along it with the true headings and
    positions (TDOA output Jacobian) and the observer's premises at its estimate.

    Parameters
    ----------
    ctrl : TrackingController
    cfg : SectionV
    rng : numpy.random.Generator
        Starting disturbance of the Lanczos iteration.
    max_iterations, rtol : int, float
        Of :func:`~nlos_repro.tracking.gain.worst_case_gain` (the gain is a lower bound at every iterate).

    Returns
    -------
    GainEstimate
    """
    from .running_loop import nominal_running_loop   # noqa: PLC0415 (running_loop imports design)

    require_generator(rng)
    _, loop = nominal_running_loop(ctrl, cfg)
    return worst_case_gain(loop, rng, label="all", max_iterations=max_iterations, rtol=rtol)


def bound_table(cfg, variants: dict, rng: np.random.Generator, *, smoothing=True) -> list[BoundRow]:
    """Design every variant, check it and measure its bound against the loop that runs.

    Parameters
    ----------
    cfg : SectionV
    variants : dict
        ``{name: TrackingDesign}`` (e.g. :func:`bound_variants`).
    rng : numpy.random.Generator
        One child generator per variant is spawned for :func:`running_loop_gain`.
    smoothing : bool
        Design on (26) with the smoothing models (False: the pose model, seconds per design).

    Returns
    -------
    list of BoundRow
        In the order of ``variants``. A design whose check of (43) fails raises
        :class:`~nlos_repro.lmi.verify.LMIVerificationError` (from :func:`design_tracking`).
    """
    require_generator(rng)
    if not variants:
        raise ValueError("variants: need at least one design")
    rows = []
    for (name, design), child in zip(variants.items(), rng.spawn(len(variants))):
        if not isinstance(design, TrackingDesign):
            raise TypeError(f"variants[{name!r}]: expected a TrackingDesign, got {type(design).__name__}")
        ctrl = design_tracking(cfg, design, smoothing=smoothing)
        g = running_loop_gain(ctrl, cfg, child)
        rc = operating_range_check(ctrl, **RANGE_GRID)
        rows.append(BoundRow(name, design, float(ctrl.rho), float(g.gain_sq), bool(g.converged), float(ctrl.design_cpu),
                             int(ctrl.step2.n_lmis), int(ctrl.verification.n_blocks), bool(rc.covered), ctrl))
    return rows


def best_covering(rows: list[BoundRow]) -> BoundRow:
    """The verified variant with the smallest rho* whose certificate covers the range grid.

    Raises
    ------
    ValueError
        If no row covers the grid (every row is verified: :func:`bound_table` raises otherwise).
    """
    ok = [r for r in rows if r.covers and r.controller.verification.passed and math.isfinite(r.rho)]
    if not ok:
        raise ValueError(f"rows: no variant covers the range grid ({[r.name for r in rows]})")
    return min(ok, key=lambda r: r.rho)
