"""NLOS-robust localizers that detect NLOS themselves: IMM, Rao-Blackwellized PF, gated EKF.

The genie-aided :class:`~nlos_repro.estimators.kalman.NLOSAwareExtendedKalmanFilter` is told
which receivers are in NLOS; the filters here must find out from the measurements. All three
share the NLOS measurement model of :func:`nlos_repro.scenario.nlos_directions`: the excess
path b_r >= 0 (m) of receiver r adds b_r / c to every TDOA when r = 1 (the TDOA reference of
(1)) and -b_r / c to z_{r-1} otherwise, the heading is not affected:

    Z(t) = C(X(t)) + G diag(m(t)) b(t) + n(t),                                        (5)

with G the 4 x 4 matrix of :func:`nlos_gains` and m(t) in {0, 1}^4 the NLOS indicators
(1: receiver in NLOS). An NLOS reference receiver thus moves all three TDOAs, exactly as in
the scenario and the bound with the NLOS receivers discarded.

Mode model (stated, a field of :class:`~nlos_repro.config.SectionV` each)
-------------------------------------------------------------------------
Each receiver switches between LOS and NLOS by its own two-state Markov chain,
P(LOS -> NLOS) = ``p_on``, P(NLOS -> LOS) = ``p_off`` per step, independently of the other
receivers; the joint mode is the vector m(t), and the joint transition matrix is the
Kronecker product of the four 2 x 2 chains (restricted to at most ``max_nlos`` receivers in
NLOS at once, rows renormalised). With four receivers all 2^4 = 16 joint modes are
enumerated (11 with ``max_nlos=2``). In NLOS mode the excess path of the receiver is

``bias_model="random_walk"``
    a state b_r(t+1) = b_r(t) + w_r, w_r ~ N(0, ``bias_walk_std``^2), that starts from the
    prior N(``bias_mean``, ``bias_std``^2) when the receiver enters NLOS (while the receiver is
    in LOS its bias state is held at that prior and does not enter (5));
``bias_model="free"``
    a fresh offset N(``bias_mean``, ``bias_std``^2) at every step, independent over time: the
    genie's R(t) inflation along the receiver's direction (with ``bias_mean = 0`` and a large
    ``bias_std`` it *is* the genie's model).

Why the random walk: the NLOS excess paths of the scenario hold for 40-80 s; a bias state
learns the offset within a few steps of an episode and then uses the NLOS receiver again,
whereas a free offset discards that receiver's information along its direction for the
whole episode.

State layout of every hypothesis: x_a = [X; b] with the pose X = (x, y, theta) of the
bias-free model (6) and the four excess paths b (m) (optionally their rates, [X; b; rate],
``bias_rate_std > 0``); the pose prediction is the model's (3), the bias prediction adds
``bias_walk_std``^2 to each bias variance.

Filters
-------
:class:`InteractingMultipleModelFilter`
    the IMM of Blom & Bar-Shalom (1988) over the enumerated joint modes (mixing, mode-matched
    EKFs on x_a, mode probabilities); the mixing of the bias states is exact under the model
    above because a receiver's bias is reset to its prior while the receiver is in LOS;
:class:`RaoBlackwellizedParticleFilter`
    particles over the joint mode sequence, the pose and the biases marginalised by one
    EKF per particle (the mixture Kalman filter of Chen & Liu 2000; Doucet, Gordon &
    Krishnamurthy 2001), with the optimal proposal for the discrete mode (all next modes
    evaluated per particle) and systematic resampling on a low effective sample size;
:class:`GatedExtendedKalmanFilter`
    the EKF on the pose that inflates R along the direction of every receiver flagged by a
    one-sided residual test (windowed sum of the normalised innovation projected on the
    receiver's direction): the genie filter with an estimated NLOS set.

Measured on notebook 2's scenario (``SectionV()``, seed ``cfg.seed``, 100 runs, the robot steered
by its on-board EKF; filtered position RMSE pooled over t = 1..350, against the valid bound of a
localizer told the episodes, 0.272 m, :mod:`nlos_repro.estimators.told`): EKF 0.988 m (3.63x),
the EKF that discards the NLOS receivers 0.396 m (1.46x), IMM 0.468 m (1.72x), the told-episodes
EKF 0.279 m (1.02x). Over 20 random NLOS realisations (5 runs each) the mean ratio to each
realisation's valid bound is 2.25 [1.95, 2.55] for the IMM, 0.997 [0.989, 1.004] for the
told-episodes EKF. The IMM's gap is identification: per step the statistics of receivers 2 and 3
(and of 1 and 4) are nearly the same up to sign, and the windowed GLR test of
:mod:`nlos_repro.estimators.glr` measures how many steps of an episode it takes to tell them apart.
The free-offset filters are bounded below by the bound with the NLOS receivers discarded (excess
free at each step); the random-walk filters are not, and can come below it.

All three run every Monte Carlo run at once (leading run axis) and return
:class:`RobustEstimates` (a :class:`~nlos_repro.estimators.kalman.FilterEstimates` with the
NLOS probability or flag of each receiver); the states hold the pose and the estimated excess
path of each receiver (zero where a receiver is taken to be in LOS).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp

from repro_core.config import require_generator
from repro_core.linsys import symmetrize as _sym, transpose_last as _t

from .kalman import (
    AdditiveGaussianModel,
    FilterEstimates,
    LocalizationModel,
    check_data,
)
from .particle import effective_sample_size, systematic_resample

__all__ = [
    "BIAS_MODELS",
    "GatedExtendedKalmanFilter",
    "InteractingMultipleModelFilter",
    "NLOSSwitchingModel",
    "RaoBlackwellizedParticleFilter",
    "RobustEstimates",
    "joint_modes",
    "nlos_gains",
]

#: The two models of an NLOS receiver's excess path (see the module docstring).
BIAS_MODELS = ("random_walk", "free")

_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class RobustEstimates(FilterEstimates):
    """:class:`~nlos_repro.estimators.kalman.FilterEstimates` with the filter's NLOS belief.

    Attributes
    ----------
    nlos_probability : numpy.ndarray, shape (R, T+1, q)
        Posterior probability that each receiver is in NLOS at t (IMM, RBPF) or the 0/1 flag
        of the gated EKF.
    statistic : numpy.ndarray, shape (R, T+1, q), optional
        The gated EKF's windowed test statistic per receiver.
    """

    nlos_probability: np.ndarray | None = None
    statistic: np.ndarray | None = None


def nlos_gains(model):
    """The 4 x 4 matrix G mapping the receivers' excess paths (m) to the measurements (ns, rad).

    Column r is the direction of receiver r + 1: (1, 1, 1, 0) / c for the reference receiver,
    -e_{r} / c for the others; the same directions as :func:`nlos_repro.scenario.nlos_directions`.

    Parameters
    ----------
    model : LocalizationModel
        A pose model (supplies c).

    Returns
    -------
    numpy.ndarray, shape (4, 4)
    """
    if not isinstance(model, LocalizationModel):
        raise TypeError(f"model: expected a LocalizationModel, got {type(model).__name__}")
    G = np.zeros((4, 4))
    G[:3, 0] = 1.0 / model.c
    G[[0, 1, 2], [1, 2, 3]] = -1.0 / model.c
    return G


def joint_modes(n_receivers, max_nlos=None):
    """Enumerate the joint LOS/NLOS modes: rows of 0/1 (1 = NLOS), all-LOS first.

    Parameters
    ----------
    n_receivers : int
    max_nlos : int, optional
        Keep only modes with at most this many receivers in NLOS (default: all 2^q).

    Returns
    -------
    numpy.ndarray of bool, shape (M, q)
    """
    q = _positive_int(n_receivers, "n_receivers")
    max_nlos = q if max_nlos is None else max_nlos
    if int(max_nlos) != max_nlos or not 0 <= max_nlos <= q:
        raise ValueError(f"max_nlos: must be an integer in [0, {q}], got {max_nlos!r}")
    modes = [m for m in itertools.product((0, 1), repeat=q) if sum(m) <= max_nlos]
    modes.sort(key=lambda m: (sum(m), m[::-1]))
    return np.array(modes, dtype=bool)


class NLOSSwitchingModel:
    """The pose model with per-receiver Markov LOS/NLOS modes and excess-path states.

    Parameters
    ----------
    model : AdditiveGaussianModel
        The bias-free model (e.g. ``LocalizationModel.from_config(cfg, "pose")``), n states.
    gains : array_like, shape (m, q), optional
        G of (5) (default :func:`nlos_gains` of a :class:`LocalizationModel`).
    p_on, p_off : float
        Per-step probabilities LOS -> NLOS and NLOS -> LOS of each receiver, in [0, 1].
    initial_nlos_probability : float, optional
        P(receiver in NLOS at t = 0); default the stationary p_on / (p_on + p_off) (0 if both 0).
    bias_model : {"random_walk", "free"}
    bias_mean, bias_std : float
        Prior of an excess path when its receiver enters NLOS (m); ``bias_std`` > 0.
    bias_walk_std : float
        Standard deviation (m per step) of the random walk of an NLOS bias (``"random_walk"``).
    bias_rate_std, bias_rate_walk_std : float, optional
        With ``bias_rate_std > 0`` (``"random_walk"`` only) each excess path also has a rate
        state (m per step): b(t+1) = b + rate + w_b, rate(t+1) = rate + w_rate with
        w_rate ~ N(0, ``bias_rate_walk_std``^2), the rate starting from N(0, ``bias_rate_std``^2)
        when the receiver enters NLOS, so that switch-on and switch-off ramps are followed
        (default 0: no rate states).
    max_nlos : int, optional
        At most this many receivers in NLOS at once (default: no limit).

    Attributes
    ----------
    modes : numpy.ndarray of bool, shape (M, q)
    transition_matrix : numpy.ndarray, shape (M, M)
        P[i, j] = P(m(t+1) = modes[j] | m(t) = modes[i]).
    initial_probabilities : numpy.ndarray, shape (M,)
    n_states : int
        n + q (pose and biases), n + 2 q with rate states (layout [X; b; rate]).
    """

    def __init__(self, model, gains=None, *, p_on, p_off, initial_nlos_probability=None, bias_model="random_walk",
                 bias_mean=2.0, bias_std=2.0, bias_walk_std=0.1, bias_rate_std=0.0, bias_rate_walk_std=0.0,
                 max_nlos=None):
        self.model, self.gains = _model_and_gains(model, gains)
        G = self.gains
        self.n_receivers = q = G.shape[1]
        for name, p in (("p_on", p_on), ("p_off", p_off)):
            if not (np.isfinite(p) and 0.0 <= p <= 1.0):
                raise ValueError(f"{name}: must be a probability in [0, 1], got {p!r}")
        self.p_on, self.p_off = float(p_on), float(p_off)
        if initial_nlos_probability is None:
            total = self.p_on + self.p_off
            initial_nlos_probability = self.p_on / total if total > 0 else 0.0
        if not (np.isfinite(initial_nlos_probability) and 0.0 <= initial_nlos_probability <= 1.0):
            raise ValueError(f"initial_nlos_probability: must lie in [0, 1], got {initial_nlos_probability!r}")
        self.initial_nlos_probability = float(initial_nlos_probability)
        if bias_model not in BIAS_MODELS:
            raise ValueError(f"bias_model: must be one of {BIAS_MODELS}, got {bias_model!r}")
        self.bias_model = bias_model
        if not np.isfinite(bias_mean):
            raise ValueError(f"bias_mean: must be finite, got {bias_mean!r}")
        if not (np.isfinite(bias_std) and bias_std > 0):
            raise ValueError(f"bias_std: must be positive and finite, got {bias_std!r}")
        if not (np.isfinite(bias_walk_std) and bias_walk_std >= 0):
            raise ValueError(f"bias_walk_std: must be non-negative and finite, got {bias_walk_std!r}")
        self.bias_mean, self.bias_std, self.bias_walk_std = float(bias_mean), float(bias_std), float(bias_walk_std)
        for name, value in (("bias_rate_std", bias_rate_std), ("bias_rate_walk_std", bias_rate_walk_std)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be non-negative and finite, got {value!r}")
        if bias_rate_std > 0 and bias_model != "random_walk":
            raise ValueError("bias_rate_std: rate states need bias_model='random_walk'")
        self.bias_rate_std, self.bias_rate_walk_std = float(bias_rate_std), float(bias_rate_walk_std)
        k = 2 if self.bias_rate_std > 0 else 1
        # bias block: dynamics A_b, process covariance Q_b, prior mean / variance per entry
        self._bias_dynamics = np.kron(np.array([[1.0, 1.0], [0.0, 1.0]])[:k, :k], np.eye(q))
        self._bias_process = np.diag(np.repeat([self.bias_walk_std**2, self.bias_rate_walk_std**2][:k], q))
        self._bias_prior_mean = np.repeat([self.bias_mean, 0.0][:k], q)
        self._bias_prior_var = np.repeat([self.bias_std**2, self.bias_rate_std**2][:k], q)
        self.modes = joint_modes(q, max_nlos)
        chain = np.array([[1 - self.p_on, self.p_on], [self.p_off, 1 - self.p_off]])
        m = self.modes.astype(int)
        trans = np.prod(chain[m[:, None, :], m[None, :, :]], axis=-1)
        rows = trans.sum(axis=1, keepdims=True)
        if np.any(rows <= 0):
            raise ValueError("max_nlos: a mode has no admissible successor (p_off = 0 with the mode set restricted)")
        self.transition_matrix = trans / rows
        p0 = self.initial_nlos_probability
        init = np.prod(np.where(self.modes, p0, 1 - p0), axis=1)
        if init.sum() <= 0:
            raise ValueError("initial_nlos_probability: no admissible initial mode (1 with max_nlos < q)")
        self.initial_probabilities = init / init.sum()
        n = model.n_states
        self.n_states = n + k * q
        self.initial_mean = np.concatenate([model.initial_mean, self._bias_prior_mean])
        self.initial_cov = np.zeros((self.n_states, self.n_states))
        self.initial_cov[:n, :n] = model.initial_cov
        self.initial_cov[n:, n:] = np.diag(self._bias_prior_var)

    @classmethod
    def from_config(cls, cfg, model=None, **overrides):
        """Build from the ``nlos_*`` mode fields of a :class:`~nlos_repro.config.SectionV`.

        Parameters
        ----------
        cfg : SectionV
            ``nlos_p_on``, ``nlos_p_off``, ``nlos_bias_model``, ``nlos_bias_mean``,
            ``nlos_bias_std``, ``nlos_bias_walk_std``, ``nlos_bias_rate_std``,
            ``nlos_bias_rate_walk_std``, ``nlos_max_simultaneous``.
        model : AdditiveGaussianModel, optional
            Default: the pose model of :func:`nlos_repro.localization.baseline_model`.
        **overrides
            Any keyword of the constructor.
        """
        if model is None:
            model = LocalizationModel.from_config(cfg, "pose", initial_pose_std=cfg.prior_pose_std)
        args = {"p_on": cfg.nlos_p_on, "p_off": cfg.nlos_p_off, "bias_model": cfg.nlos_bias_model,
                "bias_mean": cfg.nlos_bias_mean, "bias_std": cfg.nlos_bias_std,
                "bias_walk_std": cfg.nlos_bias_walk_std, "bias_rate_std": cfg.nlos_bias_rate_std,
                "bias_rate_walk_std": cfg.nlos_bias_rate_walk_std, "max_nlos": cfg.nlos_max_simultaneous}
        args.update(overrides)
        return cls(model, **args)

    # -- hypothesis-conditioned EKF on [X; b], vectorised over any leading axes -------------

    def predict(self, x, P, u):
        """Time update of [X; b(; rate)]: X by the model's (3), the bias block by A_b, + Q_b."""
        n = self.model.n_states
        A = self._bias_dynamics
        pose = x[..., :n]
        F = self.model.transition_jacobian(pose, u)
        xp = np.concatenate([self.model.transition(pose, u), x[..., n:] @ A.T], axis=-1)
        Pn = np.empty(np.broadcast_shapes(P.shape, F.shape[:-2] + P.shape[-2:]))
        Pn[..., :n, :n] = F @ P[..., :n, :n] @ _t(F) + self.model.process_cov
        Pn[..., :n, n:] = F @ P[..., :n, n:] @ A.T
        Pn[..., n:, :n] = _t(Pn[..., :n, n:])
        Pn[..., n:, n:] = A @ P[..., n:, n:] @ A.T + self._bias_process
        return xp, _sym(Pn)

    def innovation_terms(self, x, P, z, mask):
        """Innovation e, its covariance S and the Jacobian H of (5) under the NLOS mask."""
        n, q = self.model.n_states, self.n_receivers
        pose = x[..., :n]
        Gm = self.gains * mask[..., None, :]
        Hx = self.model.output_jacobian(pose)
        lead = np.broadcast_shapes(Hx.shape[:-2], Gm.shape[:-2])
        parts = [np.broadcast_to(Hx, lead + Hx.shape[-2:]), np.broadcast_to(Gm, lead + Gm.shape[-2:])]
        if self.n_states > n + q:
            parts.append(np.zeros(lead + (Gm.shape[-2], self.n_states - n - q)))
        H = np.concatenate(parts, axis=-1)
        zhat = self.model.output(pose) + (Gm @ x[..., n:n + q, None])[..., 0]
        e = self.model.innovation(z, zhat)
        S = H @ P @ _t(H) + self.model.noise_cov
        return e, _sym(S), H

    def update(self, x, P, z, mask):
        """Measurement update under the NLOS mask; returns (x, P, log-likelihood of z)."""
        e, S, H = self.innovation_terms(x, P, z, mask)
        L = np.linalg.cholesky(S)
        PHt = P @ _t(H)
        K = _t(np.linalg.solve(S, _t(PHt)))
        x = x + (K @ e[..., None])[..., 0]
        IKH = np.eye(self.n_states) - K @ H
        P = IKH @ P @ _t(IKH) + K @ self.model.noise_cov @ _t(K)
        return x, _sym(P), _gaussian_loglik(e, L)

    def loglik(self, x, P, z, mask):
        """Log-likelihood of z under the NLOS mask (no update)."""
        e, S, _ = self.innovation_terms(x, P, z, mask)
        return _gaussian_loglik(e, np.linalg.cholesky(S))

    def mode_loglik(self, x, P, z, masks):
        """Log-likelihood of z under every NLOS mask at once, shape (..., K).

        The numbers of ``loglik(x[..., None, :], P[..., None, :, :], z[..., None, :], masks)``
        (up to rounding), without one H P H^T per mode: with M_k = G diag(mask_k),
        S_k = Hx Pxx Hx^T + V M_k^T + M_k V^T + M_k Pbb M_k^T + R (V = Hx Pxb), the mode
        terms as two matrix products over all particles, and the Gaussian density by an
        unrolled Cholesky factorisation (:func:`_gaussian_loglik_cov`).

        Parameters
        ----------
        x : numpy.ndarray, shape (..., n_states)
        P : numpy.ndarray, shape (..., n_states, n_states)
        z : numpy.ndarray, shape broadcastable to (..., m)
        masks : numpy.ndarray, shape (K, q)
            NLOS masks (0/1) of the modes.
        """
        n, q = self.model.n_states, self.n_receivers
        lead = x.shape[:-1]
        pose = x[..., :n]
        Hx = self.model.output_jacobian(pose)                                  # (..., m, n)
        A = Hx @ P[..., :n, :n] @ _t(Hx)
        V = Hx @ P[..., :n, n:n + q]                                           # (..., m, q)
        M = self.gains * np.asarray(masks, dtype=float)[:, None, :]            # (K, m, q)
        K, m = M.shape[:2]
        Mt = M.transpose(2, 0, 1).reshape(q, K * m)                            # [b, (k, j)] = M[k, j, b]
        T2 = np.moveaxis((V.reshape(-1, q) @ Mt).reshape(lead + (m, K, m)), -2, -3)   # V M_k^T, (..., K, m, m)
        W = np.einsum("kib,kjc->bckij", M, M).reshape(q * q, K * m * m)
        T4 = (P[..., n:n + q, n:n + q].reshape(-1, q * q) @ W).reshape(lead + (K, m, m))
        S = A[..., None, :, :] + T2 + _t(T2) + T4 + self.model.noise_cov
        zhat = self.model.output(pose)[..., None, :] + (x[..., n:n + q].reshape(-1, q) @ Mt).reshape(lead + (K, m))
        e = self.model.innovation(np.asarray(z, dtype=float)[..., None, :], zhat)
        return _gaussian_loglik_cov(e, S)

    def reset_bias(self, x, P, which):
        """Set the biases of the receivers in ``which`` (bool, (..., q)) to their prior, uncorrelated."""
        n = self.model.n_states
        which = np.asarray(which, dtype=bool)
        k = (self.n_states - n) // self.n_receivers
        which = np.concatenate([which] * k, axis=-1)
        lead = np.broadcast_shapes(x.shape[:-1], which.shape[:-1])
        which = np.broadcast_to(which, lead + which.shape[-1:])
        keep = np.concatenate([np.ones(lead + (n,), dtype=bool), ~which], axis=-1)
        prior = np.concatenate([np.zeros(n), self._bias_prior_mean])
        x = np.where(keep, np.broadcast_to(x, lead + x.shape[-1:]), prior)
        P = P * (keep[..., :, None] & keep[..., None, :])
        idx = np.arange(n, self.n_states)
        P[..., idx, idx] += which * self._bias_prior_var
        return x, P

    def before_update(self, x, P):
        """``"free"``: every bias is a fresh draw from its prior at each step."""
        if self.bias_model == "free":
            return self.reset_bias(x, P, np.ones(self.n_receivers, dtype=bool))
        return x, P

    def after_update(self, x, P, mask):
        """``"random_walk"``: the biases of receivers in LOS are held at their prior."""
        if self.bias_model == "random_walk":
            return self.reset_bias(x, P, ~np.asarray(mask, dtype=bool))
        return x, P

    def output_state(self, x, mask):
        """Pose and the excess path of each receiver (zero where the hypothesis says LOS)."""
        n = self.model.n_states
        bias = x[..., n:n + self.n_receivers] * mask
        pose = np.broadcast_to(x[..., :n], bias.shape[:-1] + (n,))
        return np.concatenate([pose, bias], axis=-1)


