"""One trial's record: its actions and result, and the observations and beliefs it met.

A :class:`TrialRecord` is what a trial returns, what a worker sends back and what a line of
``trials.jsonl`` holds (:mod:`beliefplan.experiment.trial_codec`);
:class:`~beliefplan.experiment.results.TaskResult` tallies them. The summaries keep
read-only copies of their arrays, so a record compares by content and stays immutable
across processes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from beliefplan.errors import InvalidInputError

__all__ = ["RESULTS", "STEP_KINDS", "BeliefSummary", "ObservationSummary", "TrialRecord"]

#: Trial results.
RESULTS = ("success", "failure", "undecided")
#: Step kinds: an info action, the best task action for the object's true category,
#: another task action.
STEP_KINDS = ("info", "best", "other")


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
