"""A localizer that finds the NLOS receiver itself: a windowed GLR test over which receiver is biased.

The IMM of :mod:`nlos_repro.estimators.robust` decides the NLOS modes step by step; with three
TDOAs and a 2-D position one residual is left per step, so the four receivers' excess paths
look alike at any one step. What separates them is time: an excess path is constant over an
episode while the geometry moves. This filter uses that structure with the generalized
likelihood ratio (GLR) test of Willsky & Jones ("A generalized likelihood ratio approach to
the detection and estimation of jumps in linear systems", IEEE TAC 21(1), 1976):

* a main EKF on [X; a_1..a_4] in which only the receivers declared in NLOS have an excess
  state (constant, or a random walk of ``walk_std`` m per step; the others are held at 0 with
  no variance), entering the measurement with its episode's ramp;
* for every receiver in LOS and every onset tau in the last ``window`` steps, the hypothesis
  "a constant excess b on receiver r since tau": its signature in the innovations,
  phi(t) = g_r - H(t) mu(t) with mu(tau) = 0 and mu(t+1) = F(t) (mu(t) + K(t) phi(t)) (the
  offset of the main filter's prediction per metre of excess), and the statistic
  (sum phi^T S^-1 e)^2 / sum phi^T S^-1 phi with the estimate b_hat = (sum phi^T S^-1 e) /
  (sum phi^T S^-1 phi);
* each hypothesis's excess rises with the generator's raised-cosine ramp; its marginal
  likelihood (Gaussian prior on the amplitude) against "no change" weighs the hypotheses, and
  the filtered estimate is the posterior mixture of the hypotheses' corrected poses
  (x - mu delta_hat); when one receiver's hypotheses together pass ``commit``, the main filter
  takes that receiver on (excess state at delta_hat, pose corrected, covariance widened by the
  amplitude's uncertainty) and the test restarts;
* for a receiver in NLOS, the hypotheses are "its episode began to end at tau" (a drop of about
  minus its excess, same ramp); when committed, the receiver leaves NLOS after the ramp.

Measured (notebook 2's scenario, 100 runs, seed ``cfg.seed``; RMSE pooled over t = 1..350 over
the valid told-episodes bound of :mod:`nlos_repro.estimators.told`, 0.272 m): 0.874 m, 3.21x
(IMM 1.72x); with ``window=60`` 2.52x; over 20 random realisations (5 runs each) 3.36
[2.76, 3.95] (IMM 2.25). It does *not* reach 1.3x. What limits it is measured by
:func:`identification_margin`: on that scenario the true receiver's GLR beats its best rival
by a median of 1.5 (receiver 2) and -1.1 (receiver 4) twice-log-likelihood units 20 steps
into the episode, and only by 13 and 26 after 40 steps (of 60-70); for the reference receiver
1 the margin stays within a few units over the whole episode. Until the receiver is told
apart the pose carries the ambiguity, and the episodes last 40-80 steps.

Every run is filtered at once (arrays with a leading run axis); the cost per run is
measured in ``benchmarks/bench_estimators.py --nlos-localizers``.
"""

from __future__ import annotations

import numpy as np

from repro_core.config import require_generator
from repro_core.linsys import symmetrize as _sym, transpose_last as _t

from .kalman import LocalizationModel, check_data, pose_block_predict
from .robust import RobustEstimates, nlos_gains

__all__ = ["WindowGLRLocalizer", "identification_margin"]