class InteractingMultipleModelFilter:
    """IMM filter over the joint LOS/NLOS modes (Blom & Bar-Shalom 1988), vectorised over runs.

    Per step t >= 1, with mode probabilities mu_i(t-1) and mode-matched estimates
    (x_i, P_i): predicted mode probabilities c_j = sum_i p_ij mu_i, mixing weights
    mu_{i|j} = p_ij mu_i / c_j, mixed (x0_j, P0_j) (moment matching), the EKF time update of
    each mode with u(t-1), its update with Z(t) under mode j's NLOS mask and likelihood L_j,
    and mu_j(t) proportional to c_j L_j. The output is the moment-matched combination; the
    one-step prediction is sum_j c_j x_j(t|t-1).

    Parameters
    ----------
    switching : NLOSSwitchingModel
    """

    def __init__(self, switching):
        if not isinstance(switching, NLOSSwitchingModel):
            raise TypeError(f"switching: expected an NLOSSwitchingModel, got {type(switching).__name__}")
        self.switching = switching

    @property
    def n_modes(self) -> int:
        """Number of enumerated joint modes M."""
        return self.switching.modes.shape[0]

    def run(self, measurements, inputs, rng=None, *, forced_modes=None):
        """Filter R runs at once.

        Parameters
        ----------
        measurements : array_like, shape (R, T+1, m)
        inputs : array_like, shape (R, T, p)
        rng : None or numpy.random.Generator, optional
            Unused (deterministic); accepted for a common interface.
        forced_modes : array_like of bool, shape (T+1, q), optional
            Force the mode probabilities onto the given NLOS set at each step (a genie IMM,
            used by the tests and as the floor of the filter); the set must be in the mode set.

        Returns
        -------
        RobustEstimates
            States (R, T+1, n+q): the pose and the expected excess path of each receiver.
        """
        sw = self.switching
        Z, U = check_data(sw.model, measurements, inputs)
        require_generator(rng, optional=True)
        R, T1, _ = Z.shape
        modes, Pi = sw.modes, sw.transition_matrix
        M, N = modes.shape[0], sw.n_states
        forced = None if forced_modes is None else _forced_indices(forced_modes, modes, T1)
        mask = modes.astype(float)
        x = np.broadcast_to(sw.initial_mean, (R, M, N)).copy()
        P = np.broadcast_to(sw.initial_cov, (R, M, N, N)).copy()
        mu = np.broadcast_to(sw.initial_probabilities, (R, M)).copy()
        n_out = sw.model.n_states + sw.n_receivers
        states = np.empty((R, T1, n_out))
        predicted = np.empty((R, T1, n_out))
        prob = np.empty((R, T1, sw.n_receivers))
        for t in range(T1):
            if t == 0:
                c = mu
            else:
                c = mu @ Pi
                num = mu[:, :, None] * Pi[None]
                with np.errstate(invalid="ignore", divide="ignore"):
                    w = np.where(c[:, None, :] > 0, num / c[:, None, :], mu[:, :, None])
                x0 = np.einsum("rij,rin->rjn", w, x)
                dx = x[:, :, None, :] - x0[:, None, :, :]
                P0 = np.einsum("rij,rinm->rjnm", w, P) + np.einsum("rij,rijn,rijm->rjnm", w, dx, dx)
                x, P = sw.predict(x0, _sym(P0), U[:, t - 1][:, None, :])
            if forced is not None:
                c = np.zeros((R, M))
                c[:, forced[t]] = 1.0
            predicted[:, t] = np.einsum("rj,rjn->rn", c, sw.output_state(x, mask))
            x, P = sw.before_update(x, P)
            x, P, ll = sw.update(x, P, Z[:, t][:, None, :], mask)
            with np.errstate(divide="ignore"):
                logw = np.log(c) + ll
            mu = np.exp(logw - logsumexp(logw, axis=1, keepdims=True))
            states[:, t] = np.einsum("rj,rjn->rn", mu, sw.output_state(x, mask))
            prob[:, t] = mu @ mask
            x, P = sw.after_update(x, P, modes[None])
        return RobustEstimates(states=states, predicted=predicted, position_index=tuple(sw.model.position_index),
                               nlos_probability=prob)


