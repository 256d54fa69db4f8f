"""SDP solver selection with a measured fallback order.

The LMI problems of the paper (Theorem 1, (22)-(23)) are small dense semidefinite
programs: a few hundred scalar unknowns and several 40x40 LMI blocks.  Which solver
is best for them was decided by measurement on the reproduction machine (2 cores shared
with other agents, cvxpy 1.9.3).  ``benchmarks/bench_theorem1.py`` measures the times below
on the Section V system of notebook 02 and prints them again; wall seconds of one
``design_theorem1`` call, two runs on 2026-12-15 under a load average of about 0.4-6 and
6-7 (the second range):

* **SDPA** (package ``sdpa-python``, cvxpy solver name ``"SDPA"``) works through
  cvxpy here and is by far the fastest on the Section V example (40x40 blocks):
  9 blocks (one common gain, subprocess isolation included) 0.82 s and 2.8 s;
  45 relaxed blocks 4.6 s and 31.6 s; 81 blocks 13.1 s and 43.5 s; the 729 blocks of
  the literal formulation 310 s and 397 s.  It reports ``optimal_inaccurate``
  ("pdFEAS") on all of these problems and prints "cholesky miss" messages from its C++
  core; the solutions nevertheless pass the independent eigenvalue check of
  :func:`nlos_repro.lmi.verify.verify_theorem1`.  That is why a status is
  never trusted on its own (see the ``accept`` hook below).
* **CLARABEL** is accurate (``optimal`` on the 9-block problem) but builds a dense KKT
  system whose size grows with the square of every PSD block: 9 blocks 55.2 s,
  81 blocks 69.3 s (``optimal_inaccurate``), both in the second run; the 729-block
  problem is not run (an earlier session reported minutes and ~10 GB, not re-measured).
* **CVXOPT** (not installed in the reference environment) and **SCS** are last
  resorts.  An earlier session reported that SCS at its default accuracy returned a
  visibly infeasible point (rho below the optimum) on the 9-block problem (not
  re-measured), so it gets a time limit and normally fails verification.

Hence the default fallback order :data:`DEFAULT_ORDER`.  Two sdpa-python 0.2.3
options are broken (``frvMethod='elimination'`` and ``convMethod='EQ'`` raise
Python errors inside ``sdpap``), so SDPA is used with its defaults.

**SDPA keeps state between calls.**  In one Python process, the 81-block
problem that SDPA solves in a fresh process ("pdFEAS"/"dFEAS", rho* = 48.589)
fails ("noINFO", "Step length is too small") when another SDP was solved by
SDPA before it.  Reproduced with ``sdpap.solve`` alone, without cvxpy: a
16-block version gives "pdOPT", 48.58949 in a fresh process and "noINFO",
267.2 right after a 2-block solve (while the 4- and 9-block versions were
unaffected).  Whether it happens depends on the process's history (under pytest
the same sequence happened to succeed), which suggests a read of stale memory.
Results must not depend on call history, so by default SDPA's solver call
(``sdpap.solve``) runs in a fresh Python subprocess: cvxpy compiles the problem
in this process, the child only solves the compiled data, and cvxpy unpacks
the result here.  This costs about 0.3-0.5 s per call (interpreter start and
``import sdpap``; not re-measured).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Sequence

import cvxpy as cp

__all__ = [
    "DEFAULT_ORDER",
    "DEFAULT_SOLVER_OPTIONS",
    "OPTIMAL_STATUSES",
    "INFEASIBLE_STATUSES",
    "SolverAttempt",
    "SolveOutcome",
    "available_solvers",
    "solve_sdp",
]

#: Fallback order, fastest measured first (see the module docstring).
DEFAULT_ORDER: tuple[str, ...] = ("SDPA", "CLARABEL", "CVXOPT", "SCS")

#: Options passed to ``Problem.solve`` per solver unless overridden.
DEFAULT_SOLVER_OPTIONS: dict[str, dict[str, Any]] = {
    "SDPA": {},
    "CLARABEL": {},
    "CVXOPT": {},
    "SCS": {"time_limit_secs": 60.0, "max_iters": 100_000},
}

#: cvxpy statuses that come with a primal point worth checking.
OPTIMAL_STATUSES: frozenset[str] = frozenset({cp.OPTIMAL, cp.OPTIMAL_INACCURATE})

#: cvxpy statuses that claim the (primal) problem has no solution.
INFEASIBLE_STATUSES: frozenset[str] = frozenset({cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE})


@dataclass(frozen=True)
class SolverAttempt:
    """Record of one solver call made by :func:`solve_sdp`.

    Attributes
    ----------
    solver : str
        cvxpy solver name.
    status : str
        cvxpy status string, or ``"error"`` if the solver raised.
    wall_time : float
        Seconds spent in ``Problem.solve`` (compilation + solver).
    solver_time : float or None
        Solve time reported by the solver, if any.
    accepted : bool
        True if the status was optimal(-inaccurate) and the ``accept`` hook (if
        any) accepted the point.
    reason : str
        Why the attempt was rejected ("" if accepted).
    error : str or None
        ``repr`` of the exception raised by the solver, if any.
    log : str
        Output written by the solver's compiled code to stdout/stderr (captured
        when ``quiet=True``; truncated to 4000 characters).
    payload : Any
        Whatever the ``accept`` hook returned as its third item (e.g. a
        verification report), or None.
    """

    solver: str
    status: str
    wall_time: float
    solver_time: float | None
    accepted: bool
    reason: str
    error: str | None = None
    log: str = ""
    payload: Any = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class SolveOutcome:
    """Result of :func:`solve_sdp`.

    Attributes
    ----------
    solver : str or None
        Name of the solver whose point was accepted (None if none was).
    status : str or None
        Its cvxpy status.
    value : float or None
        Objective value of the accepted point.
    attempts : tuple of SolverAttempt
        Every attempt, in the order made.
    payload : Any
        Payload of the accepted attempt.
    """

    solver: str | None
    status: str | None
    value: float | None
    attempts: tuple[SolverAttempt, ...]
    payload: Any = field(default=None, repr=False, compare=False)

    @property
    def success(self) -> bool:
        """True if some attempt was accepted."""
        return self.solver is not None


def available_solvers(order: Iterable[str] | None = None) -> tuple[str, ...]:
    """Installed cvxpy solvers, in fallback order.

    Parameters
    ----------
    order : iterable of str, optional
        Candidate names (default :data:`DEFAULT_ORDER`).

    Returns
    -------
    tuple of str
        The candidates that ``cvxpy.installed_solvers()`` lists.
    """
    installed = set(cp.installed_solvers())
    cands = DEFAULT_ORDER if order is None else tuple(order)
    return tuple(s for s in (_canon(c) for c in cands) if s in installed)


def solve_sdp(
    problem: cp.Problem,
    preferred: str | Sequence[str] | None = None,
    *,
    fallback: bool = True,
    accept: Callable[[cp.Problem], tuple[bool, str, Any]] | None = None,
    solver_options: dict[str, dict[str, Any]] | None = None,
    stop_on_infeasible: bool = False,
    quiet: bool = True,
    isolate_sdpa: bool = True,
) -> SolveOutcome:
    """Solve a cvxpy problem, trying solvers in order until one is accepted.

    A solver is skipped (and the next one tried) when it is not installed, when
    it raises, when its status is not ``optimal``/``optimal_inaccurate``, or when
    ``accept`` rejects its point.

    Parameters
    ----------
    problem : cvxpy.Problem
        The problem; its variables hold the accepted point on return (or the
        values of the last attempt if none was accepted).
    preferred : str or sequence of str, optional
        Solver(s) tried first.  With ``fallback=True`` the remaining solvers of
        :data:`DEFAULT_ORDER` follow.
    fallback : bool, default True
        Whether to continue with :data:`DEFAULT_ORDER` after ``preferred``.
    accept : callable, optional
        ``accept(problem) -> (ok, reason, payload)``, called right after a solve
        with an optimal(-inaccurate) status, while the variables hold that
        solver's point.  Use it to verify the point independently.
    solver_options : dict, optional
        Per-solver keyword arguments for ``Problem.solve``, merged over
        :data:`DEFAULT_SOLVER_OPTIONS`.
    stop_on_infeasible : bool, default False
        Stop at the first solver that reports infeasibility instead of asking
        the next one to confirm it.
    quiet : bool, default True
        Capture what the solvers' compiled code prints (SDPA prints numerical
        warnings to the process's stdout) into :attr:`SolverAttempt.log`.
    isolate_sdpa : bool, default True
        Run SDPA's solver call in a fresh Python subprocess (see the module
        docstring: SDPA keeps state between calls in one process).

    Returns
    -------
    SolveOutcome

    Raises
    ------
    ValueError
        If ``preferred`` names no installed solver and ``fallback`` is False, or
        if no SDP-capable solver is installed.
    """
    if preferred is None:
        first: tuple[str, ...] = ()
    elif isinstance(preferred, str):
        first = (_canon(preferred),)
    else:
        first = tuple(_canon(p) for p in preferred)
    order = list(first)
    if fallback or not first:
        order += [s for s in DEFAULT_ORDER if s not in order]
    installed = set(cp.installed_solvers())
    missing = [s for s in first if s not in installed]
    order = [s for s in order if s in installed]
    if not order:
        raise ValueError(
            f"preferred: none of {list(first) or list(DEFAULT_ORDER)} is installed "
            f"(cvxpy has {sorted(installed)})"
        )
    opts_all = {k: dict(v) for k, v in DEFAULT_SOLVER_OPTIONS.items()}
    for k, v in (solver_options or {}).items():
        opts_all.setdefault(_canon(k), {}).update(v)

    attempts: list[SolverAttempt] = [
        SolverAttempt(s, "not_installed", 0.0, None, False, "solver not installed")
        for s in missing
    ]
    for name in order:
        opts = opts_all.get(name, {})
        t0 = time.perf_counter()
        err = None
        status = "error"
        child_logs: list[str] = []
        with _captured_output(quiet) as log:
            try:
                with warnings.catch_warnings(), (
                    _sdpap_in_subprocess(child_logs) if name == "SDPA" and isolate_sdpa
                    else contextlib.nullcontext()
                ):
                    warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate"
                    warnings.filterwarnings("ignore", category=RuntimeWarning, module="sdpap")
                    problem.solve(solver=name, **opts)
                status = str(problem.status)
            except Exception as exc:  # noqa: BLE001 - any solver failure -> next solver
                err = repr(exc)
        wall = time.perf_counter() - t0
        stime = None
        try:
            stime = problem.solver_stats.solve_time if err is None else None
        except Exception:  # noqa: BLE001
            stime = None
        text = ("".join(child_logs) + log.text())[-4000:]
        if err is not None:
            attempts.append(SolverAttempt(name, "error", wall, None, False,
                                          "solver raised", err, text))
            continue
        if status not in OPTIMAL_STATUSES:
            attempts.append(SolverAttempt(name, status, wall, stime, False,
                                          f"status {status!r}", None, text))
            if stop_on_infeasible and status in INFEASIBLE_STATUSES:
                break
            continue
        ok, reason, payload = (True, "", None) if accept is None else accept(problem)
        attempts.append(SolverAttempt(name, status, wall, stime, bool(ok),
                                      "" if ok else reason, None, text, payload))
        if ok:
            return SolveOutcome(name, status, float(problem.value), tuple(attempts), payload)
    return SolveOutcome(None, None, None, tuple(attempts), None)


# ----------------------------------------------------------------------------- private


_SDPA_CHILD = """
import pickle, sys
import sdpap
with open(sys.argv[1], "rb") as f:
    args, kwargs = pickle.load(f)
