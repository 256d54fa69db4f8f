"""The valid information limit with NLOS: a localizer told the NLOS episodes, and its filter.

A localizer *told the episodes* knows, for every NLOS episode, which receiver it affects and
when it is on (its raised-cosine on/off shape), but not its excess path: each episode's
excess path is an unknown constant a_e with the generator's prior (mean and variance of the
uniform ``nlos_random_excess`` range of :func:`nlos_repro.scenario.random_nlos_episodes`).
The measurement is then

    z(t) = h(X(t)) + G(t) a + n(t),     G(t)[:, e] = shape_e(t) g_{r_e},

with g_r the direction of receiver r (:func:`nlos_repro.estimators.robust.nlos_gains`) and
a = (a_1..a_E) constant. On the state [X; a] this is an additive-Gaussian model with a
singular process noise (none on a), and:

* :func:`told_episodes_crlb` is its posterior Cramér-Rao bound (Tichavsky et al. 1998, the
  information form of :mod:`nlos_repro.estimators.bounds`): the *valid* information limit of
  the study. It lies above the bias-free PCRLB and below the "NLOS receivers discarded" bound
  (excess paths free at every step, ``posterior_crlb(..., nuisance=...)``), which a filter
  that uses the episodes' constancy can beat and so is no lower bound for the study's filters.
  With a Gaussian prior of the generator's variance it is a bound for the Gaussian-prior
  surrogate of the uniform generator; the bias-free PCRLB is a bound under any prior.
* :class:`ToldEpisodesExtendedKalmanFilter` is the EKF on [X; a] told the same things: the
  genie that (nearly) attains it.

Ratios of a filter to a bound use one form throughout: the filter's RMSE pooled over runs and
t = 1..T, over the root of the bound's mean square error pooled over the same steps
(:func:`pooled_bound_rmse`).
"""

from __future__ import annotations

import numpy as np

from repro_core.config import require_generator
from repro_core.linsys import symmetrize as _sym, transpose_last as _t
from repro_core.stats import rmse

from ..scenario import episode_signal
from .bounds import PosteriorCRLB
from .kalman import FilterEstimates, LocalizationModel, check_data, pose_block_predict

__all__ = ["episode_design", "excess_prior", "told_episodes_crlb", "pooled_bound_rmse",
           "ToldEpisodesExtendedKalmanFilter"]


def excess_prior(cfg):
    """Mean and standard deviation (m) of an episode's excess path: those of the uniform
    ``cfg.nlos_random_excess`` range, (lo + hi) / 2 and (hi - lo) / sqrt(12)."""
    lo, hi = (float(v) for v in cfg.nlos_random_excess)
    return 0.5 * (lo + hi), (hi - lo) / np.sqrt(12.0)


def episode_design(episodes, timepts, c, ramp):
    """G(t) of the told-episodes model: column e is episode e's unit shape times its receiver's direction.

    Parameters
    ----------
    episodes : sequence of (int, float, float, float)
        ``(receiver 1-4, start s, end s, excess m)`` (the excess is not used: it is the unknown).
    timepts : array_like, shape (T+1,)
    c : float
        Propagation speed (m/ns).
    ramp : float
        Raised-cosine ramp (s), as in :func:`nlos_repro.scenario.episode_signal`.

    Returns
    -------
    numpy.ndarray, shape (T+1, 4, E)
        Maps the E excess paths (m) to the 4 measurements (ns x 3, rad).
    """
    t = np.asarray(timepts, dtype=float)
    if not (np.isfinite(c) and c > 0):
        raise ValueError(f"c: must be positive and finite, got {c!r}")
    episodes = tuple(episodes)
    G = np.zeros((t.size, 4, len(episodes)))
    direction = np.zeros((4, 4))
    direction[:3, 0] = 1.0 / c
    direction[[0, 1, 2], [1, 2, 3]] = -1.0 / c
    for e, ep in enumerate(episodes):
        if len(ep) != 4 or int(ep[0]) not in (1, 2, 3, 4):
            raise ValueError(f"episodes[{e}]: expected (receiver 1-4, start, end, excess), got {ep!r}")
        shape = episode_signal(t, [(1, ep[1], ep[2], 1.0)], 1, ramp)[:, 0]
        G[:, :, e] = shape[:, None] * direction[:, int(ep[0]) - 1]
    return G


