"""What one run is measured by: the error quantities of Tables 2-4, the convergence time of
Table 1, the energy integrals (5) and (7), and the Student-t interval over seeds.

Error signals (:data:`QUANTITIES`, :func:`error_signals`, :func:`error_statistics`)
    Tables 2-4: per quantity the signed time-mean of the error and its RMS over the test
    run, averaged over the two wheels (axes). Errors: ``theta`` (wheel slip angle),
    ``theta_dot``; ``q_m - q_h``, ``qd_m - qd_h``, ``qdd_m - qdd_h`` (master vs the
    operator's intent); ``e_s``, ``Theta_s``, ``dTheta_s/dt`` (slave vs the
    unlimited-workspace command).
Convergence time (:func:`convergence_time`), the paper's reading
    Table 1 and the claim "within 15 s": simulated seconds after which the trailing moving
    RMS of ``Theta_s`` stays ``<= band`` on both wheels to the end of the test. Degenerate on
    the test command, which moves until 38 s: the time is set by the scenario's end.
Settling per manoeuvre (:func:`settling_time`, :func:`manoeuvre_settling`)
    On the scripted manoeuvre command (:func:`teleop_sanfis.dynamics.manoeuvre_command`): per
    manoeuvre, the time from its start until ``|Theta_s|`` stays within ``band x`` its step
    size on both wheels until the next manoeuvre; for a first-order response
    ``e(t) = e^{-t/tau}`` to a unit step it is ``-tau ln(band)``.
Passivity (:func:`passivity_report`)
    The integrals (5) of master and slave, the coupled supply, the sampled passivity
    observer of (5) and (7), and the physical ports (:mod:`teleop_sanfis.passivity`).
Intervals over seeds (:func:`confidence_interval`)
    Mean and 95 % Student-t interval, :func:`repro_core.stats.t_interval` with missing
    values dropped.
"""

from __future__ import annotations

import numpy as np

from repro_core.stats import t_interval

from . import passivity
from .config import TeleopConfig
from .controller import TeleopRun

__all__ = [
    "QUANTITIES",
    "error_signals",
    "error_statistics",
    "convergence_time",
    "moving_rms",
    "convergence_window_samples",
    "settling_time",
    "manoeuvre_settling",
    "settling_window_samples",
    "passivity_report",
    "confidence_interval",
]


#: The error quantities of Tables 2-4: key -> (table, paper symbol, unit, description).
QUANTITIES = {
    "theta": ("table2", "θ", "rad", "wheel slip angle: encoder angle - ground displacement / r"),
    "theta_dot": ("table2", "θ̇", "rad/s", "slip angle rate omega - v_j / r"),
    "q_m": ("table3", "q_m", "m", "device position - operator's intended position"),
    "qd_m": ("table3", "q̇_m", "m/s", "device velocity - intended velocity"),
    "qdd_m": ("table3", "q̈_m", "m/s²", "device acceleration - intended acceleration"),
    "q_s": ("table4", "q_s", "rad", "e_s = wheel angle - integrated command (9)"),
    "qd_s": ("table4", "q̇_s", "rad/s", "Theta_s = wheel speed - command (4)"),
    "qdd_s": ("table4", "q̈_s", "rad/s²", "dTheta_s/dt = wheel acceleration - command rate"),
}


def error_signals(run: TeleopRun, cfg: TeleopConfig):
    """The error signals of Tables 2-4 (see :data:`QUANTITIES`), each (n, 2)."""
    q_m, qd_m = run.state_pair("q_m"), run.state_pair("qd_m")
    phi, phi_g = run.state_pair("phi"), run.state_pair("phi_g")
    omega = run.state_pair("omega")
    return {
        "theta": phi - phi_g,
        "theta_dot": omega - run.ground_speed / cfg.wheel_radius,
        "q_m": q_m - run.q_h,
        "qd_m": qd_m - run.qd_h,
        "qdd_m": run.qdd_m - run.qdd_h,
        "q_s": phi + cfg.gamma * run.state_pair("int_q_m"),
        "qd_s": run.big_theta_s,
        "qdd_s": run.big_theta_s_dot,
    }


def error_statistics(run: TeleopRun, cfg: TeleopConfig):
    """Signed mean, RMS and max |.| of every error signal over the run.

    Returns
    -------
    dict
        ``{quantity: {"mean": float, "rms": float, "max_abs": float, "mean_RL": [R, L],
        "rms_RL": [R, L]}}``; ``mean``/``rms`` average the two wheels (axes).
    """
    out = {}
    for key, sig in error_signals(run, cfg).items():
        mean_rl = sig.mean(axis=0)
        rms_rl = np.sqrt(np.mean(sig**2, axis=0))
        out[key] = {"mean": float(mean_rl.mean()), "rms": float(rms_rl.mean()),
                    "max_abs": float(np.max(np.abs(sig))), "mean_RL": mean_rl.tolist(),
                    "rms_RL": rms_rl.tolist()}
    return out