class RaoBlackwellizedParticleFilter:
    """Rao-Blackwellized (mixture Kalman) particle filter over the joint mode sequence.

    Each particle carries a mode history (its current joint mode) and an EKF on [X; b]
    conditioned on it: the pose and the biases are marginalised per particle. Per step: EKF
    time update of every particle, the likelihood L_k of Z(t) under every mode k, the optimal
    proposal q(k) proportional to p(k | mode of the particle) L_k, weight update by
    sum_k p(k | .) L_k, the EKF update under the drawn mode, and systematic resampling when
    the effective sample size falls below ``resample_threshold * N``.

    Parameters
    ----------
    switching : NLOSSwitchingModel
    n_particles : int
        Number of particles N per run (>= 1).
    resample_threshold : float, optional
        In [0, 1] (default 0.5).
    """

    def __init__(self, switching, n_particles, *, resample_threshold=0.5):
        if not isinstance(switching, NLOSSwitchingModel):
            raise TypeError(f"switching: expected an NLOSSwitchingModel, got {type(switching).__name__}")
        self.switching = switching
        self.n_particles = _positive_int(n_particles, "n_particles")
        if not (np.isfinite(resample_threshold) and 0 <= resample_threshold <= 1):
            raise ValueError(f"resample_threshold: must lie in [0, 1], got {resample_threshold!r}")
        self.resample_threshold = float(resample_threshold)

    def run(self, measurements, inputs, rng):
        """Filter R runs at once; every random draw comes from ``rng``.

        Returns
        -------
        RobustEstimates
            States (R, T+1, n+q) as for the IMM; ``ess`` and ``resampled`` filled in.
        """
        require_generator(rng)
        sw = self.switching
        Z, U = check_data(sw.model, measurements, inputs)
        R, T1, _ = Z.shape
        Np, N = self.n_particles, sw.n_states
        modes, logPi = sw.modes, _log(sw.transition_matrix)
        mask_all = modes.astype(float)
        x = np.broadcast_to(sw.initial_mean, (R, Np, N)).copy()
        P = np.broadcast_to(sw.initial_cov, (R, Np, N, N)).copy()
        logw = np.full((R, Np), -math.log(Np))
        mode = None
        n_out = sw.model.n_states + sw.n_receivers
        states = np.empty((R, T1, n_out))
        predicted = np.empty((R, T1, n_out))
        prob = np.empty((R, T1, sw.n_receivers))
        ess = np.empty((R, T1))
        resampled = np.zeros((R, T1), dtype=bool)
        rows = np.arange(R)[:, None]
        for t in range(T1):
            if t == 0:
                logprior = np.broadcast_to(_log(sw.initial_probabilities), (R, Np, modes.shape[0]))
            else:
                x, P = sw.predict(x, P, U[:, t - 1][:, None, :])
                logprior = logPi[mode]
            w = np.exp(logw)
            prior_k = np.exp(logprior)
            predicted[:, t] = np.einsum("rp,rpk,rpkn->rn", w, prior_k,
                                        sw.output_state(x[:, :, None, :], mask_all[None, None]))
            x, P = sw.before_update(x, P)
            ll = sw.mode_loglik(x, P, Z[:, t][:, None, :], mask_all)
            logq = logprior + ll
            lognorm = logsumexp(logq, axis=-1)
            q = np.exp(logq - lognorm[..., None])
            cdf = np.cumsum(q, axis=-1)
            cdf[..., -1] = 1.0
            mode = np.minimum((rng.random((R, Np))[..., None] > cdf).sum(axis=-1), modes.shape[0] - 1)
            x, P, _ = sw.update(x, P, Z[:, t][:, None, :], mask_all[mode])
            logw = logw + lognorm
            logw -= logsumexp(logw, axis=1, keepdims=True)
            w = np.exp(logw)
            states[:, t] = np.einsum("rp,rpn->rn", w, sw.output_state(x, mask_all[mode]))
            prob[:, t] = np.einsum("rp,rpq->rq", w, mask_all[mode])
            ess[:, t] = effective_sample_size(w)
            x, P = sw.after_update(x, P, modes[mode])
            low = ess[:, t] < self.resample_threshold * Np
            if np.any(low):
                idx = systematic_resample(w[low], rng)
                r = rows[low]
                x[low], P[low], mode[low] = x[r, idx], P[r, idx], mode[r, idx]
                logw[low] = -math.log(Np)
                resampled[low, t] = True
        return RobustEstimates(states=states, predicted=predicted, position_index=tuple(sw.model.position_index),
                               ess=ess, resampled=resampled, nlos_probability=prob)


