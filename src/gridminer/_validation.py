"""Argument checks shared by the computational modules.

Every public function validates its inputs with these helpers so that bad input fails
early with a ``ValueError`` that names the offending argument, instead of propagating NaN
or a sign error into a result.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["as_float_array", "check_choice", "wrap_like"]


def as_float_array(
    name: str,
    value,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    nonpositive: bool = False,
    allow_nan: bool = False,
    lower: float | None = None,
    upper: float | None = None,
) -> np.ndarray:
    """Convert ``value`` to a float array and check it.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : array_like
        Scalar, sequence, ``numpy`` array or ``pandas`` Series/Index.
    positive, nonnegative, nonpositive : bool
        Sign constraints (NaN entries are exempt only when ``allow_nan``).
    allow_nan : bool
        Whether NaN entries are accepted. Infinities are never accepted.
    lower, upper : float, optional
        Inclusive bounds.

    Returns
    -------
    numpy.ndarray
        ``float64`` array (0-d for scalars).

    Raises
    ------
    ValueError
        If the value is not numeric or violates a constraint; the message names ``name``.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a number or an array of numbers, got {value!r}") from exc
    finite = np.isfinite(arr)
    ok = None  # None: every value is finite (the fast, common case)
    if not finite.all():
        nan = np.isnan(arr)
        if not allow_nan and nan.any():
            raise ValueError(f"{name}: contains NaN ({int(nan.sum())} of {arr.size} values)")
        if (~finite & ~nan).any():
            raise ValueError(f"{name}: contains infinite values")
        ok = finite
    checks = (
        (positive, lambda a: a > 0, "> 0"),
        (nonnegative, lambda a: a >= 0, ">= 0"),
        (nonpositive, lambda a: a <= 0, "<= 0"),
        (lower is not None, lambda a: a >= lower, f">= {lower}"),
        (upper is not None, lambda a: a <= upper, f"<= {upper}"),
    )
    for active, test, text in checks:
        if active:
            bad = ~test(arr) if ok is None else ok & ~test(arr)
            if bad.any():
                first = float(arr[bad].flat[0])
                raise ValueError(
                    f"{name}: must be {text}, got {first!r}"
                    + (f" ({int(bad.sum())} of {arr.size} values)" if arr.ndim else "")
                )
    return arr


def check_choice(name: str, value: str, choices) -> str:
    """Return ``value`` if it is one of ``choices``, else raise ``ValueError`` naming ``name``."""
    if value not in choices:
        raise ValueError(f"{name}: expected one of {sorted(choices)}, got {value!r}")
    return value


def wrap_like(result, *like):
    """Shape a computed array like the inputs: a Series when any input was one (keeping its
    index), a Python float for 0-d results, else the array."""
    for obj in like:
        if isinstance(obj, pd.Series):
            return pd.Series(np.broadcast_to(result, obj.shape), index=obj.index)
    if np.ndim(result) == 0:
        return float(result)
    return result