out = sdpap.solve(*args, **kwargs)
sys.stdout.flush()
with open(sys.argv[2], "wb") as f:
    pickle.dump(out, f, protocol=pickle.HIGHEST_PROTOCOL)
"""


@contextlib.contextmanager
def _sdpap_in_subprocess(logs: list):
    """Make ``sdpap.solve`` (what cvxpy's SDPA interface calls) run in a fresh process.

    Only the solver call leaves the process: cvxpy compiles the problem and
    unpacks the result here.  A subprocess (not multiprocessing) is used so
    that the caller's ``__main__`` is never re-imported.
    """
    import sdpap

    real = sdpap.solve
    site = os.path.dirname(os.path.dirname(os.path.abspath(sdpap.__file__)))

    def proxy(*args, **kwargs):
        with tempfile.TemporaryDirectory(prefix="sdpa_") as tmp:
            fin, fout = os.path.join(tmp, "in.pkl"), os.path.join(tmp, "out.pkl")
            with open(fin, "wb") as f:
                pickle.dump((args, kwargs), f, protocol=pickle.HIGHEST_PROTOCOL)
            env = dict(os.environ)
            env["PYTHONPATH"] = site + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
            proc = subprocess.run([sys.executable, "-c", _SDPA_CHILD, fin, fout],
                                  capture_output=True, text=True, env=env, check=False)
            logs.append(proc.stdout + proc.stderr)
            if proc.returncode != 0 or not os.path.exists(fout):
                raise RuntimeError(f"SDPA child process failed (exit code {proc.returncode}): "
                                   f"{(proc.stdout + proc.stderr)[-1500:]}")
            with open(fout, "rb") as f:
                return pickle.load(f)

    sdpap.solve = proxy
    try:
        yield
    finally:
        sdpap.solve = real


def _canon(name: str) -> str:
    if not isinstance(name, str) or not name:
        raise ValueError(f"preferred: solver names must be non-empty strings, got {name!r}")
    return name.upper()


class _Log:
    def __init__(self) -> None:
        self._text = ""

    def text(self) -> str:
        return self._text


@contextlib.contextmanager
def _captured_output(enabled: bool):
    """Redirect file descriptors 1 and 2 (C-level output) to a temporary file."""
    log = _Log()
    if not enabled:
        yield log
        return
    try:
        saved = (os.dup(1), os.dup(2))
    except OSError:  # no usable descriptors (unusual embedding): do not capture
        yield log
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        try:
            for stream in (sys.stdout, sys.stderr):
                with contextlib.suppress(Exception):
                    stream.flush()
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
            yield log
        finally:
            for stream in (sys.stdout, sys.stderr):
                with contextlib.suppress(Exception):
                    stream.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            tmp.seek(0)
            log._text = tmp.read().decode("utf-8", "replace")[-4000:]
