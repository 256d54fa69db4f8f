"""Regularized particle filter and the hybrid particle/FIR filter: the baseline of ref. [7].

The H-infinity paper compares its filter with "the particle filter in [7]": Pak, Ahn,
Shmaliy & Lim, "Improving reliability of particle filter-based localization in wireless
sensor networks via hybrid particle/FIR filtering", IEEE Trans. Ind. Informatics 11(5),
2015. That paper's text is not available here, only its idea: a regularized particle filter
(RPF) whose failures are detected and recovered by resetting it from the estimate of a
finite impulse response (FIR, finite-memory) filter. This module implements

:class:`RegularizedParticleFilter`
    the post-regularized particle filter of Musso, Oudjane & Le Gland, "Improving
    regularised particle filters", in *Sequential Monte Carlo Methods in Practice*
    (Doucet, de Freitas, Gordon, eds.), Springer 2001, ch. 12: SIR with the transition
    prior as proposal; when the effective sample size 1 / sum w_i^2 falls below
    ``resample_threshold * N``, systematic resampling (Kitagawa 1996; :func:`systematic_resample`)
    followed by a jitter x_i <- x_i + h D e_i, e_i ~ N(0, I_n), D D^T = the weighted
    empirical covariance of the particles before resampling (Cholesky), and the bandwidth
    :func:`rpf_bandwidth` h = A N^(-1/(n+4)), A = (4/(n+2))^(1/(n+4)), optimal for a
    Gaussian kernel and a Gaussian target. With ``regularize=False`` it is the plain SIR
    (bootstrap) filter;
:class:`HybridParticleFIRFilter`
    the same filter with a failure detector and an FIR reset, *following the idea of [7]
    only* (the detector and the FIR are our choices, documented below).

Failure detection and recovery (our reading of [7])
---------------------------------------------------
At each update the filter computes, for every particle, the normalised residual
d_i = (z - h(x_i))^T R^{-1} (z - h(x_i)). If even the best particle is implausible,
min_i d_i > chi2_m^{-1}(1 - ``failure_probability``) (m = 4 outputs), no particle explains
Z(t): the likelihood has collapsed and the filter is declared failed. It is then reset:
the pose entries of all particles are drawn from N(X_fir, P_fir) given by
:func:`finite_memory_pose_estimate` on the last K = ``window`` measurements and the known
inputs, bias entries (augmented model) are resampled by the current weights, and the
weights are set uniform. (The FIR estimate already uses Z(t), so Z(t) is not applied again.)

:func:`finite_memory_pose_estimate` is a finite-memory (FIR-type) weighted least-squares
smoother of the bias-free model over the window: it minimises

    sum_j |Z(j) - C(X_j)|^2_{R^{-1}} + sum_j |X_{j+1} - X_j - B(X_j) u(j)|^2_{Q_X^{-1}}

over the K poses of the window by Gauss-Newton (Levenberg-damped), started from a grid
search of the TDOA misfit over the room at each time and the measured heading. It uses no
prior and nothing from the particle filter, which is what makes it a recovery device.

Kernel bandwidth (issue 10, item 6)
-----------------------------------
``bandwidth_scale`` multiplies Musso's h, and ``kernel_scales`` gives one factor per state
dimension (kernel covariance h^2 diag(k) Sigma diag(k)). The configured baseline
(:func:`configured_particle_filter`, ``SectionV.pf_bandwidth_scale``) uses 0.3 x h, because
Musso's h, optimal for a unimodal Gaussian posterior, breaks the filter on the 15-state
bias-augmented model. Measured with :func:`nlos_repro.sweeps.pf_bandwidth_study` (10 runs,
1000 particles, seed ``cfg.seed``, on 2026-12-15): on data whose bias is drawn from the
smoothing model (8) itself, so that the augmented model is exact and its PCRLB (0.397 m
filtered) a bound, the EKF has RMSE/PCRLB 1.00, the PF 4.24 with Musso's h, 1.25 with
0.3 h and 1.22 without jitter; on the scenario's NLOS episodes 6.61, 2.75 and 2.65 (EKF
2.48). Factors 0.1-0.5 were indistinguishable within the Monte Carlo error in a 10-run
screen; the pose-model PF does not respond to the factor. The effective sample size after
the update is about 1.4 % of N whatever the kernel and N (14 of 1000, 40 of 3000, 129 of
10000 on the augmented model): the likelihood is much narrower than the one-step predicted
cloud (PCRLB filtered 0.40 m against predicted 1.47 m), so every step resamples and the
low ESS is a property of the problem, not of the tuning; more particles (3000, 10000) did not
lower the RMSE. The ``resample_threshold`` therefore changes nothing at 0.1 to 1.

Why the hybrid PF/FIR diverged on the augmented model
-----------------------------------------------------
:func:`nlos_repro.sweeps.hybrid_divergence_study` (20 runs, 1000 particles, seed
``cfg.seed``): with Musso's h the RMSE is 1.75 m and the worst run 2.62 m; 78 % of the steps
with E_r > 3 m fall in NLOS episodes, and the estimated bias s(t) is off by 5.0 ns on
average even in LOS (9.5 ns in NLOS): the kernel, applied at every step, makes the 12 bias
states wander along the weakly observable bias/position direction, and the position takes
up the difference. The FIR recovery cannot help, because the failure test asks whether
*some* particle explains Z(t), and with a diffuse bias cloud one always does (1.35 resets
per run, most at t = 0). With 0.3 h: RMSE 1.09 m, worst run 1.32 m, bias error 1.5 ns in LOS.

All arrays carry the Monte Carlo run axis in front: particles are (R, N, n), and every
random draw comes from the explicit :class:`numpy.random.Generator` passed to ``run``.
"""