class WindowGLRLocalizer:
    """Windowed GLR (Willsky-Jones) identification of the NLOS episodes, with an EKF on [X; a].

    Parameters
    ----------
    model : LocalizationModel
        The pose model.
    ramp : float
        Duration (steps) of the raised-cosine switch-on and switch-off of an excess path (the
        generator's ``nlos_ramp``; a localizer may know the shape of the bias it faces, as the
        IMM knows its prior).
    window : int
        Onsets tested: the last ``window`` steps (>= 1).
    prior_mean, prior_std : float
        Prior of the excess path (m) that a receiver going into NLOS takes on.
    end_std : float
        Prior standard deviation (m) of the drop at the end of an episode around minus the
        excess estimate.
    p_change : float
        Prior probability per step and receiver in LOS of an onset.
    p_end : float
        Prior probability per step and receiver in NLOS that its episode begins to end (the
        inverse of the mean episode duration in steps).
    commit : float
        Posterior probability of one receiver's change (summed over the window's onsets) at
        which the main filter takes it on (1: never, the plain EKF with the test running).
    walk_std : float
        Random-walk standard deviation (m per step) of an excess path in NLOS (0: constant).
    """

    def __init__(self, model, *, ramp=10.0, window=40, prior_mean=2.25, prior_std=0.75, end_std=0.5,
                 p_change=0.005, p_end=1 / 60, commit=0.99, walk_std=0.0):
        if not isinstance(model, LocalizationModel) or model.n_bias:
            raise TypeError("model: expected the pose LocalizationModel (kind='pose')")
        if isinstance(window, bool) or int(window) != window or window < 1:
            raise ValueError(f"window: must be an integer >= 1, got {window!r}")
        for name, value in (("prior_mean", prior_mean), ("walk_std", walk_std)):
            if isinstance(value, bool) or not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")
        for name, value in (("ramp", ramp), ("prior_std", prior_std), ("end_std", end_std)):
            if isinstance(value, bool) or not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be positive and finite, got {value!r}")
        for name, value in (("p_change", p_change), ("p_end", p_end)):
            if isinstance(value, bool) or not (np.isfinite(value) and 0 < value < 1):
                raise ValueError(f"{name}: must lie in (0, 1), got {value!r}")
        if isinstance(commit, bool) or not (np.isfinite(commit) and 0 < commit <= 1):
            raise ValueError(f"commit: must lie in (0, 1] (1: never commit), got {commit!r}")
        self.model = model
        self.ramp, self.window = float(ramp), int(window)
        self.prior_mean, self.prior_std, self.end_std = float(prior_mean), float(prior_std), float(end_std)
        self.p_change, self.p_end = float(p_change), float(p_end)
        self.commit, self.walk_std = float(commit), float(walk_std)
        self.gains = nlos_gains(model)

    @classmethod
    def from_config(cls, cfg, model, **overrides):
        """Ramp, excess prior and change probability from the configuration: ``nlos_ramp / dt``,
        the mean and std of the ``nlos_random_excess`` range, ``nlos_p_on`` and one over the mean of the
        ``nlos_random_duration`` range (in steps)."""
        lo, hi = cfg.nlos_random_excess
        args = dict(ramp=cfg.nlos_ramp / cfg.dt, prior_mean=0.5 * (lo + hi), prior_std=(hi - lo) / np.sqrt(12.0),
                    p_change=cfg.nlos_p_on, p_end=min(0.5, 2.0 * cfg.dt / sum(cfg.nlos_random_duration)))
        args.update(overrides)
        return cls(model, **args)

    def rise(self, k):
        """Raised-cosine rise from 0 at k = 0 to 1 at k = ramp (steps), the shape of the generator."""
        return 0.5 * (1.0 - np.cos(np.pi * np.clip(np.asarray(k, dtype=float) / self.ramp, 0.0, 1.0)))

    def run(self, measurements, inputs, rng=None, *, record_onset=None):
        """Filter R runs at once.

        Hypotheses: for a receiver in LOS, "an episode started at tau" (its excess rises as
        a rise(t - tau)); for a receiver in NLOS, "its episode began to end at tau" (a drop of
        about minus its excess, same shape). The filtered estimate is the posterior mixture
        over "no change" and every hypothesis of the window, each hypothesis's pose the main
        filter's corrected by -mu delta_hat; the predicted estimate is the main filter's.

        Parameters
        ----------
        measurements : array_like, shape (R, T+1, 4)
        inputs : array_like, shape (R, T, 2)
        rng : None, optional
            Unused (deterministic).
        record_onset : int or sequence of int, optional
            Also return, for the hypotheses with onset at this step (or at each of these steps),
            each receiver's signed GLR statistic at every later step within the window (the
            identification diagnostic of :func:`identification_margin`). Recording does not
            change the filter.

        Returns
        -------
        RobustEstimates or (RobustEstimates, numpy.ndarray)
            Pose estimates and ``nlos_probability`` (R, T+1, 4): 1 where the main filter has a
            receiver in NLOS, else 0; with ``record_onset`` also the statistics, shape
            (R, window, 4) (NaN after a restart), or (len(record_onset), R, window, 4) for a sequence.
        """
        Z, U = check_data(self.model, measurements, inputs)
        require_generator(rng, optional=True)
        model, g = self.model, self.gains
        R, T1, _ = Z.shape
        n, W = 7, self.window
        x = np.zeros((R, n))
        x[:, :3] = model.initial_mean
        P = np.zeros((R, n, n))
        P[:, :3, :3] = model.initial_cov
        active = np.zeros((R, 4), dtype=bool)
        t_on = np.zeros((R, 4))
        t_end = np.full((R, 4), np.inf)
        Rn = model.noise_cov
        mu = np.zeros((R, 4, W, n))
        acc_a = np.zeros((R, 4, W))
        acc_c = np.zeros((R, 4, W))
        alive = np.zeros((R, 4, W), dtype=bool)
        onset = np.zeros(W)
        end_mean = np.zeros((R, 4, W))          # minus the excess estimate when each end hypothesis began
        states = np.empty((R, T1, 3))
        predicted = np.empty((R, T1, 3))
        flags = np.zeros((R, T1, 4))
        single = record_onset is not None and np.ndim(record_onset) == 0
        onsets = [] if record_onset is None else [int(o) for o in np.atleast_1d(record_onset)]
        recorded = np.full((len(onsets), R, W, 4), np.nan)
        eye = np.eye(n)
        runs = np.arange(R)
        log_prior = np.log(self.p_change) - np.log1p(-self.p_change)
        log_end = np.log(self.p_end) - np.log1p(-self.p_end)
        for t in range(T1):
            predicted[:, t] = x[:, :3]
            slot = t % W
            mu[:, :, slot] = 0.0
            acc_a[:, :, slot] = acc_c[:, :, slot] = 0.0
            alive[:, :, slot] = True
            onset[slot] = t
            end_mean[:, :, slot] = -x[:, 3:]
            shape = np.where(active, self.rise(t - t_on) * (1.0 - self.rise(t - t_end)), 0.0)   # (R, 4)
            H = np.empty((R, 4, n))
            H[:, :, :3] = model.output_jacobian(x[:, :3])
            H[:, :, 3:] = g[None] * shape[:, None, :]
            e = model.innovation(Z[:, t], model.output(x[:, :3]) + np.einsum("mk,rk->rm", g, x[:, 3:] * shape))
            PHt = P @ _t(H)
            Sinv = np.linalg.inv(H @ PHt + Rn)
            K = PHt @ Sinv
            # signature of every hypothesis in the innovations: phi = g_r rise(t - tau) - H mu   (R, 4, W, 4)
            phi = g.T[None, :, None, :] * self.rise(t - onset)[None, None, :, None] - np.einsum("rmn,rkwn->rkwm", H, mu)
            Sphi = np.einsum("rmj,rkwj->rkwm", Sinv, phi)
            acc_a += np.einsum("rkwm,rm->rkw", Sphi, e)
            acc_c += np.einsum("rkwm,rkwm->rkw", Sphi, phi)
            mu_post = mu + np.einsum("rnm,rkwm->rkwn", K, phi)
            x = x + (K @ e[..., None])[..., 0]
            IKH = eye - K @ H
            P = _sym(IKH @ P @ _t(IKH) + K @ Rn @ _t(K))
            due = [j for j, o in enumerate(onsets) if 0 <= t - o < W]
            if due:
                with np.errstate(divide="ignore", invalid="ignore"):
                    full = np.where(alive & (acc_c > 0), acc_a * np.abs(acc_a) / acc_c, np.nan)
                for j in due:
                    recorded[j, :, t - onsets[j]] = full[:, :, onsets[j] % W]
            # marginal likelihood ratio of each hypothesis against "no change" (Gaussian prior on its amplitude)
            ending = active & np.isinf(t_end)
            testable = (~active | ending)[:, :, None] & alive
            m0 = np.where(ending[:, :, None], end_mean, self.prior_mean)
            v0 = np.where(ending, self.end_std**2, self.prior_std**2)[:, :, None]
            post_prec = acc_c + 1.0 / v0
            delta = (acc_a + m0 / v0) / post_prec
            llr = (-0.5 * np.log1p(acc_c * v0) + 0.5 * ((acc_a + m0 / v0) ** 2 / post_prec - m0**2 / v0)
                   + np.where(ending, log_end, log_prior)[:, :, None])
            llr = np.where(testable, llr, -np.inf)
            top = np.maximum(llr.max(axis=(1, 2)), 0.0)
            w = np.exp(llr - top[:, None, None])
            norm = np.exp(-top) + w.sum(axis=(1, 2))
            w = w / norm[:, None, None]
            states[:, t] = x[:, :3] - np.einsum("rkw,rkwn->rn", w * delta, mu_post[..., :3])
            # commit a receiver whose change is (nearly) certain
            per_receiver = w.sum(axis=2)
            k_best = per_receiver.argmax(axis=1)
            hit = per_receiver[runs, k_best] > self.commit
            if np.any(hit):
                rr, k = runs[hit], k_best[hit]
                wi = w[rr, k].argmax(axis=1)
                d = delta[rr, k, wi]
                var = 1.0 / post_prec[rr, k, wi]
                starting = ~active[rr, k]
                u = -mu_post[rr, k, wi]
                u[np.arange(rr.size), 3 + k] += starting
                x[rr] += u * d[:, None]
                P[rr] = _sym(P[rr] + var[:, None, None] * u[:, :, None] * u[:, None, :])
                t_on[rr[starting], k[starting]] = onset[wi[starting]]
                t_end[rr[~starting], k[~starting]] = onset[wi[~starting]]
                active[rr, k] = True
                alive[rr] = False
                mu_post[rr] = 0.0
                acc_a[rr] = acc_c[rr] = 0.0
            off = active & (t + 1 >= t_end + self.ramp)
            if np.any(off):
                rr, k = np.nonzero(off)
                x[rr, 3 + k] = 0.0
                P[rr, 3 + k, :] = 0.0
                P[rr, :, 3 + k] = 0.0
                active[rr, k] = False
                t_end[rr, k] = np.inf
            flags[:, t] = active
            if t < T1 - 1:
                Q = np.zeros((R, n, n))
                Q[:, :3, :3] = model.process_cov
                Q[:, 3:, 3:] = active[:, :, None] * np.eye(4) * self.walk_std**2
                x, P, F = pose_block_predict(model, x, P, U[:, t], Q)
                mu = np.einsum("rnm,rkwm->rkwn", F, mu_post)
            else:
                mu = mu_post
        out = RobustEstimates(states=states, predicted=predicted, position_index=(0, 1), nlos_probability=flags)
        if record_onset is None:
            return out
        return out, (recorded[0] if single else recorded)


