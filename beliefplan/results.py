"""What a run produces: one record per trial (with its observations and belief summaries)
and the task's result over all of them, printed as the paper's tables.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from beliefplan.errors import (
    InvalidInputError,
    UnknownNameError,
)

__all__ = ["BY_PROBE_REASON", "RESULTS", "STEP_KINDS", "BeliefSummary", "ObservationSummary",
           "TaskResult", "TrialRecord", "wilson_interval"]

#: z of a two-sided 95 % normal interval.
Z95 = 1.959963984540054

#: Trial results.
RESULTS = ("success", "failure", "undecided")
#: The kitchen's reason for a cut or split that an earlier probe already did (the object
#: was in pieces before the task action); such successes are counted apart as well.
BY_PROBE_REASON = "already in pieces from an earlier probe"
#: Step kinds: an info action, the best task action for the object's true category,
#: another task action.
STEP_KINDS = ("info", "best", "other")


# ----------------------------------------------------------------------------- statistics
def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    Parameters
    ----------
    successes : int
        Events counted, ``0 <= successes <= n``.
    n : int
        Trials (>= 0).
    z : float
        Normal quantile (default: 95 % two-sided).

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
    p = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4 * n * n)) / denom
    # the exact ends: 0 and n events give a bound at 0 and 1 (no round-off outside)
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def _frozen_array(value, shape: tuple, name: str) -> np.ndarray:
    """A read-only float copy of ``value`` with the given shape (``None``: any length)."""
    arr = np.array(value, dtype=float)
    if arr.ndim != len(shape) or any(n is not None and a != n
                                     for a, n in zip(arr.shape, shape, strict=True)):
        want = "(" + ", ".join("K" if n is None else str(n) for n in shape) + ")"
        raise InvalidInputError(f"{name} must have shape {want}; got shape {arr.shape}")
    arr.setflags(write=False)
    return arr


class _ArrayRecord:
    """Equality by exact array contents, and read-only arrays again after unpickling."""

    _arrays: tuple = ()

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        for name in self.__dataclass_fields__:
            a, b = getattr(self, name), getattr(other, name)
            if name in self._arrays:
                if not np.array_equal(a, b):
                    return False
            elif a != b:
                return False
        return True

    __hash__ = None

    def __setstate__(self, state: dict) -> None:
        for name, value in state.items():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, name, value)


@dataclass(frozen=True, eq=False, repr=False)
class ObservationSummary(_ArrayRecord):
    """What perception returned for one info action of a trial.

    Parameters
    ----------
    action : str
    mean : numpy.ndarray, shape (6,)
        The estimate in property space.
    cov : numpy.ndarray, shape (6, 6)
        Its error covariance.
    """

    action: str
    mean: np.ndarray
    cov: np.ndarray
    _arrays = ("mean", "cov")

    def __post_init__(self):
        object.__setattr__(self, "mean", _frozen_array(self.mean, (6,), "mean"))
        object.__setattr__(self, "cov", _frozen_array(self.cov, (6, 6), "cov"))

    def __repr__(self) -> str:
        mean = np.array2string(self.mean, precision=3, separator=", ")
        return f"ObservationSummary({self.action!r}, mean={mean})"

    @classmethod
    def of(cls, obs) -> ObservationSummary:
        """The summary of an :class:`~beliefplan.perception.Observation`."""
        return cls(obs.action, obs.mean, obs.cov)


@dataclass(frozen=True, eq=False, repr=False)
class BeliefSummary(_ArrayRecord):
    """A Gaussian-mixture belief's components at one step of a trial.

    Parameters
    ----------
    weights : numpy.ndarray, shape (K,)
    means : numpy.ndarray, shape (K, 6)
    covs : numpy.ndarray, shape (K, 6, 6)
    """

    weights: np.ndarray
    means: np.ndarray
    covs: np.ndarray
    _arrays = ("weights", "means", "covs")

    def __post_init__(self):
        w = _frozen_array(self.weights, (None,), "weights")
        k = w.shape[0]
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "means", _frozen_array(self.means, (k, 6), "means"))
        object.__setattr__(self, "covs", _frozen_array(self.covs, (k, 6, 6), "covs"))

    def __repr__(self) -> str:
        return f"BeliefSummary(K={self.weights.shape[0]}, max weight={self.weights.max():.3f})"

    @classmethod
    def of(cls, belief) -> BeliefSummary:
        """The summary of a :class:`~beliefplan.belief.MixtureBelief`."""
        return cls(belief.weights, belief.means, belief.covs)


@dataclass(frozen=True)
class TrialRecord:
    """One trial of one strategy.

    Attributes
    ----------
    strategy : str
    index : int
        The trial number (the same object for every strategy).
    category : str
        The object's true category.
    subgoal : str
    instance_id : int or None
        The data set's instance id when the object is one of its test instances.
    actions : tuple of str
        The actions performed, in order.
    kinds : tuple of str
        Per action: ``"info"``, ``"best"`` (a best task action for the true category) or
        ``"other"`` (another task action).
    result : {"success", "failure", "undecided"}
    reason : str
        The kitchen's reason, or why no task action was performed.
    best : tuple of str
        The best task actions for the true category and the subgoal.
    details : dict of str to float
        The kitchen's outcome details (empty without a task action).
    observations : tuple of (ObservationSummary or None)
        Per action, what perception returned for an info action; ``None`` for the task
        action. Empty for records built without them.
    beliefs : tuple of BeliefSummary
        The prior belief, then the belief after every action (length ``len(actions) + 1``;
        a task action leaves it unchanged). Empty for records built without them.
    """

    strategy: str
    index: int
    category: str
    subgoal: str
    instance_id: int | None
    actions: tuple
    kinds: tuple
    result: str
    reason: str
    best: tuple
    details: dict = field(default_factory=dict)
    observations: tuple = ()
    beliefs: tuple = ()

    @property
    def acted(self) -> bool:
        """Whether a task action was performed."""
        return bool(self.kinds) and self.kinds[-1] != "info"


# ------------------------------------------------------------------------------- results
@dataclass(frozen=True)
class TaskResult:
    """The trials of a task run, per strategy, and the paper-like tables they make.

    Attributes
    ----------
    task : str
    seed : int
    trials : int
        Trials per strategy.
    max_steps : int
    headline : {"success", "failure"}
        The rate ``ci95`` bounds (the task's headline: salad success, food failure).
    no_task_action : {"failure", "undecided"}
        How a trial without a task action counted.
    strategies : tuple of str
    records : dict of str to tuple of TrialRecord
        Per strategy, its trials in order.
    subgoals : tuple of str
        The task's subgoals, in the reward table's order.
    rewards : str
        The reward table's name.

    Notes
    -----
    ``steps`` shares are cumulative, as in the paper's Figs. 10 and 11: at step ``s`` a trial
    is ``"info"`` while its ``s``-th action is an info action, and ``"best"`` / ``"other"``
    from the step of its task action on (a best task action for the object's true category
    by the reward table, or another). Every step's shares sum to 1; a trial that never acts
    is ``"info"`` at every step.
    """

    task: str
    seed: int
    trials: int
    max_steps: int
    headline: str
    no_task_action: str
    strategies: tuple
    records: dict
    subgoals: tuple
    rewards: str = "expert"

    # -- per strategy -----------------------------------------------------------------
    def _recs(self, strategy: str) -> tuple:
        if strategy not in self.records:
            raise UnknownNameError("strategy", strategy, self.strategies)
        return self.records[strategy]

    def counts(self, strategy: str, subgoal: str | None = None) -> dict[str, int]:
        """Trials and results of a strategy (optionally of one subgoal).

        Returns
        -------
        dict
            ``{"trials", "success", "failure", "undecided"}``.
        """
        recs = [r for r in self._recs(strategy) if subgoal is None or r.subgoal == subgoal]
        out = {"trials": len(recs)}
        for res in RESULTS:
            out[res] = sum(r.result == res for r in recs)
        return out

    def successes_by_probe(self, strategy: str) -> int:
        """Successes where a probe had already left the object in pieces."""
        return sum(r.result == "success" and r.reason == BY_PROBE_REASON
                   for r in self._recs(strategy))

    def steps(self, strategy: str) -> list[dict[str, float]]:
        """Per step, the shares of trials gathering information / done best / done other.

        Returns
        -------
        list of dict, length max_steps
            ``{"info", "best", "other"}`` shares summing to 1 (see the class notes).
        """
        recs = self._recs(strategy)
        out = []
        for s in range(self.max_steps):
            tally = dict.fromkeys(STEP_KINDS, 0)
            for r in recs:
                # a trial that acted before step s keeps its task action's kind
                # (a planner that stopped without acting is still "info")
                kind = r.kinds[s] if s < len(r.kinds) else (r.kinds[-1] if r.acted else "info")
                tally[kind] += 1
            n = max(len(recs), 1)
            out.append({k: tally[k] / n for k in STEP_KINDS})
        return out

    def summary(self, strategy: str) -> dict:
        """The JSON summary of one strategy (see :meth:`to_dict`)."""
        c = self.counts(strategy)
        n = c["trials"]
        ci = {res: list(wilson_interval(c[res], n)) for res in ("success", "failure")}
        recs = self._recs(strategy)
        return {
            "success_rate": c["success"] / n if n else 0.0,
            "failure_rate": c["failure"] / n if n else 0.0,
            "ci95": ci[self.headline],
            "ci95_of": f"{self.headline}_rate",
            "undecided_rate": c["undecided"] / n if n else 0.0,
            "successes": c["success"],
            "failures": c["failure"],
            "undecided": c["undecided"],
            "ci95_success": ci["success"],
            "ci95_failure": ci["failure"],
            "successes_by_probe": self.successes_by_probe(strategy),
            "best_rate": sum(r.acted and r.kinds[-1] == "best" for r in recs) / n if n else 0.0,
            "mean_steps": float(np.mean([len(r.actions) for r in recs])) if n else 0.0,
            "per_subgoal": {sg: self.counts(strategy, sg) for sg in self.subgoals},
            "steps": self.steps(strategy),
        }

    def to_dict(self) -> dict:
        """The result as plain JSON-ready data.

        Returns
        -------
        dict
            ``{"task", "seed", "trials", "strategies": {name: {"success_rate",
            "failure_rate", "ci95": [lo, hi], "per_subgoal": {subgoal: {"trials", "success",
            "failure"}}, "steps": [{"info", "best", "other"}, ...]}}}``, plus
            ``"max_steps"``, ``"headline"``, ``"no_task_action"``, ``"rewards"`` and, per
            strategy, ``"ci95_of"`` (which rate ``ci95`` bounds: the task's headline,
            ``"success_rate"`` for salad, ``"failure_rate"`` for food), ``"ci95_success"``,
            ``"ci95_failure"``, ``"undecided_rate"``, the counts, ``"successes_by_probe"``
            (successes where a probe had already left the object in pieces), ``"best_rate"``
            (share of trials whose task action was a best one) and ``"mean_steps"``; per
            subgoal also
            ``"undecided"``. Rates are shares in [0, 1]; intervals are Wilson 95 %.
        """
        return {
            "task": self.task,
            "seed": self.seed,
            "trials": self.trials,
            "max_steps": self.max_steps,
            "headline": self.headline,
            "no_task_action": self.no_task_action,
            "rewards": self.rewards,
            "strategies": {s: self.summary(s) for s in self.strategies},
        }

    def __str__(self) -> str:
        lines = []
        undecided = ("a trial without a task action failed" if self.no_task_action == "failure"
                     else "a trial without a task action is undecided (neither)")
        lines.append(f"task {self.task!r}: {self.trials} trials per strategy, at most "
                     f"{self.max_steps} steps, seed {self.seed}, reward table {self.rewards!r}")
        lines.append(f"success = the task action reached the subgoal in the kitchen; {undecided}")
        lines.append("")
        w = max(8, *(len(s) for s in self.strategies))
        hl = self.headline
        head = (f"{'strategy':<{w}}  {'success':>14}  {'failure':>14}  {'undecided':>14}  "
                f"95% CI of {hl} rate")
        lines.append(head)
        for s in self.strategies:
            c = self.counts(s)
            n = c["trials"]

            def cell(k, c=c, n=n):
                return f"{c[k]:>3}/{n:<3} {100 * c[k] / max(n, 1):5.1f}%"

            lo, hi = wilson_interval(c[hl], n)
            lines.append(f"{s:<{w}}  {cell('success')}  {cell('failure')}  "
                         f"{cell('undecided')}  [{100 * lo:.1f}, {100 * hi:.1f}] %")
        made = {s: self.successes_by_probe(s) for s in self.strategies}
        if any(made.values()):
            lines.append("successes a probe made (the object was in pieces before the task "
                         "action): " + ", ".join(f"{s} {k}" for s, k in made.items()))
        lines.append("")
        lines.append("per subgoal: success / failure / trials (cf. the paper's Table III)")
        cols = [*self.subgoals, "all"]
        lines.append(f"{'strategy':<{w}}  " + "  ".join(f"{c:>11}" for c in cols))
        for s in self.strategies:
            cells = []
            for sg in cols:
                c = self.counts(s, None if sg == "all" else sg)
                cells.append(f"{c['success']}/{c['failure']}/{c['trials']}")
            lines.append(f"{s:<{w}}  " + "  ".join(f"{c:>11}" for c in cells))
        lines.append("")
        lines.append("per step: % of trials still gathering information / done with the best "
                     "task action / done with another (cf. Figs. 10, 11)")
        lines.append(f"{'strategy':<{w}}  " + "  ".join(
            f"{'step ' + str(k + 1):>11}" for k in range(self.max_steps)))
        for s in self.strategies:
            cells = [f"{100 * d['info']:.0f}/{100 * d['best']:.0f}/{100 * d['other']:.0f}"
                     for d in self.steps(s)]
            lines.append(f"{s:<{w}}  " + "  ".join(f"{c:>11}" for c in cells))
        return "\n".join(lines)
