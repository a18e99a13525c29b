"""The statistics of the published figures: Wilson intervals and exact McNemar tests.

Every rate a run reports carries :func:`wilson_interval`; every comparison of two strategies
on the same trials carries :func:`mcnemar_p` (see the benchmark protocol).
"""

from __future__ import annotations

import numbers

from scipy.stats import binomtest

from beliefplan.errors import InvalidInputError

__all__ = ["mcnemar_p", "wilson_interval"]


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (scipy's ``binomtest``).

    Parameters
    ----------
    successes : int
        Events counted, ``0 <= successes <= n``.
    n : int
        Trials (>= 0).
    confidence : float
        Two-sided confidence level (default 95 %).

    Returns
    -------
    (float, float)
        Lower and upper bound in [0, 1]; ``(0.0, 1.0)`` when ``n == 0``.

    Raises
    ------
    InvalidInputError
        For counts that are not integers with ``0 <= successes <= n``.
    """
    for name, v in (("successes", successes), ("n", n)):
        if not isinstance(v, numbers.Integral) or isinstance(v, bool):
            raise InvalidInputError(f"{name} must be an integer; got {v!r}")
    if not 0 <= successes <= n:
        raise InvalidInputError(f"need 0 <= successes <= n; got successes={successes}, n={n}")
    if n == 0:
        return 0.0, 1.0
    ci = binomtest(int(successes), int(n)).proportion_ci(confidence, method="wilson")
    return float(ci.low), float(ci.high)


def mcnemar_p(a_only: int, b_only: int) -> float:
    """Exact two-sided McNemar p-value of paired binary outcomes.

    Parameters
    ----------
    a_only, b_only : int
        Discordant pairs: trials that succeed under one strategy and not the other.

    Returns
    -------
    float
        The binomial test of ``a_only`` out of ``a_only + b_only`` against one half
        (scipy's ``binomtest``); 1.0 without discordant pairs.
    """

    n = int(a_only) + int(b_only)
    return 1.0 if n == 0 else float(binomtest(int(a_only), n, 0.5).pvalue)
