"""LMI designs of the paper and their independent verification.

:mod:`~nlos_repro.lmi.theorem1` (22)-(23), :mod:`~nlos_repro.lmi.theorem2` (the two-step
design (46)-(56) and the check of (43)), :mod:`~nlos_repro.lmi.verify` (eigenvalue checks of
the assembled blocks of (22), PBH diagnostics, error classes), :mod:`~nlos_repro.lmi.checks`
(input validation), :mod:`~nlos_repro.lmi.solvers` (measured solver order with fallback),
:mod:`~nlos_repro.lmi.problems` (the blocks of (22), (49), (53)-(55), Step 2's exact method and
(43), each written once for the solvers, the checks and the certificates),
:mod:`~nlos_repro.lmi.certificates` (infeasibility certificates).
Every check returns a :class:`repro_core.linsys.VerificationReport`.
"""

from .solvers import DEFAULT_ORDER, SolveOutcome, SolverAttempt, available_solvers, solve_sdp
from .theorem1 import Theorem1Result, design_theorem1, rho_lower_bound
from .verify import (
    LMIError,
    LMIInfeasibleError,
    LMISolverError,
    LMIVerificationError,
    rule_unobservable_modes,
    verify_theorem1,
)

__all__ = [
    "DEFAULT_ORDER", "SolveOutcome", "SolverAttempt", "available_solvers", "solve_sdp",
    "Theorem1Result", "design_theorem1", "rho_lower_bound",
    "LMIError", "LMIInfeasibleError", "LMISolverError", "LMIVerificationError",
    "rule_unobservable_modes", "verify_theorem1",
]