class GatedExtendedKalmanFilter:
    """EKF with per-receiver NLOS detection by a one-sided windowed residual test.

    At each step, with the predicted estimate and the LOS innovation covariance
    S0 = H P H^T + R, the normalised projection of the innovation e on receiver r's
    direction g_r (column r of :func:`nlos_gains`),

        u_r(t) = g_r^T S0^{-1} e / sqrt(g_r^T S0^{-1} g_r),

    is N(0, 1) under LOS and has a positive mean under an excess path (the one-sided test of
    the GLR for a bias along g_r). The statistic is the sum of u_r over the last ``window``
    steps divided by sqrt(window) (fewer at the start); a receiver is flagged while it exceeds
    ``threshold`` (at most ``max_flagged`` receivers, the largest statistics first), and the
    update uses R(t) = R + ``nlos_variance`` G_f G_f^T over the flagged columns: the genie
    filter of :class:`~nlos_repro.estimators.kalman.NLOSAwareExtendedKalmanFilter` with an
    estimated NLOS set. ``threshold = inf`` gives the EKF.

    Parameters
    ----------
    model : AdditiveGaussianModel
        The bias-free model.
    threshold : float
        Gate on the windowed statistic (standard-normal units under LOS); may be ``inf``.
    window : int
        Number of steps summed (>= 1).
    gains : array_like, shape (m, q), optional
        Default :func:`nlos_gains`.
    nlos_variance : float, optional
        Variance (m^2) of a flagged excess path (default 1e4, as the genie).
    max_flagged : int, optional
        At most this many flagged receivers per step (default q).
    """

    def __init__(self, model, threshold, window, *, gains=None, nlos_variance=1e4, max_flagged=None):
        self.model, self.gains = _model_and_gains(model, gains)
        G = self.gains
        if np.isnan(threshold):
            raise ValueError("threshold: must not be NaN")
        self.threshold = float(threshold)
        self.window = _positive_int(window, "window")
        if not (np.isfinite(nlos_variance) and nlos_variance > 0):
            raise ValueError(f"nlos_variance: must be positive and finite, got {nlos_variance!r}")
        self.nlos_variance = float(nlos_variance)
        q = G.shape[1]
        max_flagged = q if max_flagged is None else max_flagged
        if int(max_flagged) != max_flagged or not 0 <= max_flagged <= q:
            raise ValueError(f"max_flagged: must be an integer in [0, {q}], got {max_flagged!r}")
        self.max_flagged = int(max_flagged)

    def run(self, measurements, inputs, rng=None):
        """Filter R runs at once (same arguments as :meth:`ExtendedKalmanFilter.run`).

        Returns
        -------
        RobustEstimates
            States (R, T+1, n) (the pose), ``nlos_probability`` the 0/1 flags, ``statistic``.
        """
        model = self.model
        Z, U = check_data(model, measurements, inputs)
        require_generator(rng, optional=True)
        R, T1, _ = Z.shape
        n, q, W = model.n_states, self.gains.shape[1], self.window
        G = self.gains
        x = np.broadcast_to(model.initial_mean, (R, n)).copy()
        P = np.broadcast_to(model.initial_cov, (R, n, n)).copy()
        states, predicted = np.empty((R, T1, n)), np.empty((R, T1, n))
        flags_out, stat_out, nis = np.empty((R, T1, q)), np.empty((R, T1, q)), np.empty((R, T1))
        ring = np.zeros((R, W, q))
        for t in range(T1):
            predicted[:, t] = x
            H = model.output_jacobian(x)
            e = model.innovation(Z[:, t], model.output(x))
            PHt = P @ _t(H)
            S0 = _sym(H @ PHt + model.noise_cov)
            Sig = np.linalg.solve(S0, G[None])  # S0^-1 G, (R, m, q)
            u = np.einsum("rmq,rm->rq", Sig, e) / np.sqrt(np.einsum("mq,rmq->rq", G, Sig))
            ring[:, t % W] = u
            stat = ring.sum(axis=1) / math.sqrt(min(t + 1, W))
            flags = stat > self.threshold
            if self.max_flagged < q:
                rank = np.argsort(np.argsort(-stat, axis=1), axis=1)
                flags &= rank < self.max_flagged
            Gf = G * flags[:, None, :]
            Rt = model.noise_cov + self.nlos_variance * Gf @ _t(Gf)
            S = _sym(H @ PHt + Rt)
            K = _t(np.linalg.solve(S, _t(PHt)))
            x = x + (K @ e[..., None])[..., 0]
            IKH = np.eye(n) - K @ H
            P = _sym(IKH @ P @ _t(IKH) + K @ Rt @ _t(K))
            nis[:, t] = np.einsum("ri,ri->r", e, np.linalg.solve(S, e[..., None])[..., 0])
            states[:, t], flags_out[:, t], stat_out[:, t] = x, flags, stat
            if t < T1 - 1:
                F = model.transition_jacobian(x, U[:, t])
                x = model.transition(x, U[:, t])
                P = _sym(F @ P @ _t(F) + model.process_cov)
        return RobustEstimates(states=states, predicted=predicted, position_index=tuple(model.position_index),
                               nis=nis, nlos_probability=flags_out, statistic=stat_out)


