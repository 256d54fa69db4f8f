"""Frozen, validated configuration objects and the deviation log they generate.

Each paper package defines one frozen dataclass of its parameters (deriving from
:class:`FrozenConfig`) and a ``deviations()`` function that returns a :class:`Deviation`
per value the paper leaves open, gives without a unit, or gives in a form that cannot be run.
The report's discrepancy logs are generated from those records, never typed in.

Validation errors are :class:`ConfigError`, which names the field and the reason. The
``require_*`` validators below are the shared vocabulary of those checks.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

__all__ = [
    "ConfigError",
    "Deviation",
    "FrozenConfig",
    "require_array",
    "require_number",
    "require_integer",
    "require_pair",
    "require_generator",
]


class ConfigError(ValueError):
    """Invalid configuration value; ``field`` names the offending field."""

    def __init__(self, field, reason):
        self.field = field
        super().__init__(f"{field}: {reason}")


@dataclass(frozen=True)
class Deviation:
    """One value the paper leaves open or gets wrong.

    Attributes
    ----------
    field : str
        Name of the configuration field (or fields) concerned.
    equation : str
        Where the paper states (or omits) it.
    paper : str
        What the paper says.
    used : str
        What this reproduction uses.
    reason : str
        Why.
    """

    field: str
    equation: str
    paper: str
    used: str
    reason: str


class FrozenConfig:
    """Behaviour shared by the frozen configuration dataclasses.

    On construction (and on :func:`dataclasses.replace`) lists and arrays become tuples, so
    the object stays hashable and immutable, and ``_check()`` validates every field.
    """

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, list | tuple | np.ndarray):
                object.__setattr__(self, f.name, _to_tuple(value))
        self._check()

    def _check(self):
        raise NotImplementedError(f"{type(self).__name__} must define _check()")

    def to_dict(self) -> dict:
        """All fields as plain JSON-serialisable values."""
        return {k: _jsonable(v) for k, v in asdict(self).items()}


def require_array(cfg, name, shape, hint=None) -> np.ndarray:
    """Field ``name`` of ``cfg`` as a finite float array of exactly ``shape``.

    Raises
    ------
    ConfigError
        If the value is not numeric, has another shape (``hint`` is added to the message)
        or contains NaN or infinity.
    """
    value = getattr(cfg, name)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(name, f"expected numbers of shape {shape}, got {value!r}") from None
    if arr.shape != tuple(shape):
        extra = f" ({hint})" if hint else ""
        raise ConfigError(name, f"expected shape {tuple(shape)}{extra}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(name, f"values must be finite, got {arr.tolist()}")
    return arr


def require_number(cfg, name, *, minimum=None, strict=True) -> float:
    """Field ``name`` as a finite real number (not a bool), optionally bounded below.

    ``strict=True`` requires ``value > minimum`` ("positive" for ``minimum=0``), otherwise
    ``value >= minimum`` ("non-negative").
    """
    value = getattr(cfg, name)
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ConfigError(name, f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(name, f"must be finite, got {value!r}")
    if minimum is not None:
        if strict and not value > minimum:
            word = "positive" if minimum == 0 else f"> {minimum:g}"
            raise ConfigError(name, f"must be {word}, got {value!r}")
        if not strict and value < minimum:
            word = "non-negative" if minimum == 0 else f">= {minimum:g}"
            raise ConfigError(name, f"must be {word}, got {value!r}")
    return float(value)


def require_integer(cfg, name, *, minimum=None) -> int:
    """Field ``name`` as an integer (not a bool), optionally ``>= minimum``."""
    value = getattr(cfg, name)
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(name, f"must be an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise ConfigError(name, f"must be an integer >= {minimum}, got {value!r}")
    return int(value)


def require_pair(cfg, name) -> tuple[float, float]:
    """Field ``name`` as two finite numbers."""
    value = getattr(cfg, name)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(name, f"expected two numbers, got {value!r}") from None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ConfigError(name, f"expected two finite numbers, got {value!r}")
    return float(arr[0]), float(arr[1])


# ----------------------------------------------------------------------------- private


def _to_tuple(value):
    if isinstance(value, list | tuple | np.ndarray):
        return tuple(_to_tuple(v) for v in value)
    return value.item() if isinstance(value, np.generic) else value


def _jsonable(value):
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def require_generator(rng, name="rng", *, optional=False):
    """Check that ``rng`` is a :class:`numpy.random.Generator` (or None when ``optional``).

    Randomness is passed explicitly as seeded generators; a seed, a legacy ``RandomState`` or
    the global state is refused with a ``TypeError`` naming the argument.
    """
    if optional and rng is None:
        return None
    if not isinstance(rng, np.random.Generator):
        what = "None or a numpy.random.Generator" if optional else "a numpy.random.Generator"
        raise TypeError(f"{name}: expected {what}, got {type(rng).__name__}")
    return rng