def identification_margin(model, measurements, inputs, episodes, *, window=60, lags=(5, 10, 20, 40, 59)):
    """How well a window of data tells the NLOS receiver apart: GLR of the true receiver minus the best other.

    For each episode ``(receiver, start, end, excess)`` (start read as the onset step), the GLR
    statistics (signed: negative when the excess estimate is negative) of the four receivers'
    "constant excess since the onset" hypotheses are recorded from the plain EKF (no receiver
    declared, threshold infinite) ``lag`` steps after the onset; the margin is the true
    receiver's statistic minus the largest of the other three (twice the log-likelihood ratio
    of the true receiver against its best rival). A margin of a few units means the receivers
    are not told apart: no test can commit to one without a large error risk.

    Returns
    -------
    list of dict
        Per episode: ``{"receiver", "onset", "lag", "margin_median", "margin_p10",
        "true_statistic_median", "share_true_best"}`` for each lag.
    """
    loc = WindowGLRLocalizer(model, window=window, commit=1.0)
    rows = []
    onsets = [int(round(start)) for _, start, _, _ in episodes]
    _, recs = loc.run(measurements, inputs, record_onset=onsets) if onsets else (None, [])   # one run records every onset
    for (receiver, start, end, _), onset, rec in zip(episodes, onsets, recs):
        for lag in lags:
            if lag >= window or onset + lag >= np.shape(measurements)[1] or start + lag > end:
                continue
            st = rec[:, lag]
            true = st[:, receiver - 1]
            others = np.delete(st, receiver - 1, axis=1).max(axis=1)
            margin = true - others
            rows.append({"receiver": int(receiver), "onset": onset, "lag": int(lag),
                         "margin_median": float(np.nanmedian(margin)), "margin_p10": float(np.nanpercentile(margin, 10)),
                         "true_statistic_median": float(np.nanmedian(true)),
                         "share_true_best": float(np.mean(margin > 0))})
    return rows