# ============================================================================ helpers


def _gaussian_loglik(e, L):
    """log N(e; 0, L L^T) from the Cholesky factor L, over leading axes."""
    y = np.linalg.solve(L, e[..., None])[..., 0]
    logdet = 2.0 * np.sum(np.log(np.diagonal(L, axis1=-2, axis2=-1)), axis=-1)
    return -0.5 * (np.sum(y * y, axis=-1) + logdet + e.shape[-1] * _LOG_2PI)


def _gaussian_loglik_cov(e, S):
    """log N(e; 0, S) over leading axes for small S: Cholesky unrolled over the m x m entries.

    The same numbers as :func:`_gaussian_loglik` of ``np.linalg.cholesky(S)`` up to rounding,
    with one vector operation per entry instead of one LAPACK call per matrix.
    """
    m = S.shape[-1]
    L = [[None] * m for _ in range(m)]
    y = [None] * m
    quad = 0.0
    logdet = 0.0
    for j in range(m):
        d = S[..., j, j] - sum(L[j][k] * L[j][k] for k in range(j)) if j else S[..., j, j]
        if not np.all(d > 0):
            raise np.linalg.LinAlgError("Matrix is not positive definite")
        ljj = np.sqrt(d)
        L[j][j] = ljj
        for i in range(j + 1, m):
            L[i][j] = ((S[..., i, j] - sum(L[i][k] * L[j][k] for k in range(j))) if j else S[..., i, j]) / ljj
        y[j] = ((e[..., j] - sum(L[j][k] * y[k] for k in range(j))) if j else e[..., j]) / ljj
        quad = quad + y[j] * y[j]
        logdet = logdet + np.log(ljj)
    return -0.5 * (quad + 2.0 * logdet + m * _LOG_2PI)