def told_episodes_crlb(model, true_poses, inputs, design, prior_mean, prior_std, *, range_tol=1e-9):
    """Posterior CRLB of a localizer told the NLOS episodes, each excess path an unknown constant.

    The information-form recursion of :func:`nlos_repro.estimators.bounds.posterior_crlb` on
    the state [X; a] (pose first, then one excess path per episode): transition
    blockdiag(F(X, u), I), process noise blockdiag(Q, 0), output Jacobian [dC/dX, G(t)], prior
    blockdiag(P_0, prior_std^2 I). Expectations are Monte Carlo averages over the runs'
    true poses; the inputs are taken as known.

    Parameters
    ----------
    model : LocalizationModel
        The pose model (``kind="pose"``).
    true_poses : array_like, shape (R, T+1, 3)
    inputs : array_like, shape (R, T, 2)
    design : array_like, shape (T+1, 4, E)
        :func:`episode_design`.
    prior_mean : float
        Not used by the bound (the Jacobians do not depend on a); kept for the filter's signature.
    prior_std : float
        Prior standard deviation of each excess path (m), > 0.

    Returns
    -------
    PosteriorCRLB
        On the state [X; a]; ``position_index`` (0, 1).
    """
    if not isinstance(model, LocalizationModel) or model.n_bias:
        raise TypeError("model: expected the pose LocalizationModel (kind='pose')")
    X = np.asarray(true_poses, dtype=float)
    U = np.asarray(inputs, dtype=float)
    if X.ndim != 3 or X.shape[2] != 3:
        raise ValueError(f"true_poses: expected shape (R, T+1, 3), got {X.shape}")
    if U.shape != (X.shape[0], X.shape[1] - 1, 2):
        raise ValueError(f"inputs: expected shape {(X.shape[0], X.shape[1] - 1, 2)}, got {U.shape}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(U))):
        raise ValueError("true_poses, inputs: must be finite")
    G = _check_design(design, X.shape[1])
    prior_std = _positive(prior_std, "prior_std")
    E = G.shape[2]
    n = 3 + E
    Q = np.zeros((n, n))
    Q[:3, :3] = model.process_cov
    Qpinv = np.linalg.pinv(Q, rcond=1e-12, hermitian=True)
    Rinv = np.linalg.inv(model.noise_cov)
    J0 = np.zeros((n, n))
    J0[:3, :3] = np.linalg.inv(model.initial_cov)
    J0[3:, 3:] = np.eye(E) / prior_std**2
    T1 = X.shape[1]
    info = np.empty((T1, n, n))
    pred = np.empty((T1, n, n))
    pred[0] = J0
    info[0] = J0 + _measurement_information(model, X[:, 0], G[0], Rinv)
    for t in range(T1 - 1):
        F = np.broadcast_to(np.eye(n), (X.shape[0], n, n)).copy()
        F[:, :3, :3] = model.transition_jacobian(X[:, t], U[:, t])
        F_mean = F.mean(axis=0)
        dF = F - F_mean
        if np.abs(dF[:, 3:]).max(initial=0.0) > range_tol:
            raise ValueError("design: the excess paths must carry no process noise and no pose dependence")
        Lam = _sym((_t(dF) @ Qpinv @ dF).mean(axis=0))
        P_pred = Q + F_mean @ np.linalg.solve(info[t] + Lam, F_mean.T)
        pred[t + 1] = _sym(np.linalg.inv(_sym(P_pred)))
        info[t + 1] = pred[t + 1] + _measurement_information(model, X[:, t + 1], G[t + 1], Rinv)
    return PosteriorCRLB(information=info, predicted_information=pred, position_index=(0, 1))


def pooled_bound_rmse(bound, *, predicted=False, start=1):
    """sqrt of the bound's position mean square error pooled over t = start..T (m).

    The form of a filter's RMSE pooled over runs and the same steps, so that the ratio of the
    two compares like with like (the time average of the root bound is smaller when the bound
    spikes, e.g. with two receivers in NLOS at once).
    """
    if not isinstance(bound, PosteriorCRLB):
        raise TypeError(f"bound: expected a PosteriorCRLB, got {type(bound).__name__}")
    per_step = bound.predicted_position_rmse if predicted else bound.position_rmse
    if not (0 <= int(start) < per_step.size):
        raise ValueError(f"start: must lie in [0, {per_step.size - 1}], got {start!r}")
    return rmse(per_step[int(start):])


class ToldEpisodesExtendedKalmanFilter:
    """EKF on [X; a] told the NLOS episodes (receiver and timing), each excess path a constant unknown.

    The genie that attains :func:`told_episodes_crlb`: the excess paths a_e start from the prior
    N(prior_mean, prior_std^2) and are constant; the measurement model is h(X) + G(t) a.
    Update with Z(t), then predict with u(t), as :class:`~nlos_repro.estimators.kalman.ExtendedKalmanFilter`.
    Not a method anyone could run (it is told the episodes); the reference for the price of
    NLOS identification.

    Parameters
    ----------
    model : LocalizationModel
        The pose model.
    design : array_like, shape (T+1, 4, E)
        :func:`episode_design`.
    prior_mean, prior_std : float
        Prior of each excess path (m), e.g. :func:`excess_prior`.
    """

    def __init__(self, model, design, prior_mean, prior_std):
        if not isinstance(model, LocalizationModel) or model.n_bias:
            raise TypeError("model: expected the pose LocalizationModel (kind='pose')")
        self.model = model
        self.design = np.asarray(design, dtype=float)
        if self.design.ndim != 3 or self.design.shape[1] != 4:
            raise ValueError(f"design: expected shape (T+1, 4, E), got {self.design.shape}")
        if not np.all(np.isfinite(self.design)):
            raise ValueError("design: must be finite")
        if not np.isfinite(prior_mean):
            raise ValueError(f"prior_mean: must be finite, got {prior_mean!r}")
        self.prior_mean = float(prior_mean)
        self.prior_std = _positive(prior_std, "prior_std")

    def run(self, measurements, inputs, rng=None):
        """Filter R runs at once; returns :class:`FilterEstimates` on [X; a] (position entries (0, 1))."""
        Z, U = check_data(self.model, measurements, inputs)
        require_generator(rng, optional=True)
        G = _check_design(self.design, Z.shape[1])
        model = self.model
        R, T1, _ = Z.shape
        E = G.shape[2]
        n = 3 + E
        x = np.zeros((R, n))
        x[:, :3] = model.initial_mean
        x[:, 3:] = self.prior_mean
        P = np.zeros((R, n, n))
        P[:, :3, :3] = model.initial_cov
        P[:, 3:, 3:] = np.eye(E) * self.prior_std**2
        Q = np.zeros((n, n))
        Q[:3, :3] = model.process_cov
        Rn = model.noise_cov
        states = np.empty((R, T1, n))
        predicted = np.empty((R, T1, n))
        nis = np.empty((R, T1))
        eye = np.eye(n)
        for t in range(T1):
            predicted[:, t] = x
            H = np.empty((R, 4, n))
            H[:, :, :3] = model.output_jacobian(x[:, :3])
            H[:, :, 3:] = G[t]
            e = model.innovation(Z[:, t], model.output(x[:, :3]) + x[:, 3:] @ G[t].T)
            PHt = P @ _t(H)
            S = H @ PHt + Rn
            K = _t(np.linalg.solve(S, _t(PHt)))
            x = x + (K @ e[..., None])[..., 0]
            IKH = eye - K @ H
            P = _sym(IKH @ P @ _t(IKH) + K @ Rn @ _t(K))
            nis[:, t] = np.einsum("ri,ri->r", e, np.linalg.solve(S, e[..., None])[..., 0])
            states[:, t] = x
            if t < T1 - 1:
                x, P, _ = pose_block_predict(model, x, P, U[:, t], Q)
        return FilterEstimates(states=states, predicted=predicted, position_index=(0, 1), nis=nis)


# ----------------------------------------------------------------------------- helpers


def _measurement_information(model, poses, G_t, Rinv):
    Hx = model.output_jacobian(poses)
    if not np.all(np.isfinite(Hx)):
        raise ValueError("true_poses: the output Jacobian is undefined (a pose on a receiver?)")
    R = poses.shape[0]
    H = np.concatenate([Hx, np.broadcast_to(G_t, (R,) + G_t.shape)], axis=-1)
    return _sym((_t(H) @ Rinv @ H).mean(axis=0))


def _check_design(design, n_steps):
    G = np.asarray(design, dtype=float)
    if G.ndim != 3 or G.shape[:2] != (n_steps, 4):
        raise ValueError(f"design: expected shape ({n_steps}, 4, E), got {G.shape}")
    if not np.all(np.isfinite(G)):
        raise ValueError("design: must be finite")
    return G


def _positive(value, name):
    if isinstance(value, bool) or not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name}: must be positive and finite, got {value!r}")
    return float(value)