from __future__ import annotations

import numpy as np
from scipy.special import logsumexp
from scipy.stats import chi2

from repro_core.config import require_generator
from repro_core.linsys import symmetrize as _sym, transpose_last as _t

from ..model import motion, motion_jacobian, output_jacobian, output_map
from .kalman import AdditiveGaussianModel, FilterEstimates, LocalizationModel, check_data, wrap_angle

__all__ = [
    "RegularizedParticleFilter",
    "HybridParticleFIRFilter",
    "systematic_resample",
    "rpf_bandwidth",
    "effective_sample_size",
    "finite_memory_pose_estimate",
    "configured_particle_filter",
    "DEFAULT_PARTICLES",
    "DEFAULT_RESAMPLE_THRESHOLD",
]

#: Default number of particles.
DEFAULT_PARTICLES = 1000

#: Default resampling threshold: resample when ESS < 0.5 N.
DEFAULT_RESAMPLE_THRESHOLD = 0.5


class RegularizedParticleFilter:
    """Post-regularized particle filter (Musso, Oudjane & Le Gland 2001), vectorised over runs.

    Parameters
    ----------
    model : AdditiveGaussianModel
        E.g. ``LocalizationModel.from_config(cfg, "pose")``.
    n_particles : int, optional
        Number of particles N (default 1000).
    resample_threshold : float, optional
        Resample when ESS < ``resample_threshold * N`` (0 never, 1 always; default 0.5).
    regularize : bool, optional
        Gaussian-kernel regularization after each resampling (default True); False gives
        the SIR/bootstrap filter with systematic resampling.
    bandwidth_scale : float, optional
        Multiplier of the optimal bandwidth :func:`rpf_bandwidth` (default 1; Musso et al.
        suggest smaller values for multimodal posteriors).
    jitter : float, optional
        Relative diagonal loading of the empirical covariance before its Cholesky
        factorisation (default 1e-9 of its mean diagonal).
    kernel_scales : array_like, shape (n,), optional
        Per-dimension factors k_i of the kernel: the jitter is h diag(k) D e, so the kernel
        covariance is h^2 diag(k) Sigma diag(k) (Sigma the weighted sample covariance).
        Default: all ones (Musso's kernel). Dimensions with k_i = 0 are not jittered, and the
        optimal bandwidth h of :func:`rpf_bandwidth` is taken for the number of jittered
        dimensions (the Musso kernel of their marginal).

    Notes
    -----
    Per step t: propagate x_i <- f(x_i, u(t-1)) + G e_i (t >= 1; x_i ~ N(m_0, P_0) at
    t = 0), record the predicted estimate sum_i w_i x_i, weight by the Gaussian likelihood of
    Z(t), record the filtered estimate, then resample/regularize if the ESS is low.
    """

    _has_recovery = False

    def __init__(self, model, n_particles=DEFAULT_PARTICLES, *, resample_threshold=DEFAULT_RESAMPLE_THRESHOLD,
                 regularize=True, bandwidth_scale=1.0, jitter=1e-9, kernel_scales=None):
        if not isinstance(model, AdditiveGaussianModel):
            raise TypeError(f"model: expected an AdditiveGaussianModel (e.g. LocalizationModel), "
                            f"got {type(model).__name__}")
        self.model = model
        self.n_particles = _positive_int(n_particles, "n_particles")
        if not (np.isfinite(resample_threshold) and 0 <= resample_threshold <= 1):
            raise ValueError(f"resample_threshold: must lie in [0, 1], got {resample_threshold!r}")
        if not (np.isfinite(bandwidth_scale) and bandwidth_scale >= 0):
            raise ValueError(f"bandwidth_scale: must be non-negative, got {bandwidth_scale!r}")
        if not (np.isfinite(jitter) and jitter >= 0):
            raise ValueError(f"jitter: must be non-negative, got {jitter!r}")
        self.resample_threshold = float(resample_threshold)
        self.regularize = bool(regularize)
        self.bandwidth_scale = float(bandwidth_scale)
        self.jitter = float(jitter)
        if kernel_scales is None:
            k = np.ones(model.n_states)
        else:
            k = np.array(kernel_scales, dtype=float)
            if k.shape != (model.n_states,):
                raise ValueError(f"kernel_scales: expected shape ({model.n_states},), got {k.shape}")
            if not np.all(np.isfinite(k)) or np.any(k < 0):
                raise ValueError(f"kernel_scales: factors must be non-negative and finite, got {k.tolist()}")
        self.kernel_scales = k
        n_kernel = int(np.count_nonzero(k))
        self.bandwidth = (rpf_bandwidth(n_kernel, self.n_particles) * self.bandwidth_scale) if n_kernel else 0.0
        self._whitening = model.noise_whitening

    def run(self, measurements, inputs, rng):
        """Filter R runs at once.

        Parameters
        ----------
        measurements : array_like, shape (R, T+1, m)
        inputs : array_like, shape (R, T, p)
        rng : numpy.random.Generator
            Source of every random draw (required).

        Returns
        -------
        FilterEstimates
            ``states``, ``predicted``, ``ess``, ``resampled`` and (hybrid filter)
            ``recovered``.
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng: the particle filter needs an explicit numpy.random.Generator, "
                            f"got {type(rng).__name__}")
        Z, U = check_data(self.model, measurements, inputs)
        model, N = self.model, self.n_particles
        R, T1, _ = Z.shape
        n = model.n_states
        L0 = np.linalg.cholesky(model.initial_cov)
        particles = model.initial_mean + rng.standard_normal((R, N, n)) @ L0.T
        logw = np.full((R, N), -np.log(N))
        add_noise = _noise_adder(model.process_noise_sqrt)
        states = np.empty((R, T1, n))
        predicted = np.empty((R, T1, n))
        ess = np.empty((R, T1))
        resampled = np.zeros((R, T1), dtype=bool)
        recovered = np.zeros((R, T1), dtype=bool)
        for t in range(T1):
            if t > 0:
                particles = model.transition(particles, U[:, t - 1, None, :])
                add_noise(particles, rng)
            w = np.exp(logw)
            predicted[:, t] = _weighted_mean(w, particles)
            d2 = self._residual_norms(particles, Z[:, t])
            logw = logw - 0.5 * d2
            logw -= logsumexp(logw, axis=1, keepdims=True)
            failed = self._detect_failure(d2)
            if failed.any():
                rows = np.flatnonzero(failed)
                particles[rows], logw[rows] = self._recover(rows, particles[rows], logw[rows], Z, U, t, rng)
                recovered[rows, t] = True
            w = np.exp(logw)
            states[:, t] = _weighted_mean(w, particles)
            ess[:, t] = effective_sample_size(w)
            rows = np.flatnonzero(ess[:, t] < self.resample_threshold * N)
            if rows.size == R:      # every run (the usual case here): no copies of the particle arrays
                particles = self._resample(particles, w, rng, mean=states[:, t])
                logw[:] = -np.log(N)
                resampled[:, t] = True
            elif rows.size:
                particles[rows] = self._resample(particles[rows], w[rows], rng, mean=states[rows, t])
                logw[rows] = -np.log(N)
                resampled[rows, t] = True
        return FilterEstimates(states=states, predicted=predicted, position_index=tuple(model.position_index),
                               ess=ess, resampled=resampled,
                               recovered=recovered if self._has_recovery else None)

    def _residual_norms(self, particles, z):
        e = self.model.innovation(z[:, None, :], self.model.output(particles))
        W = self._whitening
        we = e * np.diag(W) if _is_diagonal(W) else e @ W.T   # R diagonal: the same numbers, no matmul
        return np.einsum("rni,rni->rn", we, we)

    def _detect_failure(self, d2):
        return np.zeros(d2.shape[0], dtype=bool)

    def _recover(self, rows, particles, logw, Z, U, t, rng):
        return particles, logw  # the plain RPF never declares a failure

    def _resample(self, particles, w, rng, mean=None):
        """Systematic resampling, then the kernel jitter; ``mean``: the weighted mean of ``particles`` if known."""
        idx = systematic_resample(w, rng)
        new = _gather(particles, idx)
        if self.regularize and self.bandwidth > 0:
            d = particles - (_weighted_mean(w, particles) if mean is None else mean)[:, None, :]
            cov = _t(d * w[..., None]) @ d                  # sum_n w_n d_n d_n^T (BLAS, not a 3-operand einsum)
            n = cov.shape[-1]
            load = self.jitter * np.trace(cov, axis1=1, axis2=2) / n + 1e-300
            D = np.linalg.cholesky(cov + load[:, None, None] * np.eye(n))
            eps = rng.standard_normal(new.shape)
            new += (self.bandwidth * self.kernel_scales) * (eps @ _t(D))
        return new


class HybridParticleFIRFilter(RegularizedParticleFilter):
    """Regularized particle filter with failure detection and FIR reset (idea of ref. [7]).

    Parameters
    ----------
    model : LocalizationModel
        The pose or the augmented model (the FIR uses its bias-free part).
    n_particles : int, optional
    window : int, optional
        Horizon K of the FIR estimate (default 10 measurements).
    failure_probability : float, optional
        Tail probability of the chi-square test on the best particle's residual (default
        1e-6: a failure is declared when min_i d_i > chi2_4^{-1}(1 - 1e-6) ~ 33.4).
    fir_iterations : int, optional
        Gauss-Newton iterations of the FIR (default 10).
    reset_inflation : float, optional
        Factor on the FIR covariance when the particles are redrawn (default 1).
    **kwargs
        Passed to :class:`RegularizedParticleFilter`.

    Notes
    -----
    Follows the idea of Pak et al. (2015) only; see the module docstring for exactly what is
    implemented.
    """

    _has_recovery = True

    def __init__(self, model, n_particles=DEFAULT_PARTICLES, *, window=10, failure_probability=1e-6,
                 fir_iterations=10, reset_inflation=1.0, **kwargs):
        if not isinstance(model, LocalizationModel):
            raise TypeError(f"model: the FIR recovery needs a LocalizationModel, got {type(model).__name__}")
        super().__init__(model, n_particles, **kwargs)
        self.window = _positive_int(window, "window")
        if not (0 < failure_probability < 1):
            raise ValueError(f"failure_probability: must lie in (0, 1), got {failure_probability!r}")
        self.failure_probability = float(failure_probability)
        self.failure_threshold = float(chi2.isf(failure_probability, model.n_outputs))
        self.fir_iterations = _positive_int(fir_iterations, "fir_iterations")
        if not (np.isfinite(reset_inflation) and reset_inflation > 0):
            raise ValueError(f"reset_inflation: must be positive, got {reset_inflation!r}")
        self.reset_inflation = float(reset_inflation)

    def _detect_failure(self, d2):
        return d2.min(axis=1) > self.failure_threshold

    def _recover(self, rows, particles, logw, Z, U, t, rng):
        model = self.model
        start = max(0, t - self.window + 1)
        pose, cov = finite_memory_pose_estimate(model, Z[rows, start:t + 1], U[rows, start:t],
                                                iterations=self.fir_iterations)
        N = particles.shape[1]
        w = np.exp(logw)
        idx = systematic_resample(w, rng)
        particles = _gather(particles, idx)
        L = np.linalg.cholesky(self.reset_inflation * cov)
        poses = pose[:, None, :] + np.einsum("rij,rnj->rni", L, rng.standard_normal((len(rows), N, 3)))
        particles[..., model.pose_slice] = poses
        return particles, np.full((len(rows), N), -np.log(N))


# ============================================================================ functions


def configured_particle_filter(cfg, model, *, hybrid=False, n_particles=None, **overrides):
    """The particle-filter baseline as configured: ``cfg.pf_*`` fields, any of them overridable.

    Parameters
    ----------
    cfg : nlos_repro.config.SectionV
        Supplies ``pf_particles``, ``pf_resample_threshold``, ``pf_regularize`` and
        ``pf_bandwidth_scale``.
    model : LocalizationModel
        E.g. :func:`nlos_repro.localization.baseline_model` (``"pose"`` or ``"augmented"``).
    hybrid : bool, optional
        :class:`HybridParticleFIRFilter` instead of :class:`RegularizedParticleFilter`.
    n_particles : int, optional
        Overrides ``cfg.pf_particles``.
    **overrides
        Keyword arguments of the filter (e.g. ``bandwidth_scale``, ``kernel_scales``,
        ``resample_threshold``), over the configured ones.

    Returns
    -------
    RegularizedParticleFilter or HybridParticleFIRFilter
    """
    kwargs = {"resample_threshold": cfg.pf_resample_threshold, "regularize": cfg.pf_regularize,
              "bandwidth_scale": cfg.pf_bandwidth_scale}
    kwargs.update(overrides)
    n = cfg.pf_particles if n_particles is None else n_particles
    cls = HybridParticleFIRFilter if hybrid else RegularizedParticleFilter
    return cls(model, n, **kwargs)


def systematic_resample(weights, rng):
    """Systematic resampling (Kitagawa 1996) of each row of ``weights``.

    One uniform offset U ~ U[0, 1) per row; particle i is copied once for every
    (k + U) / N, k = 0..N-1, that falls in its cumulative-weight interval, so it is copied
    floor(N w_i) or ceil(N w_i) times.

    Parameters
    ----------
    weights : array_like, shape (R, N)
        Normalised weights (each row sums to 1).
    rng : numpy.random.Generator

    Returns
    -------
    numpy.ndarray of int, shape (R, N)
        Indices of the selected particles, sorted in each row.
    """
    require_generator(rng)
    w = np.asarray(weights, dtype=float)
    if w.ndim != 2 or w.shape[1] < 1:
        raise ValueError(f"weights: expected shape (R, N), got {w.shape}")
    total = w.sum(axis=1)
    if not (w.min() >= 0 and np.isfinite(total).all() and np.all(np.abs(total - 1.0) <= 1e-8 + 1e-5)):
        raise ValueError("weights: each row must be non-negative and sum to 1")
    R, N = w.shape
    cdf = np.cumsum(w, axis=1)
    cdf[:, -1] = 1.0
    positions = (rng.random((R, 1)) + np.arange(N)) / N
    offset = 2.0 * np.arange(R)[:, None]  # rows of the flattened search are 2 apart
    flat = np.searchsorted((cdf + offset).ravel(), (positions + offset).ravel(), side="right")
    idx = flat.reshape(R, N) - N * np.arange(R)[:, None]
    return np.clip(idx, 0, N - 1)


def rpf_bandwidth(n_states, n_particles):
    """Optimal bandwidth of the Gaussian regularization kernel (Musso et al. 2001).

    h = A N^(-1/(n+4)),  A = (4 / (n+2))^(1/(n+4)).

    Parameters
    ----------
    n_states : int
        State dimension n.
    n_particles : int
        Number of particles N.

    Returns
    -------
    float
    """
    n = _positive_int(n_states, "n_states")
    N = _positive_int(n_particles, "n_particles")
    A = (4.0 / (n + 2)) ** (1.0 / (n + 4))
    return A * N ** (-1.0 / (n + 4))


def effective_sample_size(weights):
    """ESS = 1 / sum_i w_i^2 of normalised weights, over the last axis."""
    w = np.asarray(weights, dtype=float)
    return 1.0 / np.sum(w * w, axis=-1)


def finite_memory_pose_estimate(model, measurements, inputs, *, iterations=10, grid_spacing=2.5, damping=1e-6):
    """Finite-memory (FIR-type) least-squares pose estimate from a window of measurements.

    Minimises sum_j |Z(j) - C(X_j)|^2_{R^{-1}} + sum_j |X_{j+1} - X_j - B(X_j) u(j)|^2_{Q_X^{-1}}
    over the K poses of the window (bias-free model, heading residuals wrapped) by
    Levenberg-damped Gauss-Newton from a grid search of the TDOA misfit at each time
    (grid over the receivers' bounding box) and the measured headings.

    Parameters
    ----------
    model : LocalizationModel
        Supplies the receivers, c, sigma_n and sigma_v (biases are ignored).
    measurements : array_like, shape (R, K, 4)
        Z over the window, oldest first.
    inputs : array_like, shape (R, K-1, 2)
        u between consecutive measurements of the window.
    iterations : int, optional
        Gauss-Newton iterations.
    grid_spacing : float, optional
        Spacing (m) of the initial grid search.
    damping : float, optional
        Levenberg damping relative to the mean diagonal of the normal matrix.

    Returns
    -------
    pose : numpy.ndarray, shape (R, 3)
        Estimate of the last pose of the window.
    covariance : numpy.ndarray, shape (R, 3, 3)
        Its covariance from the Gauss-Newton normal matrix (block of its inverse).
    """
    if not isinstance(model, LocalizationModel):
        raise TypeError(f"model: expected a LocalizationModel, got {type(model).__name__}")
    Z = np.asarray(measurements, dtype=float)
    if Z.ndim != 3 or Z.shape[2] != 4 or Z.shape[1] < 1:
        raise ValueError(f"measurements: expected shape (R, K, 4), got {Z.shape}")
    U = np.asarray(inputs, dtype=float)
    R, K, _ = Z.shape
    if U.shape != (R, K - 1, 2):
        raise ValueError(f"inputs: expected shape {(R, K - 1, 2)}, got {U.shape}")
    rec, c = model.receivers, model.c
    wn = 1.0 / model.sigma_n
    wv = 1.0 / np.maximum(model.sigma_v, 1e-9)
    X = _grid_initial_poses(Z, rec, c, model.sigma_n[:3], grid_spacing)  # (R, K, 3)
    n_res = 4 * K + 3 * (K - 1)
    for _ in range(int(iterations)):
        r, J = _fir_residuals(X, Z, U, rec, c, wn, wv, n_res)
        A = _t(J) @ J
        g = _t(J) @ r[..., None]
        mu = damping * np.trace(A, axis1=1, axis2=2) / A.shape[-1]
        step = np.linalg.solve(A + mu[:, None, None] * np.eye(3 * K), -g)[..., 0]
        X = X + step.reshape(R, K, 3)
    _, J = _fir_residuals(X, Z, U, rec, c, wn, wv, n_res)
    cov = np.linalg.inv(_t(J) @ J)[:, -3:, -3:]
    return X[:, -1], _sym(cov)


# ============================================================================ helpers


def _weighted_mean(w, particles):
    """sum_n w[r, n] particles[r, n, :] as a batched matrix product, shape (R, n)."""
    return (w[:, None, :] @ particles)[:, 0]


def _gather(particles, idx):
    """``particles[r, idx[r, i]]`` for every run r, shape (R, N, n): one flat row gather (no index broadcast)."""
    R, N, n = particles.shape
    flat = (idx + N * np.arange(R)[:, None]).ravel()
    return particles.reshape(R * N, n)[flat].reshape(R, idx.shape[1], n)


def _is_diagonal(M):
    return bool(np.all(M == np.diag(np.diag(M))))


def _noise_adder(G):
    """``add(particles, rng)``: particles += e G^T with e ~ N(0, I_q) of shape (R, N, q), in place.

    When every row of G has at most one nonzero entry (the models here: diagonal blocks), the
    product is applied entry by entry, which gives the same numbers as the matrix product
    (each entry is one product g e_j) without the dense (R, N, q) x (q, n) multiplication.
    """
    G = np.asarray(G, dtype=float)
    nz = G != 0
    if np.all(nz.sum(axis=1) <= 1):
        rows = np.flatnonzero(nz.any(axis=1))
        cols = nz[rows].argmax(axis=1)
        # contiguous runs of (row, column) pairs as slices: no fancy indexing of the particle array
        blocks, start = [], 0
        for k in range(1, len(rows) + 1):
            if k == len(rows) or rows[k] != rows[k - 1] + 1 or cols[k] != cols[k - 1] + 1:
                blocks.append((slice(rows[start], rows[k - 1] + 1), slice(cols[start], cols[k - 1] + 1),
                               G[rows[start:k], cols[start:k]]))
                start = k

        def add(particles, rng):
            e = rng.standard_normal(particles.shape[:-1] + (G.shape[1],))
            for r, c, v in blocks:
                particles[..., r] += e[..., c] * v
    else:
        def add(particles, rng):
            particles += rng.standard_normal(particles.shape[:-1] + (G.shape[1],)) @ G.T
    return add


def _fir_residuals(X, Z, U, rec, c, wn, wv, n_res):
    """Weighted residuals r (R, n_res) and Jacobian dr/dX (R, n_res, 3K) of the FIR problem."""
    R, K, _ = X.shape
    r = np.empty((R, n_res))
    J = np.zeros((R, n_res, 3 * K))
    e = Z - output_map(X, rec, c)
    e[..., 3] = wrap_angle(e[..., 3])
    r[:, :4 * K] = (e * wn).reshape(R, 4 * K)
    H = output_jacobian(X, rec, c) * wn[:, None]  # (R, K, 4, 3)
    for j in range(K):
        J[:, 4 * j:4 * j + 4, 3 * j:3 * j + 3] = -H[:, j]
    if K > 1:
        pred = motion(X[:, :-1], U)
        r[:, 4 * K:] = ((X[:, 1:] - pred) * wv).reshape(R, 3 * (K - 1))
        F = motion_jacobian(X[:, :-1], U) * wv[:, None]
        for j in range(K - 1):
            rows = slice(4 * K + 3 * j, 4 * K + 3 * j + 3)
            J[:, rows, 3 * j:3 * j + 3] = -F[:, j]
            J[:, rows, 3 * j + 3:3 * j + 6] = np.diag(wv)
    return r, J


def _grid_initial_poses(Z, rec, c, sigma_tdoa, spacing):
    lo, hi = rec.min(axis=0), rec.max(axis=0)
    gx = np.arange(lo[0], hi[0] + spacing / 2, spacing)
    gy = np.arange(lo[1], hi[1] + spacing / 2, spacing)
    grid = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
    grid_poses = np.concatenate([grid, np.zeros((grid.shape[0], 1))], axis=1)
    tdoa = output_map(grid_poses, rec, c)[:, :3]  # (G, 3)
    misfit = np.sum(((Z[..., None, :3] - tdoa) / sigma_tdoa) ** 2, axis=-1)  # (R, K, G)
    best = grid[np.argmin(misfit, axis=-1)]  # (R, K, 2)
    return np.concatenate([best, Z[..., 3:4]], axis=-1)


def _positive_int(value, name):
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name}: expected a positive integer, got {type(value).__name__} {value!r}")
    if value < 1:
        raise ValueError(f"{name}: must be a positive integer, got {value!r}")
    return int(value)
