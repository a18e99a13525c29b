"""One checker for every numeric parameter, in the spirit of ``sklearn.utils.check_scalar``.

scikit-learn's own raises ``TypeError`` / ``ValueError``; the package's contract is a typed
:class:`~beliefplan.errors.InvalidInputError` that names the parameter (a
:class:`~beliefplan.errors.ParameterRangeError` for a value outside a safe range), so the
checks are written once here rather than borrowed.
"""

from __future__ import annotations

import math
import numbers

from beliefplan.errors import InvalidInputError, ParameterRangeError

__all__ = ["check_scalar"]

_KINDS = ("int", "real")


def check_scalar(value, name: str, kind: str = "int", *, low=None, high=None,
                 low_open: bool = False, optional: bool = False, context: str | None = None):
    """``value`` checked as an integer or a finite real number within bounds.

    Parameters
    ----------
    value : object
        What the caller gave.
    name : str
        The parameter's name, as the caller knows it (it starts every message).
    kind : {"int", "real"}
        ``"int"``: an integral number (a bool is not one, and ``2.0`` is not either: it
        would silently become ``range(2)``). ``"real"``: a finite real number (not a bool
        or a string).
    low, high : number, optional
        The closed bounds (``low_open``: ``low`` itself is refused); None or an infinite
        bound is no bound.
    optional : bool
        Whether None is accepted (and returned).
    context : str, optional
        Where the parameter belongs (e.g. ``"MCPlanner"``): a value of the right kind
        outside the bounds then raises :class:`~beliefplan.errors.ParameterRangeError`
        naming the safe range; without it, an ``InvalidInputError`` saying what is expected.

    Returns
    -------
    int, float or None
        ``int(value)`` or ``float(value)``.

    Raises
    ------
    InvalidInputError
        A value of the wrong kind, or (without ``context``) outside the bounds.
    ParameterRangeError
        With ``context``: a value outside the bounds.
    """
    if kind not in _KINDS:
        raise ValueError(f"kind must be one of {_KINDS}; got {kind!r}")  # a caller's bug
    if optional and value is None:
        return None
    lo = None if low is None or low == -math.inf else low
    hi = None if high is None or high == math.inf else high
    what = _expected(kind, lo, hi, low_open, optional)
    if isinstance(value, bool) or not isinstance(
            value, numbers.Integral if kind == "int" else numbers.Real):
        raise InvalidInputError(f"{name} must be {what}; got {value!r}")
    v = int(value) if kind == "int" else float(value)
    if kind == "real" and not math.isfinite(v):
        if context is not None:
            raise ParameterRangeError(name, value, _bound(low, -math.inf),
                                      _bound(high, math.inf), context)
        raise InvalidInputError(f"{name} must be {what}; got {value!r}")
    below = lo is not None and (v < lo or (low_open and v == lo))
    above = hi is not None and v > hi
    if below or above:
        if context is not None:
            raise ParameterRangeError(name, value, _bound(low, -math.inf),
                                      _bound(high, math.inf), context)
        if above and not below and kind == "int":
            raise InvalidInputError(f"{name} must be at most {hi:,}; got {v:,}")
        raise InvalidInputError(f"{name} must be {what}; got {value!r}")
    return v


def _bound(b, default):
    return default if b is None else b


def _expected(kind: str, lo, hi, low_open: bool, optional: bool) -> str:
    """``"an integer >= 1"``, ``"a number in (0.0, 1.0]"``, ``"None or an integer >= 0"``."""
    what = "an integer" if kind == "int" else "a number"
    if lo is not None and hi is not None:
        what += f" in {'(' if low_open else '['}{lo}, {hi}]"
    elif lo is not None:
        what += f" {'>' if low_open else '>='} {lo}"
    elif hi is not None:
        what += f" <= {hi}"
    return f"None or {what}" if optional else what