def _forced_indices(forced_modes, modes, T1):
    f = np.asarray(forced_modes)
    if f.shape != (T1, modes.shape[1]):
        raise ValueError(f"forced_modes: expected shape ({T1}, {modes.shape[1]}), got {f.shape}")
    f = f.astype(bool)
    match = np.all(f[:, None, :] == modes[None], axis=-1)
    if not np.all(match.any(axis=1)):
        raise ValueError("forced_modes: a forced NLOS set is not in the mode set (max_nlos)")
    return match.argmax(axis=1)


def _log(p):
    with np.errstate(divide="ignore"):
        return np.log(p)


def _model_and_gains(model, gains):
    """The model checked and the NLOS gain matrix G of (5) (default :func:`nlos_gains`) checked."""
    if not isinstance(model, AdditiveGaussianModel):
        raise TypeError(f"model: expected an AdditiveGaussianModel, got {type(model).__name__}")
    G = nlos_gains(model) if gains is None else np.array(gains, dtype=float)
    if G.ndim != 2 or G.shape[0] != model.n_outputs or G.shape[1] < 1 or not np.all(np.isfinite(G)):
        raise ValueError(f"gains: expected a finite ({model.n_outputs}, q) matrix, got shape {G.shape}")
    return model, G


def _positive_int(value, name):
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name}: must be a positive integer, got {value!r}")
    return int(value)
