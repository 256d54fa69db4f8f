"""Quadrature rules on uniformly sampled signals.

The teleoperation paper (Suganya & Arulmozhi 2020, Section 4.4, "Layer 1") writes its
error energies with a prefactor ``h/3`` and names "Simpson's 1/3, Simpson's 3/8 and
trapezoidal rule" as the alternatives, without defining a runnable rule. This module
gives the four standard rules on a uniform grid ``t_k = t_0 + k h``, ``k = 0..n-1``, in
three forms that all agree with each other:

* :func:`weights` -- the quadrature weight vector ``w`` with ``integrate(y) = w @ y``;
* :func:`integrate` -- the total integral over ``[t_0, t_{n-1}]``;
* :func:`cumulative` -- the running integral ``I_k`` over ``[t_0, t_k]`` for every ``k``,
  and :class:`RunningIntegral`, the same running integral formed one sample at a time,
  as a discrete controller needs it.

:func:`check_rule` validates a rule name (with its aliases) for the modules that take one.

Rules (``N = n - 1`` intervals)
-------------------------------
``"rectangle"``
    Left Riemann sum, ``h * (y_0 + ... + y_{n-2})``: the last sample gets weight 0.
    Exact for constants, error O(h) in general. (On an integrand that vanishes at
    both ends, e.g. ``sin`` on ``[0, pi]``, it coincides with the trapezoid rule.)
``"trapezoid"``
    Composite trapezoid, weights ``h * (1/2, 1, ..., 1, 1/2)``. Exact for linear
    functions, O(h^2).
``"simpson13"`` (alias ``"simpson"``)
    Composite Simpson 1/3, weights ``h/3 * (1, 4, 2, 4, ..., 2, 4, 1)``, for an even
    number of intervals ``N``. For odd ``N >= 3`` (even point count) the first ``N - 3``
    intervals use Simpson 1/3 and the last three one Simpson 3/8 panel
    ``3h/8 * (1, 3, 3, 1)``; for ``N = 1`` the single interval uses the trapezoid rule.
    With this end treatment the rule stays exact for cubics and O(h^4) for every
    ``n >= 3``. :func:`scipy.integrate.simpson` gives the same value for odd point
    counts; for even counts it corrects the last interval with a parabola through the
    last three points (Cartwright), which is exact for quadratics only, so the two
    differ there by O(h^4).
``"simpson38"``
    Composite Simpson 3/8, weights ``3h/8 * (1, 3, 3, 2, 3, 3, 2, ..., 3, 3, 1)``, for
    ``N`` divisible by 3. If ``N mod 3 == 2`` one Simpson 1/3 panel closes the grid; if
    ``N mod 3 == 1`` the last four intervals are two Simpson 1/3 panels; ``N = 1`` uses
    the trapezoid rule and ``N = 2`` Simpson 1/3. Exact for cubics, O(h^4).

Running integrals
-----------------
``cumulative(y, h, rule)[k]`` is by definition ``integrate(y[:k+1], h, rule)``: the rule
applied to everything sampled so far. For Simpson 1/3 that means, at step ``k``:

* ``k = 0``: ``I_0 = 0``; ``k = 1``: trapezoid ``h (y_0 + y_1) / 2``;
* ``k`` even: ``S_k = S_{k-2} + h/3 (y_{k-2} + 4 y_{k-1} + y_k)`` and ``I_k = S_k``;
* ``k`` odd, ``k >= 3``: ``I_k = S_{k-3} + 3h/8 (y_{k-3} + 3 y_{k-2} + 3 y_{k-1} + y_k)``.

So the pure Simpson sums ``S`` at even steps are a recursion, and each odd step closes
the grid with a 3/8 panel over the last three intervals; an odd-step value is therefore
*not* the starting point of the next step (the 3/8 panel is replaced by a Simpson panel
two steps later). Each step costs O(1) and needs the last four samples.
:func:`scipy.integrate.cumulative_simpson` agrees with this at even ``k`` and uses a
parabola-per-interval scheme at odd ``k``. Simpson 3/8 is formed the same way from the
pure 3/8 sums at multiples of three.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "QUADRATURE_RULES",
    "check_rule",
    "weights",
    "integrate",
    "cumulative",
    "RunningIntegral",
]

#: Names accepted by the ``rule`` arguments (``"simpson"`` is an alias of ``"simpson13"``).
QUADRATURE_RULES = ("rectangle", "trapezoid", "simpson13", "simpson38")

_ALIASES = {"simpson": "simpson13", "simpson1/3": "simpson13", "simpson3/8": "simpson38",
            "trapz": "trapezoid", "left": "rectangle"}


def check_rule(rule):
    """Canonical name of a quadrature rule, or ValueError.

    Parameters
    ----------
    rule : str
        A name of :data:`QUADRATURE_RULES` or an alias (``"simpson"``, ``"simpson1/3"``,
        ``"simpson3/8"``, ``"trapz"``, ``"left"``); case, spaces and underscores are ignored.

    Returns
    -------
    str
        The entry of :data:`QUADRATURE_RULES`.

    Raises
    ------
    ValueError
        If ``rule`` is not a string or names no rule.
    """
    if not isinstance(rule, str):
        raise ValueError(f"rule must be one of {QUADRATURE_RULES}, got {rule!r}")
    key = rule.strip().lower().replace(" ", "").replace("_", "")
    key = _ALIASES.get(key, key)
    if key not in QUADRATURE_RULES:
        raise ValueError(f"rule must be one of {QUADRATURE_RULES} (or 'simpson'), got {rule!r}")
    return key


def weights(n, h=1.0, rule="simpson13"):
    """Quadrature weight vector of a rule on ``n`` uniformly spaced samples.

    Parameters
    ----------
    n : int
        Number of samples (``n >= 1``; a single sample spans a zero-length interval and
        gets weight 0).
    h : float, optional
        Sample spacing (``h > 0``).
    rule : str, optional
        One of :data:`QUADRATURE_RULES` (see the module docstring for the end treatments).

    Returns
    -------
    w : ndarray, shape (n,)
        Weights with ``integrate(y, h, rule) == w @ y``; ``w.sum() == (n - 1) * h``.
    """
    n = _check_count(n)
    h = _check_spacing(h)
    rule = check_rule(rule)
    w = np.zeros(n)
    if n == 1:
        return w
    n_intervals = n - 1
    if rule == "rectangle":
        w[:-1] = h
    elif rule == "trapezoid":
        w[:] = h
        w[0] = w[-1] = 0.5 * h
    elif rule == "simpson13":
        if n_intervals == 1:
            _add_trapezoid(w, 0, h)
        else:
            n_simpson = n_intervals if n_intervals % 2 == 0 else n_intervals - 3
            for start in range(0, n_simpson, 2):
                _add_simpson13(w, start, h)
            if n_simpson < n_intervals:
                _add_simpson38(w, n_simpson, h)
    else:  # simpson38
        if n_intervals == 1:
            _add_trapezoid(w, 0, h)
        else:
            remainder = n_intervals % 3
            n_38 = {0: n_intervals, 2: n_intervals - 2, 1: n_intervals - 4}[remainder]
            for start in range(0, n_38, 3):
                _add_simpson38(w, start, h)
            for start in range(n_38, n_intervals, 2):
                _add_simpson13(w, start, h)
    return w


def integrate(y, h=1.0, rule="simpson13", axis=-1):
    """Integral of uniformly sampled values over the whole sampled interval.

    Parameters
    ----------
    y : array_like
        Samples ``y(t_0 + k h)``; integration runs along ``axis``.
    h : float, optional
        Sample spacing (``h > 0``).
    rule : str, optional
        One of :data:`QUADRATURE_RULES`.
    axis : int, optional
        Axis of ``y`` holding the samples.

    Returns
    -------
    float or ndarray
        ``weights(n, h, rule) @ y`` along ``axis`` (the other axes are kept).
    """
    y = _check_samples(y)
    y = np.moveaxis(y, axis, -1)
    w = weights(y.shape[-1], h, rule)
    result = y @ w
    return float(result) if np.ndim(result) == 0 else result


def cumulative(y, h=1.0, rule="simpson13", axis=-1):
    """Running integral ``I_k`` over ``[t_0, t_k]`` for every sample index ``k``.

    ``cumulative(y, h, rule)[k] == integrate(y[:k+1], h, rule)``; the values at each step
    are formed as described in the module docstring, and :class:`RunningIntegral`
    produces the same numbers one sample at a time.

    Parameters
    ----------
    y : array_like
        Samples; integration runs along ``axis``.
    h : float, optional
        Sample spacing (``h > 0``).
    rule : str, optional
        One of :data:`QUADRATURE_RULES`.
    axis : int, optional
        Axis of ``y`` holding the samples.

    Returns
    -------
    ndarray
        Same shape as ``y``, with ``I_0 = 0``.
    """
    y = _check_samples(y)
    h = _check_spacing(h)
    rule = check_rule(rule)
    y = np.moveaxis(y, axis, -1)
    n = y.shape[-1]
    out = np.zeros(y.shape)
    if n >= 2:
        trapezoid_steps = 0.5 * h * (y[..., 1:] + y[..., :-1])
        if rule == "rectangle":
            out[..., 1:] = h * np.cumsum(y[..., :-1], axis=-1)
        elif rule == "trapezoid":
            out[..., 1:] = np.cumsum(trapezoid_steps, axis=-1)
        elif rule == "simpson13":
            out[..., 1] = trapezoid_steps[..., 0]
            pure = _panel_sums(y, h, 2)          # S at k = 0, 2, 4, ...
            out[..., 0::2] = pure
            odd = np.arange(3, n, 2)
            if odd.size:
                out[..., odd] = pure[..., (odd - 3) // 2] + _panel38(y, odd - 3, h)
        else:  # simpson38
            out[..., 1] = trapezoid_steps[..., 0]
            pure = _panel_sums(y, h, 3)          # T at k = 0, 3, 6, ...
            out[..., 0::3] = pure
            k2 = np.arange(2, n, 3)              # k mod 3 == 2: T_{k-2} + one 1/3 panel
            out[..., k2] = pure[..., (k2 - 2) // 3] + _panel13(y, k2 - 2, h)
            k1 = np.arange(4, n, 3)              # k mod 3 == 1: T_{k-4} + two 1/3 panels
            if k1.size:
                out[..., k1] = (pure[..., (k1 - 4) // 3] + _panel13(y, k1 - 4, h)
                                + _panel13(y, k1 - 2, h))
    return np.moveaxis(out, -1, axis)


class RunningIntegral:
    """Running integral of a sampled signal, updated one sample at a time.

    The value after the ``k``-th call to :meth:`update` equals
    ``cumulative(y[:k+1], h, rule)[k]``; each update costs O(1) and keeps at most the
    last five samples and two partial sums. Samples may be scalars or arrays of a
    fixed shape (integrated elementwise).

    Parameters
    ----------
    h : float
        Sample spacing (controller period), ``h > 0``.
    rule : str, optional
        One of :data:`QUADRATURE_RULES`.

    Examples
    --------
    >>> acc = RunningIntegral(0.5, "simpson13")
    >>> [acc.update(t**2) for t in (0.0, 0.5, 1.0)]   # exact at the last step
    [0.0, 0.0625, 0.3333333333333333]
    """

    def __init__(self, h, rule="simpson13"):
        self.h = _check_spacing(h)
        self.rule = check_rule(rule)
        self.reset()

    def reset(self):
        """Forget all samples; the next :meth:`update` is sample ``k = 0``."""
        self._recent = []          # last samples, newest last (at most 5)
        self._count = 0
        self._pure_last = 0.0      # pure-rule sum at the latest panel boundary
        self._pure_before = 0.0    # pure-rule sum at the boundary before that
        self.value = 0.0

    @property
    def n_samples(self):
        """Number of samples received since the last reset."""
        return self._count

    def update(self, sample):
        """Add the next sample and return the integral from the first sample to it."""
        sample = np.asarray(sample, dtype=float)
        if not np.all(np.isfinite(sample)):
            raise ValueError("sample must be finite")
        if self._recent and sample.shape != self._recent[-1].shape:
            raise ValueError(f"sample has shape {sample.shape}, expected "
                             f"{self._recent[-1].shape}")
        self._recent = (self._recent + [sample])[-5:]
        k = self._count
        self._count += 1
        y = self._recent
        h = self.h
        if k == 0:
            value = np.zeros_like(sample)
        elif self.rule == "rectangle":
            value = self.value + h * y[-2]
        elif self.rule == "trapezoid" or k == 1:
            value = (self.value if self.rule == "trapezoid" else 0.0) + 0.5 * h * (y[-2] + y[-1])
        elif self.rule == "simpson13":
            if k % 2 == 0:
                self._pure_last, self._pure_before = (
                    self._pure_last + h / 3.0 * (y[-3] + 4.0 * y[-2] + y[-1]),
                    self._pure_last)
                value = self._pure_last
            else:   # latest even step is k-1, the one before is k-3
                value = self._pure_before + 3.0 * h / 8.0 * (
                    y[-4] + 3.0 * y[-3] + 3.0 * y[-2] + y[-1])
        else:  # simpson38
            if k % 3 == 0:
                self._pure_last, self._pure_before = (
                    self._pure_last + 3.0 * h / 8.0 * (y[-4] + 3.0 * y[-3] + 3.0 * y[-2] + y[-1]),
                    self._pure_last)
                value = self._pure_last
            elif k % 3 == 2:  # latest multiple of three is k-2
                value = self._pure_last + h / 3.0 * (y[-3] + 4.0 * y[-2] + y[-1])
            else:             # k % 3 == 1, k >= 4: multiple of three before the latest is k-4
                value = (self._pure_before + h / 3.0 * (y[-5] + 4.0 * y[-4] + y[-3])
                         + h / 3.0 * (y[-3] + 4.0 * y[-2] + y[-1]))
        self.value = float(value) if np.ndim(value) == 0 else np.array(value)
        return self.value


# --------------------------------------------------------------------------- helpers

def _check_spacing(h):
    try:
        h = float(h)
    except (TypeError, ValueError):
        raise ValueError(f"h must be a positive finite number, got {h!r}") from None
    if not np.isfinite(h) or h <= 0.0:
        raise ValueError(f"h must be a positive finite number, got {h!r}")
    return h


def _check_count(n):
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    return int(n)


def _check_samples(y):
    y = np.asarray(y, dtype=float)
    if y.ndim == 0 or y.size == 0:
        raise ValueError("y must hold at least one sample")
    if not np.all(np.isfinite(y)):
        raise ValueError("y must be finite (no NaN or inf)")
    return y


def _add_trapezoid(w, start, h):
    w[start:start + 2] += 0.5 * h


def _add_simpson13(w, start, h):
    w[start:start + 3] += h / 3.0 * np.array([1.0, 4.0, 1.0])


def _add_simpson38(w, start, h):
    w[start:start + 4] += 3.0 * h / 8.0 * np.array([1.0, 3.0, 3.0, 1.0])


def _panel13(y, start, h):
    """Simpson 1/3 panels over intervals ``start .. start+2`` (``start`` an index array)."""
    return h / 3.0 * (y[..., start] + 4.0 * y[..., start + 1] + y[..., start + 2])


def _panel38(y, start, h):
    """Simpson 3/8 panels over intervals ``start .. start+3``."""
    return 3.0 * h / 8.0 * (y[..., start] + 3.0 * y[..., start + 1]
                            + 3.0 * y[..., start + 2] + y[..., start + 3])


def _panel_sums(y, h, width):
    """Pure composite-rule integrals at panel boundaries ``0, width, 2 width, ...``."""
    n = y.shape[-1]
    starts = np.arange(0, n - width, width)
    panels = _panel13(y, starts, h) if width == 2 else _panel38(y, starts, h)
    sums = np.zeros(y.shape[:-1] + (starts.size + 1,))
    if starts.size:
        sums[..., 1:] = np.cumsum(panels, axis=-1)
    return sums