def convergence_time(t, error, band, window=1):
    """Time after which the moving RMS of ``error`` stays ``<= band`` in every channel.

    Parameters
    ----------
    t : array_like, shape (n,)
    error : array_like, shape (n,) or (n, channels)
    band : float
        Positive.
    window : int, optional
        Samples of the trailing window of the moving RMS (1 = the error itself; the first
        ``window - 1`` samples use the samples available so far).

    Returns
    -------
    float or None
        ``t`` of the first sample of the final in-band stretch (``t[0]`` if always inside);
        None if the last sample is outside the band (never converged).
    """
    t = np.asarray(t, dtype=float)
    error = np.asarray(error, dtype=float)
    if error.ndim == 1:
        error = error[:, None]
    if error.ndim != 2 or error.shape[0] != t.size or t.size == 0:
        raise ValueError(f"error must have shape ({t.size},) or ({t.size}, channels), got {error.shape}")
    if not band > 0:
        raise ValueError(f"band must be positive, got {band!r}")
    if isinstance(window, bool) or not isinstance(window, int | np.integer) or window < 1:
        raise ValueError(f"window must be a positive integer number of samples, got {window!r}")
    if not np.all(np.isfinite(error)):
        raise ValueError("error must be finite")
    level = moving_rms(error, window)
    outside = np.nonzero(np.any(level > band, axis=1))[0]
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return None if last == t.size - 1 else float(t[last + 1])


