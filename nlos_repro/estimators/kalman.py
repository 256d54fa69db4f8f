"""State models of the localization problem, and the extended and unscented Kalman filters.

This module holds what every estimator of :mod:`nlos_repro.estimators` shares:

* the **state models**, in the additive-Gaussian form

      x(t+1) = f(x(t), u(t)) + w(t),   w ~ N(0, Q),
      z(t)   = h(x(t)) + n(t),          n ~ N(0, R),   x(0) ~ N(m_0, P_0);

  :class:`LocalizationModel` is the paper's robot in one of two :data:`STATE_MODELS`:

  ``"pose"``
      the bias-free model (6): x = X = (x, y, theta), f = X + B(X) u, h = C(X);
      the NLOS biases s(t) are ignored (they act as unmodelled measurement errors);
  ``"augmented"``
      the bias-augmented model (11) with the smoothing model (8) embedded:
      x = X_bar = [S; X], S(t) = [s(t); s(t-1); ...; s(t-d)] (3(d+1) entries), then the pose,
      S(t+1) = A_s S(t) + M_s s~(t+1) with s~ ~ N(0, q_s^2 I_3), X(t+1) = X + B(X) u + v,
      Z = C(X) + D s(t) + n  (D s(t) = D M_s^T S(t));

  :class:`LinearGaussianModel` is a plain linear-Gaussian model with the same interface
  (used to check the filters and the bound against the Kalman filter / Riccati recursion);
* the result container :class:`FilterEstimates`, with the localization error (62);
* :class:`ExtendedKalmanFilter` and :class:`UnscentedKalmanFilter`.

Why not filterpy
----------------
filterpy's :class:`~filterpy.kalman.UnscentedKalmanFilter` (2.0.0) is the same algorithm:
its ``predict`` redraws the sigma points from the predicted mean and covariance, as the
UKF here does. But it runs one trajectory at a time, one Python call per step; the filters
here are small vectorised implementations that run all Monte Carlo runs at once (arrays with
a leading run axis). The test suite checks the UKF against filterpy's on the same model
(agreement to 1e-9) and both filters against the Kalman filter on a linear model.

Heading angles
--------------
The heading enters f only through cos/sin and h as z_4 = theta. The scenario
(:mod:`nlos_repro.scenario`) measures the *unwrapped* heading and the filters keep an
unwrapped heading state, so plain differences z_4 - theta_hat would do. The innovations are
nevertheless wrapped to (-pi, pi] (``wrap_heading=True``, default), which changes nothing
while the heading error stays below pi and keeps the filters correct for a measured heading
that is wrapped. Only the innovation z - z_hat is wrapped: the UKF's sigma-point deviations
h(chi_i) - z_hat are plain differences, because with the wide initial heading prior
(std pi) the sigma points span more than pi in heading and wrapping them would fold them.

Conventions
-----------
``measurements`` have shape (R, T+1, m) (Z(0), ..., Z(T) of R runs) and ``inputs`` (R, T, p)
(u(0), ..., u(T-1)). ``states[:, t]`` is the filtered estimate from Z(0..t) and
``predicted[:, t]`` the one-step prediction from Z(0..t-1) (``predicted[:, 0]`` is the prior
mean m_0); the paper's H-infinity filter (15) is a one-step predictor, so its estimates
compare with ``predicted``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from repro_core.config import require_generator
from repro_core.linsys import as_matrix, as_square, symmetrize as _sym, transpose_last as _t

from ..model import motion, motion_jacobian, output_jacobian, output_map
from ..smoothing import companion_matrices

__all__ = [
    "STATE_MODELS",
    "AdditiveGaussianModel",
    "LocalizationModel",
    "LinearGaussianModel",
    "FilterEstimates",
    "ExtendedKalmanFilter",
    "NLOSAwareExtendedKalmanFilter",
    "UnscentedKalmanFilter",
    "wrap_angle",
    "check_data",
    "pose_block_predict",
]

#: The two state models of the localization problem.
STATE_MODELS = ("pose", "augmented")

#: Default prior standard deviations of the pose (m, m, rad). The paper's x0_hat (58) has
#: the true position and a heading off by pi/2; 5 m is a belief about the position, pi
#: keeps the true heading within one standard deviation.
DEFAULT_INITIAL_POSE_STD = (5.0, 5.0, math.pi)

#: Default standard deviation q_s (ns) of the extrapolation error s~ of the smoothing model
#: (8). With coefficients summing to 0.95, holding a 10 ns NLOS bias takes innovations of
#: about 0.5 ns per step; the benchmark reports the effect of other values.
DEFAULT_BIAS_PROCESS_STD = 0.5

#: Default prior standard deviation (ns) of every entry of S(0) (prior mean zero).
DEFAULT_INITIAL_BIAS_STD = 1.0


# ============================================================================ models


class AdditiveGaussianModel:
    """Interface of a state model with additive Gaussian noise.

    x(t+1) = f(x(t), u(t)) + w(t), w ~ N(0, Q); z(t) = h(x(t)) + n(t), n ~ N(0, R);
    x(0) ~ N(m_0, P_0). Subclasses set the attributes below and implement the four
    functions, all vectorised over any leading axes.

    Attributes
    ----------
    n_states, n_outputs, n_inputs : int
    process_cov : numpy.ndarray, shape (n, n)
        Q (may be singular).
    process_noise_sqrt : numpy.ndarray, shape (n, q)
        G with Q = G G^T (used to sample w = G e, e ~ N(0, I_q)).
    noise_cov : numpy.ndarray, shape (m, m)
        R (positive definite).
    initial_mean : numpy.ndarray, shape (n,)
    initial_cov : numpy.ndarray, shape (n, n)
    position_index : tuple of int
        State entries that form the position (localization error (62), PCRLB).
    angle_outputs : tuple of int
        Output entries that are angles (their innovations are wrapped when ``wrap_angles``).
    wrap_angles : bool
    """

    n_states: int
    n_outputs: int
    n_inputs: int
    process_cov: np.ndarray
    process_noise_sqrt: np.ndarray
    noise_cov: np.ndarray
    initial_mean: np.ndarray
    initial_cov: np.ndarray
    position_index: tuple = ()
    angle_outputs: tuple = ()
    wrap_angles: bool = False

    def transition(self, states, inputs):
        """f(x, u), shape (..., n)."""
        raise NotImplementedError

    def transition_jacobian(self, states, inputs):
        """df/dx, shape (..., n, n)."""
        raise NotImplementedError

    def output(self, states):
        """h(x), shape (..., m)."""
        raise NotImplementedError

    def output_jacobian(self, states):
        """dh/dx, shape (..., m, n)."""
        raise NotImplementedError

    def innovation(self, measurements, predicted_outputs):
        """z - h, with the angle outputs wrapped to (-pi, pi] when ``wrap_angles``."""
        e = np.asarray(measurements, dtype=float) - predicted_outputs   # a new array: wrapped in place
        if self.wrap_angles and self.angle_outputs:
            for i in self.angle_outputs:
                e[..., i] = wrap_angle(e[..., i])
        return e

    @property
    def noise_whitening(self) -> np.ndarray:
        """W with W R W^T = I (inverse Cholesky factor of R)."""
        return np.linalg.inv(np.linalg.cholesky(self.noise_cov))


class LocalizationModel(AdditiveGaussianModel):
    """The robot of Section II in the bias-free or the bias-augmented state model.

    Parameters
    ----------
    kind : {"pose", "augmented"}
        State model (see the module docstring).
    receivers : array_like, shape (4, 2)
        Receiver positions (m), receiver 1 first (TDOA reference of (1)).
    c : float
        Propagation speed (m/ns).
    sigma_v : array_like, shape (3,)
        Standard deviations of v(t) of (3) (m, m, rad): Q_X = diag(sigma_v^2).
    sigma_n : array_like, shape (4,)
        Standard deviations of n(t) of (5) (ns x3, rad): R = diag(sigma_n^2).
    initial_pose : array_like, shape (3,)
        Prior mean of the pose (the paper's x0_hat of (58)).
    initial_pose_std : array_like, shape (3,), optional
        Prior standard deviations of the pose (default :data:`DEFAULT_INITIAL_POSE_STD`).
    bias_coefficients : array_like, shape (d+1,), optional
        a_0..a_d of (7)/(8); required for ``kind="augmented"``.
    bias_process_std : float, optional
        q_s (ns), the standard deviation of each component of s~ in (8), a tuning parameter
        (default :data:`DEFAULT_BIAS_PROCESS_STD`).
    initial_bias_std : float, optional
        Prior standard deviation (ns) of each entry of S(0), whose prior mean is zero
        (default :data:`DEFAULT_INITIAL_BIAS_STD`).
    wrap_heading : bool, optional
        Wrap the heading innovation to (-pi, pi] (default True).

    Notes
    -----
    The process covariance of the augmented model, diag(q_s^2 M_s M_s^T, diag(sigma_v^2)),
    is singular: the delayed copies s(t-1), ..., s(t-d) are shifted exactly.
    The TDOA output and Jacobian are :func:`nlos_repro.model.output_map` and
    :func:`~nlos_repro.model.output_jacobian`, generated from the sympy derivation.
    """

    angle_outputs = (3,)

    def __init__(self, kind, receivers, c, sigma_v, sigma_n, initial_pose, *,
                 initial_pose_std=DEFAULT_INITIAL_POSE_STD, bias_coefficients=None,
                 bias_process_std=DEFAULT_BIAS_PROCESS_STD, initial_bias_std=DEFAULT_INITIAL_BIAS_STD,
                 wrap_heading=True):
        if kind not in STATE_MODELS:
            raise ValueError(f"kind: must be one of {STATE_MODELS}, got {kind!r}")
        self.kind = kind
        self.receivers = _vector(receivers, "receivers", (4, 2))
        if len({tuple(r) for r in self.receivers.tolist()}) != 4:
            raise ValueError(f"receivers: positions must be distinct, got {self.receivers.tolist()}")
        if not (np.isfinite(c) and c > 0):
            raise ValueError(f"c: propagation speed must be positive and finite, got {c!r}")
        self.c = float(c)
        self.sigma_v = _std(sigma_v, "sigma_v", 3, allow_zero=True)
        self.sigma_n = _std(sigma_n, "sigma_n", 4, allow_zero=False)
        self.initial_pose = _vector(initial_pose, "initial_pose", (3,))
        self.initial_pose_std = _std(initial_pose_std, "initial_pose_std", 3, allow_zero=False)
        self.wrap_angles = bool(wrap_heading)
        self.n_outputs, self.n_inputs = 4, 2
        q_x = np.diag(self.sigma_v)
        if kind == "pose":
            self.bias_coefficients = None
            self.bias_process_std = None
            self.initial_bias_std = None
            self.n_bias = 0
            self.bias_matrix, bias_input = np.zeros((0, 0)), np.zeros((0, 3))
            self.process_noise_sqrt = q_x
            self.initial_mean = self.initial_pose.copy()
            self.initial_cov = np.diag(self.initial_pose_std**2)
        else:
            if bias_coefficients is None:
                raise ValueError("bias_coefficients: required for kind='augmented' (a_0..a_d of (8))")
            A_s, M_s = companion_matrices(bias_coefficients, 3, name="bias_coefficients")
            if not (np.isfinite(bias_process_std) and bias_process_std >= 0):
                raise ValueError(f"bias_process_std: must be non-negative and finite, got {bias_process_std!r}")
            if not (np.isfinite(initial_bias_std) and initial_bias_std > 0):
                raise ValueError(f"initial_bias_std: must be positive and finite, got {initial_bias_std!r}")
            self.bias_coefficients = np.asarray(bias_coefficients, dtype=float).copy()
            self.bias_process_std = float(bias_process_std)
            self.initial_bias_std = float(initial_bias_std)
            self.n_bias = A_s.shape[0]
            self.bias_matrix, bias_input = A_s, M_s
            self.process_noise_sqrt = scipy.linalg.block_diag(self.bias_process_std * bias_input, q_x)
            self.initial_mean = np.concatenate([np.zeros(self.n_bias), self.initial_pose])
            self.initial_cov = np.diag(np.concatenate([np.full(self.n_bias, self.initial_bias_std**2),
                                                       self.initial_pose_std**2]))
        self.bias_input_matrix = bias_input
        self.n_states = self.n_bias + 3
        self.process_cov = self.process_noise_sqrt @ self.process_noise_sqrt.T
        self.noise_cov = np.diag(self.sigma_n**2)
        self.position_index = (self.n_bias, self.n_bias + 1)

    @classmethod
    def from_config(cls, cfg, kind="pose", **overrides):
        """Build the model from a :class:`~nlos_repro.config.SectionV`.

        Parameters
        ----------
        cfg : SectionV
            Supplies ``receivers``, ``c``, ``sigma_v``, ``sigma_n``, ``x0_hat`` (prior mean of
            the pose) and the coefficients ``cfg.a`` (for ``kind="augmented"``).
        kind : {"pose", "augmented"}
        **overrides
            Any keyword of the constructor (e.g. ``bias_process_std``).

        Returns
        -------
        LocalizationModel
        """
        args = dict(receivers=cfg.receivers_array, c=cfg.c, sigma_v=cfg.sigma_v, sigma_n=cfg.sigma_n,
                    initial_pose=cfg.x0_hat)
        if kind == "augmented":
            args["bias_coefficients"] = cfg.a
        args.update(overrides)
        return cls(kind, **args)

    # -- layout ------------------------------------------------------------------------

    @property
    def pose_slice(self) -> slice:
        """Entries of the state that hold the pose (x, y, theta)."""
        return slice(self.n_bias, self.n_bias + 3)

    @property
    def bias_slice(self) -> slice:
        """Entries of the state that hold S (empty for the pose model)."""
        return slice(0, self.n_bias)

    def embed_poses(self, poses):
        """Full states with the given poses and zero bias entries, shape (..., n).

        The Jacobians of f and h do not depend on S, so this is all the PCRLB needs of a
        true trajectory.
        """
        poses = np.asarray(poses, dtype=float)
        if poses.shape[-1:] != (3,):
            raise ValueError(f"poses: last axis must have length 3, got shape {poses.shape}")
        out = np.zeros(poses.shape[:-1] + (self.n_states,))
        out[..., self.pose_slice] = poses
        return out

    # -- model functions ---------------------------------------------------------------

    def transition(self, states, inputs):
        """f(x, u): S -> A_s S and X -> X + B(X) u, vectorised (inputs broadcast)."""
        x = np.asarray(states, dtype=float)
        u = np.asarray(inputs, dtype=float)
        k = self.n_bias
        lead = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        out = np.empty(lead + (self.n_states,))
        if k:
            out[..., :k] = x[..., :k] @ self.bias_matrix.T
        out[..., k:] = motion(x[..., k:], u)
        return out

    def transition_jacobian(self, states, inputs):
        """df/dx = diag(A_s, I_3 + dB(theta)u/dX), shape (..., n, n)."""
        x = np.asarray(states, dtype=float)
        u = np.asarray(inputs, dtype=float)
        k = self.n_bias
        lead = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        F = np.zeros(lead + (self.n_states, self.n_states))
        if k:
            F[..., :k, :k] = self.bias_matrix
        F[..., k:, k:] = motion_jacobian(x[..., k:], u)
        return F

    def output(self, states):
        """h(x) = C(X) + D s(t), shape (..., 4)."""
        x = np.asarray(states, dtype=float)
        z = output_map(x[..., self.pose_slice], self.receivers, self.c)
        if self.n_bias:
            z[..., :3] += x[..., :3]
        return z

    def output_jacobian(self, states):
        """dh/dx = [D M_s^T, dC/dX], shape (..., 4, n)."""
        x = np.asarray(states, dtype=float)
        Hx = output_jacobian(x[..., self.pose_slice], self.receivers, self.c)
        if not self.n_bias:
            return Hx
        H = np.zeros(x.shape[:-1] + (4, self.n_states))
        H[..., :3, :3] = np.eye(3)
        H[..., self.pose_slice] = Hx
        return H


class LinearGaussianModel(AdditiveGaussianModel):
    """Linear-Gaussian model x(t+1) = F x + B u + w, z = H x + n.

    Parameters
    ----------
    F : array_like, shape (n, n)
    B : array_like, shape (n, p)
    H : array_like, shape (m, n)
    Q : array_like, shape (n, n)
        Process covariance (symmetric positive semi-definite).
    R : array_like, shape (m, m)
        Measurement covariance (symmetric positive definite).
    initial_mean : array_like, shape (n,)
    initial_cov : array_like, shape (n, n)
        Symmetric positive definite.
    position_index : sequence of int, optional
        Entries treated as the position (default: all states).
    """

    def __init__(self, F, B, H, Q, R, initial_mean, initial_cov, *, position_index=None):
        F = as_square(F, "F")
        n = F.shape[0]
        B = as_matrix(B, "B")
        if B.shape[0] != n:
            raise ValueError(f"B: expected {n} rows, got shape {B.shape}")
        H = as_matrix(H, "H")
        if H.shape[1] != n:
            raise ValueError(f"H: expected {n} columns, got shape {H.shape}")
        m = H.shape[0]
        self.F, self.B, self.H = F, B, H
        self.process_cov = _covariance(Q, "Q", n, definite=False)
        self.noise_cov = _covariance(R, "R", m, definite=True)
        self.initial_mean = _vector(initial_mean, "initial_mean", (n,))
        self.initial_cov = _covariance(initial_cov, "initial_cov", n, definite=True)
        w, V = np.linalg.eigh(self.process_cov)
        self.process_noise_sqrt = V * np.sqrt(np.clip(w, 0, None))
        self.n_states, self.n_outputs, self.n_inputs = n, m, B.shape[1]
        self.position_index = tuple(range(n)) if position_index is None else tuple(int(i) for i in position_index)

    def transition(self, states, inputs):
        """F x + B u."""
        return np.asarray(states, dtype=float) @ self.F.T + np.asarray(inputs, dtype=float) @ self.B.T

    def transition_jacobian(self, states, inputs):
        """F, broadcast to the leading shape."""
        lead = np.broadcast_shapes(np.shape(states)[:-1], np.shape(inputs)[:-1])
        return np.broadcast_to(self.F, lead + self.F.shape).copy()

    def output(self, states):
        """H x."""
        return np.asarray(states, dtype=float) @ self.H.T

    def output_jacobian(self, states):
        """H, broadcast to the leading shape."""
        return np.broadcast_to(self.H, np.shape(states)[:-1] + self.H.shape).copy()


# ============================================================================ results


@dataclass(frozen=True)
class FilterEstimates:
    """Estimates of a filter over R runs.

    Attributes
    ----------
    states : numpy.ndarray, shape (R, T+1, n)
        Filtered estimates x_hat(t | 0..t).
    predicted : numpy.ndarray, shape (R, T+1, n)
        One-step predictions x_hat(t | 0..t-1); ``predicted[:, 0]`` is the prior mean (for
        the particle filters, the mean of the initial particles).
    position_index : tuple of int
        Entries of the state holding (x, y).
    covariances, predicted_covariances : numpy.ndarray, shape (R, T+1, n, n), optional
        Filter covariances (Kalman filters with ``store_covariances=True``).
    nis : numpy.ndarray, shape (R, T+1), optional
        Normalised innovation squared e^T S^{-1} e (Kalman filters).
    ess : numpy.ndarray, shape (R, T+1), optional
        Effective sample size 1 / sum w_i^2 after the update (particle filters).
    resampled : numpy.ndarray of bool, shape (R, T+1), optional
        Whether the particle filter resampled at t.
    recovered : numpy.ndarray of bool, shape (R, T+1), optional
        Whether the hybrid particle/FIR filter declared a failure and reset at t.
    """

    states: np.ndarray
    predicted: np.ndarray
    position_index: tuple
    covariances: np.ndarray | None = None
    predicted_covariances: np.ndarray | None = None
    nis: np.ndarray | None = None
    ess: np.ndarray | None = None
    resampled: np.ndarray | None = None
    recovered: np.ndarray | None = None

    def position_error(self, true_poses, *, predicted=False):
        """Localization error E_r(t) of (62): sqrt((x - x_hat)^2 + (y - y_hat)^2).

        Parameters
        ----------
        true_poses : array_like, shape (R, T+1, >=2)
            True poses (x, y first), e.g. :attr:`nlos_repro.scenario.Scenario.states`.
        predicted : bool, optional
            Use the one-step predictions instead of the filtered estimates.

        Returns
        -------
        numpy.ndarray, shape (R, T+1)
        """
        est = self.predicted if predicted else self.states
        truth = np.asarray(true_poses, dtype=float)
        if truth.ndim != 3 or truth.shape[:2] != est.shape[:2] or truth.shape[2] < 2:
            raise ValueError(f"true_poses: expected shape {est.shape[:2] + (3,)}, got {truth.shape}")
        diff = truth[..., :2] - est[..., list(self.position_index)]
        return np.hypot(diff[..., 0], diff[..., 1])

    def average_localization_error(self, true_poses, *, predicted=False, start=1):
        """Average localization error: mean over runs and t = start..T of E_r(t) (62).

        The paper averages (62) over t = 1..t_T, hence ``start=1``.
        """
        err = self.position_error(true_poses, predicted=predicted)
        if not (0 <= int(start) < err.shape[1]):
            raise ValueError(f"start: must lie in [0, {err.shape[1] - 1}], got {start!r}")
        return float(err[:, int(start):].mean())


# ============================================================================ filters


class ExtendedKalmanFilter:
    """Extended Kalman filter, vectorised over Monte Carlo runs.

    Update with Z(t) at the prediction (Jacobian H at x_hat(t|t-1), Joseph-form covariance),
    then predict with u(t) (Jacobian F at x_hat(t|t)): the standard EKF (e.g. Simon,
    *Optimal State Estimation*, 2006, sec. 13.2). On a linear model it is the Kalman filter.

    Parameters
    ----------
    model : AdditiveGaussianModel
        E.g. ``LocalizationModel.from_config(cfg, "augmented")``.
    store_covariances : bool, optional
        Keep P(t|t) and P(t|t-1) in the result (memory R (T+1) n^2 each).
    """

    def __init__(self, model, *, store_covariances=False):
        self.model = _check_model(model)
        self.store_covariances = bool(store_covariances)

    def run(self, measurements, inputs, rng=None):
        """Filter R runs at once.

        Parameters
        ----------
        measurements : array_like, shape (R, T+1, m)
        inputs : array_like, shape (R, T, p)
        rng : None or numpy.random.Generator, optional
            Unused (the filter is deterministic); accepted for a common interface.

        Returns
        -------
        FilterEstimates
        """
        Z, U = check_data(self.model, measurements, inputs)
        require_generator(rng, optional=True)
        return _run_gaussian_filter(self.model, Z, U, self._predict, self._update, self.store_covariances)

    def _predict(self, x, P, u):
        model = self.model
        F = model.transition_jacobian(x, u)
        x = model.transition(x, u)
        P = F @ P @ _t(F) + model.process_cov
        return x, _sym(P)

    def _noise_cov(self, t):
        return self.model.noise_cov

    def _update(self, x, P, z, t):
        model = self.model
        H = model.output_jacobian(x)
        e = model.innovation(z, model.output(x))
        PHt = P @ _t(H)
        Rt = self._noise_cov(t)
        S = H @ PHt + Rt
        K = _t(np.linalg.solve(S, _t(PHt)))
        x = x + (K @ e[..., None])[..., 0]
        IKH = np.eye(model.n_states) - K @ H
        P = IKH @ P @ _t(IKH) + K @ Rt @ _t(K)
        nis = np.einsum("ri,ri->r", e, np.linalg.solve(S, e[..., None])[..., 0])
        return x, _sym(P), nis


class NLOSAwareExtendedKalmanFilter(ExtendedKalmanFilter):
    """EKF told which receivers are in NLOS at each step that discards them (the "NLOS-discarding EKF").

    The excess paths of the receivers in NLOS are treated as unknown offsets with a large
    variance ``nlos_variance`` along their measurement directions D(t)
    (:func:`nlos_repro.scenario.nlos_directions`): R(t) = R + nlos_variance D(t) D(t)^T, so
    those receivers' information along D(t) is discarded at every step. It attains the bound
    with the NLOS receivers discarded (:func:`~nlos_repro.estimators.bounds.posterior_crlb`
    with ``nuisance``); it is *not* what a perfect NLOS identifier allows, which is the
    told-episodes EKF of :mod:`nlos_repro.estimators.told` (it also uses that an excess path is
    constant over its episode).

    Parameters
    ----------
    model : AdditiveGaussianModel
    directions : array_like, shape (T+1, m, q)
        D(t) per step (zero columns for receivers in LOS).
    nlos_variance : float
        Variance of the unknown excess path (m^2): large against the noise, finite for numerics.
    store_covariances : bool, optional
    """

    def __init__(self, model, directions, *, nlos_variance=1e4, store_covariances=False):
        super().__init__(model, store_covariances=store_covariances)
        D = np.asarray(directions, dtype=float)
        m = self.model.noise_cov.shape[0]
        if D.ndim != 3 or D.shape[1] != m:
            raise ValueError(f"directions: expected shape (T+1, {m}, q), got {D.shape}")
        if not (np.isfinite(nlos_variance) and nlos_variance > 0):
            raise ValueError(f"nlos_variance: must be positive and finite, got {nlos_variance!r}")
        self._noise_covs = self.model.noise_cov + nlos_variance * D @ np.swapaxes(D, 1, 2)

    def run(self, measurements, inputs, rng=None):
        if np.shape(measurements)[1] != self._noise_covs.shape[0]:
            raise ValueError(f"measurements: {np.shape(measurements)[1]} steps, but directions cover "
                             f"{self._noise_covs.shape[0]}")
        return super().run(measurements, inputs, rng)

    def _noise_cov(self, t):
        return self._noise_covs[t]


class UnscentedKalmanFilter:
    """Unscented Kalman filter with scaled sigma points, vectorised over Monte Carlo runs.

    Scaled unscented transform of Julier (2002) / van der Merwe (2004) with the weights of
    filterpy's ``MerweScaledSigmaPoints``: lambda = alpha^2 (n + kappa) - n, sigma points
    x and x +- columns of chol((n + lambda) P), W_m0 = lambda / (n + lambda),
    W_c0 = W_m0 + 1 - alpha^2 + beta, W_i = 1 / (2 (n + lambda)). Additive noise: Q is added
    after the time update, R after the measurement transform, and the sigma points are
    redrawn from (x_hat(t|t-1), P(t|t-1)) for the update (as filterpy's ``predict`` does).
    On a linear model it is the Kalman filter.

    Parameters
    ----------
    model : AdditiveGaussianModel
    alpha, beta, kappa : float, optional
        Sigma-point parameters (default 1, 2, 0: points at +- sqrt(n) standard deviations,
        zero weight on the centre point for the mean).
    store_covariances : bool, optional
    """

    def __init__(self, model, *, alpha=1.0, beta=2.0, kappa=0.0, store_covariances=False):
        self.model = _check_model(model)
        n = self.model.n_states
        if not (np.isfinite(alpha) and alpha > 0):
            raise ValueError(f"alpha: must be positive, got {alpha!r}")
        if not np.isfinite(beta):
            raise ValueError(f"beta: must be finite, got {beta!r}")
        lam = alpha**2 * (n + kappa) - n
        if not (n + lam > 0):
            raise ValueError(f"kappa: n + lambda = alpha^2 (n + kappa) must be positive, got {n + lam!r}")
        self.alpha, self.beta, self.kappa = float(alpha), float(beta), float(kappa)
        self.spread = n + lam
        w = np.full(2 * n + 1, 0.5 / (n + lam))
        self.weights_mean = w.copy()
        self.weights_cov = w.copy()
        self.weights_mean[0] = lam / (n + lam)
        self.weights_cov[0] = lam / (n + lam) + 1 - alpha**2 + beta
        self.store_covariances = bool(store_covariances)

    def run(self, measurements, inputs, rng=None):
        """Filter R runs at once (same arguments and result as :meth:`ExtendedKalmanFilter.run`)."""
        Z, U = check_data(self.model, measurements, inputs)
        require_generator(rng, optional=True)
        return _run_gaussian_filter(self.model, Z, U, self._predict, self._update, self.store_covariances)

    def sigma_points(self, x, P):
        """Sigma points of (x, P), shape (..., 2n+1, n)."""
        L = np.linalg.cholesky(self.spread * P)
        cols = _t(L)
        return np.concatenate([x[..., None, :], x[..., None, :] + cols, x[..., None, :] - cols], axis=-2)

    def _predict(self, x, P, u):
        sig = self.model.transition(self.sigma_points(x, P), u[..., None, :])
        x = np.einsum("k,rki->ri", self.weights_mean, sig)
        d = sig - x[:, None, :]
        P = np.einsum("k,rki,rkj->rij", self.weights_cov, d, d) + self.model.process_cov
        return x, _sym(P)

    def _update(self, x, P, z, t):
        model = self.model
        sig = self.sigma_points(x, P)
        zs = model.output(sig)
        zhat = np.einsum("k,rki->ri", self.weights_mean, zs)
        dz = zs - zhat[:, None, :]  # unwrapped: sigma points may span more than pi in heading
        dx = sig - x[:, None, :]
        S = np.einsum("k,rki,rkj->rij", self.weights_cov, dz, dz) + model.noise_cov
        Pxz = np.einsum("k,rki,rkj->rij", self.weights_cov, dx, dz)
        K = _t(np.linalg.solve(S, _t(Pxz)))
        e = model.innovation(z, zhat)
        x = x + (K @ e[..., None])[..., 0]
        P = P - K @ S @ _t(K)
        nis = np.einsum("ri,ri->r", e, np.linalg.solve(S, e[..., None])[..., 0])
        return x, _sym(P), nis


# ============================================================================ functions


def wrap_angle(angle):
    """Wrap angles to (-pi, pi]."""
    angle = np.asarray(angle, dtype=float)
    return np.pi - np.mod(np.pi - angle, 2 * np.pi)


def pose_block_predict(model, x, P, u, Q):
    """EKF time update of a state [X; a] whose extra entries a are held: X <- f(X, u), a <- a.

    P <- F P F^T + Q with F = diag(dX(t+1)/dX(t), I); used by the told-episodes EKF
    (:mod:`~nlos_repro.estimators.told`) and the windowed GLR localizer
    (:mod:`~nlos_repro.estimators.glr`).

    Parameters
    ----------
    model : AdditiveGaussianModel
        The pose model (its 3 states first in x).
    x : numpy.ndarray, shape (R, n)
    P : numpy.ndarray, shape (R, n, n)
    u : numpy.ndarray, shape (R, p)
    Q : numpy.ndarray, shape (n, n) or (R, n, n)
        Process covariance of [X; a].

    Returns
    -------
    x, P, F
        The predicted mean and covariance and the Jacobian F, shape (R, n, n).
    """
    R, n = x.shape
    F = np.broadcast_to(np.eye(n), (R, n, n)).copy()
    F[:, :3, :3] = model.transition_jacobian(x[:, :3], u)
    xn = x.copy()
    xn[:, :3] = model.transition(x[:, :3], u)
    return xn, _sym(F @ P @ _t(F) + Q), F


def check_data(model, measurements, inputs):
    """Validate and return (measurements, inputs) as float arrays (R, T+1, m), (R, T, p).

    Raises
    ------
    ValueError
        Naming ``measurements`` or ``inputs`` when a shape does not fit the model or a
        value is not finite.
    """
    Z = np.asarray(measurements, dtype=float)
    if Z.ndim != 3 or Z.shape[2] != model.n_outputs or Z.shape[0] < 1 or Z.shape[1] < 1:
        raise ValueError(f"measurements: expected shape (R, T+1, {model.n_outputs}) with R, T+1 >= 1, "
                         f"got {Z.shape}")
    U = np.asarray(inputs, dtype=float)
    expected = (Z.shape[0], Z.shape[1] - 1, model.n_inputs)
    if U.shape != expected:
        raise ValueError(f"inputs: expected shape {expected} (R, T, p) to match measurements {Z.shape}, "
                         f"got {U.shape}")
    if not np.all(np.isfinite(Z)):
        raise ValueError("measurements: contain non-finite values")
    if not np.all(np.isfinite(U)):
        raise ValueError("inputs: contain non-finite values")
    return Z, U


# ============================================================================ helpers


def _run_gaussian_filter(model, Z, U, predict, update, store_covariances):
    R, T1, _ = Z.shape
    n = model.n_states
    x = np.broadcast_to(model.initial_mean, (R, n)).copy()
    P = np.broadcast_to(model.initial_cov, (R, n, n)).copy()
    states = np.empty((R, T1, n))
    predicted = np.empty((R, T1, n))
    nis = np.empty((R, T1))
    covs = np.empty((R, T1, n, n)) if store_covariances else None
    pcovs = np.empty((R, T1, n, n)) if store_covariances else None
    for t in range(T1):
        predicted[:, t] = x
        if store_covariances:
            pcovs[:, t] = P
        x, P, nis[:, t] = update(x, P, Z[:, t], t)
        states[:, t] = x
        if store_covariances:
            covs[:, t] = P
        if t < T1 - 1:
            x, P = predict(x, P, U[:, t])
    return FilterEstimates(states=states, predicted=predicted, position_index=tuple(model.position_index),
                           covariances=covs, predicted_covariances=pcovs, nis=nis)


def _check_model(model):
    if not isinstance(model, AdditiveGaussianModel):
        raise TypeError(f"model: expected an AdditiveGaussianModel (e.g. LocalizationModel), "
                        f"got {type(model).__name__}")
    return model


def _vector(value, name, shape):
    arr = np.array(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite, got {arr.tolist()}")
    return arr


def _std(value, name, length, *, allow_zero):
    arr = _vector(value, name, (length,))
    if np.any(arr < 0) or (not allow_zero and np.any(arr == 0)):
        bound = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name}: standard deviations must be {bound}, got {arr.tolist()}")
    return arr


def _covariance(value, name, size, *, definite):
    arr = as_matrix(value, name)
    if arr.shape != (size, size):
        raise ValueError(f"{name}: expected shape ({size}, {size}), got {arr.shape}")
    if not np.allclose(arr, arr.T, rtol=1e-10, atol=1e-12):
        raise ValueError(f"{name}: must be symmetric")
    w = np.linalg.eigvalsh(arr)
    tol = 1e-12 * max(1.0, float(np.abs(w).max()))
    if (definite and w.min() <= tol) or w.min() < -tol:
        kind = "positive definite" if definite else "positive semi-definite"
        raise ValueError(f"{name}: must be {kind} (smallest eigenvalue {w.min():.3g})")
    return _sym(arr)