def settling_time(t, error, band, *, start=None, end=None, window=1):
    """Settling time: seconds from ``start`` until the moving RMS of ``error`` stays ``<= band``
    in every channel up to (not including) ``end``.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, increasing.
    error : array_like, shape (n,) or (n, channels)
    band : float
        Positive absolute band (same unit as ``error``).
    start, end : float, optional
        Window ``start <= t < end`` (default: all samples). The moving RMS restarts at
        ``start``.
    window : int, optional
        Trailing window of the moving RMS in samples (1 = ``|error|``).

    Returns
    -------
    float or None
        ``t_settle - start`` where ``t_settle`` is the first sample of the final in-band
        stretch (0 if always inside); None if the last sample of the window lies outside
        (not settled). For ``e(t) = e^{-t/tau}`` on a fine grid this is ``-tau ln(band)``
        rounded up to the grid.

    Raises
    ------
    ValueError
        If the window holds no sample, or for the reasons of :func:`convergence_time`.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"t must be a non-empty 1-D array, got shape {t.shape}")
    start = float(t[0]) if start is None else float(start)
    end = np.inf if end is None else float(end)
    if not end > start:
        raise ValueError(f"end must be after start, got start={start!r}, end={end!r}")
    inside = (t >= start - 1e-9) & (t < end - 1e-9)
    if not np.any(inside):
        raise ValueError(f"no sample of t lies in the window [{start:g}, {end:g})")
    error = np.asarray(error, dtype=float)
    if error.shape[0] != t.size:
        raise ValueError(f"error must have {t.size} rows (one per sample of t), got shape {error.shape}")
    settled = convergence_time(t[inside], error[inside], band, window)
    return None if settled is None else max(settled - start, 0.0)


def manoeuvre_settling(t, error, manoeuvres, band_rel, window=1):
    """Settling time of every manoeuvre of the scripted command.

    Parameters
    ----------
    t : array_like, shape (n,)
    error : array_like, shape (n, 2)
        ``Theta_s`` of the run (right, left).
    manoeuvres : sequence of teleop_sanfis.dynamics.Manoeuvre
    band_rel : float
        Band as a fraction of each manoeuvre's step size (positive).
    window : int, optional
        Moving-RMS window in samples.

    Returns
    -------
    list of dict
        Per manoeuvre: ``index``, ``kind``, ``start_s``, ``step_rad_s`` (step size), ``band_rad_s``,
        ``settling_s`` (None if not settled within its hold), ``settled``, ``peak_rad_s``
        (largest ``|Theta_s|`` in the window).
    """
    if not band_rel > 0:
        raise ValueError(f"band_rel must be positive, got {band_rel!r}")
    t = np.asarray(t, dtype=float)
    error = np.asarray(error, dtype=float)
    out = []
    for m in manoeuvres:
        band = band_rel * m.step_size
        value = settling_time(t, error, band, start=m.start, end=m.end, window=window)
        inside = (t >= m.start - 1e-9) & (t < m.end - 1e-9)
        out.append({"index": m.index, "kind": m.kind, "start_s": m.start, "step_rad_s": m.step_size,
                    "band_rad_s": band, "settling_s": value, "settled": value is not None,
                    "peak_rad_s": float(np.max(np.abs(error[inside])))})
    return out


def settling_window_samples(cfg):
    """``cfg.settling_window`` in control periods (at least 1)."""
    return max(1, int(round(cfg.settling_window / cfg.control_period)))


def moving_rms(signal, window):
    """Trailing moving RMS over ``window`` samples along axis 0 (shorter at the start)."""
    signal = np.asarray(signal, dtype=float)
    squares = np.cumsum(np.concatenate([np.zeros((1,) + signal.shape[1:]), signal**2]), axis=0)
    index = np.arange(1, signal.shape[0] + 1)
    first = np.maximum(index - window, 0)
    counts = (index - first).reshape((-1,) + (1,) * (signal.ndim - 1))
    return np.sqrt(np.maximum(squares[index] - squares[first], 0.0) / counts)


def convergence_window_samples(cfg):
    """``cfg.convergence_window`` in control periods."""
    return max(1, int(round(cfg.convergence_window / cfg.control_period)))


def passivity_report(run: TeleopRun, cfg: TeleopConfig):
    """Energy integrals (5), (7), the coupled supply and the physical ports of a run.

    ``P5_m``, ``P5_s``, ``P_coupled`` are integrated exactly with the plant (states); the
    same integrals from the samples by the Hannaford-Ryu observer (rectangle rule) are
    reported as ``*_observer``. ``gamma`` is the storage at ``t = 0`` (0 from rest).

    Returns
    -------
    dict
        Time series (``series``: arrays of shape (n,)) and summaries
        (:func:`passivity.passivity_summary`) per integral.
    """
    h = cfg.control_period
    q_m, qd_m = run.state_pair("q_m"), run.state_pair("qd_m")
    theta = error_signals(run, cfg)["theta"]
    tauhat_m = run.tau_h + run.tau_m - run.taubar_m
    tauhat_s = run.tau_s - run.taubar_s - cfg.wheel_radius * run.traction
    big_theta_m = qd_m + cfg.gamma_master_cross * run.state_pair("phi")
    storage_m0 = float(passivity.master_storage(cfg, q_m[0], qd_m[0]))
    storage_s0 = float(passivity.slave_storage(cfg, run.big_theta_s[0]))
    series = {
        "P5_m": run.state("P_m"),
        "P5_s": run.state("P_s"),
        "P_coupled": run.state("P_coupled"),
        "P5_m_observer": passivity.energy_integral(big_theta_m, tauhat_m, h),
        "P5_s_observer": passivity.energy_integral(run.big_theta_s, tauhat_s, h),
        "P7_m_observer": passivity.energy_integral(theta, run.tau_h + run.tau_m, h),
        "P7_s_observer": passivity.energy_integral(theta, run.tau_s - cfg.wheel_radius * run.traction, h),
        "E_human": run.state("E_human"),
        "E_terrain": run.state("E_terrain"),
        "E_motor": run.state("E_motor"),
        "storage_m": passivity.master_storage(cfg, q_m, qd_m) - storage_m0,
        "storage_s": passivity.slave_storage(cfg, run.big_theta_s) - storage_s0,
    }
    gammas = {"P5_m": storage_m0, "P5_s": storage_s0,
              "P_coupled": storage_m0 + storage_s0, "P5_m_observer": storage_m0,
              "P5_s_observer": storage_s0, "P7_m_observer": 0.0, "P7_s_observer": 0.0}
    summaries = {key: passivity.passivity_summary(series[key], gammas[key]) for key in gammas}
    for key in summaries:
        summaries[key]["time_of_minimum"] = float(run.t[summaries[key]["time_index_of_minimum"]])
    # physical two-port (human in, terrain out): not passive by design of the mapping
    physical = series["E_human"] - series["E_terrain"]
    summaries["physical_two_port"] = passivity.passivity_summary(physical, 0.0)
    series["physical_two_port"] = physical
    return {"series": series, "summary": summaries}


def confidence_interval(values, level=0.95):
    """Mean and Student-t interval of the finite entries of ``values``
    (:func:`repro_core.stats.t_interval` with missing values dropped).

    Returns
    -------
    dict
        ``mean``, ``low``, ``high``, ``std``, ``n`` (finite values used), ``n_missing``;
        ``low``/``high`` are None when fewer than two finite values exist.
    """
    return t_interval(values, confidence=level, missing="drop").as_bounds()
