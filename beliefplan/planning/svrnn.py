"""The paper's SVR-NN baseline: act on the nearest category to the latest estimate.

Gemici & Saxena (Sec. VII-C): perform a random information action, take the property
estimate the SVRs make from it, find the nearest food category in property space and perform
that category's best task action for the subgoal. When the estimate lies farther from the
nearest category than half the mean distance between categories, perform a new information
action instead; its estimate replaces the previous one. No belief is kept: observations are
not combined, and the belief argument is ignored.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from beliefplan.errors import InvalidInputError
from beliefplan.planning.base import (
    Planner,
    _table_space,
    check_generator,
    normalize_history,
)
from beliefplan.validation import check_scalar

__all__ = ["SVRNNPlanner"]


class SVRNNPlanner(Planner):
    """Nearest-category planner on the latest estimate (registry id ``"svr-nn"``).

    Parameters
    ----------
    table : RewardTable
        Its category prototypes (K, d) are the categories; its rewards (A, K) give each
        category's best task action.
    threshold_factor : float
        An estimate is trusted when its Euclidean distance to the nearest prototype is at
        most ``threshold_factor`` times the mean pairwise distance between prototypes
        (> 0; the paper's 0.5). Distances are measured in the normalized coordinates of the
        table's property space (``(y - low) / (high - low)``, the values themselves in the
        default space), so that units do not distort them.
    prefer_new_info : bool
        When an info action is needed, draw it uniformly among the info actions not yet
        performed on this object (the paper's "a new information gathering action"), or
        among all info actions when each has been performed or when this is False.

    Attributes
    ----------
    threshold : float
        The distance threshold, ``threshold_factor`` times the mean pairwise prototype
        distance (with a single category, any estimate is trusted).

    Raises
    ------
    InvalidInputError
        For a table without the reward-table interface or a non-numeric factor.
    ParameterRangeError
        For ``threshold_factor`` not > 0.

    Notes
    -----
    The estimate is ``obs.mean`` of the newest entry of ``history`` that has an
    observation; its covariance is ignored (SVR-NN uses point estimates).
    """

    def __init__(self, table, threshold_factor: float = 0.5, prefer_new_info: bool = True):
        super().__init__(table)
        self.threshold_factor = check_scalar(threshold_factor, "threshold_factor", "real",
                                             low=0.0, low_open=True, context="SVRNNPlanner")
        if not isinstance(prefer_new_info, bool | np.bool_):
            raise InvalidInputError(f"prefer_new_info must be True or False; "
                                    f"got {prefer_new_info!r}")
        self.prefer_new_info = bool(prefer_new_info)
        protos = np.asarray(table.prototypes, dtype=float)
        self._space = _table_space(table)
        if self._space is not None:
            protos = self._space.normalize(protos)
        self._prototypes = protos
        k = protos.shape[0]
        if k > 1:
            d = np.linalg.norm(protos[:, None, :] - protos[None, :, :], axis=-1)
            mean_pairwise = float(d[np.triu_indices(k, 1)].mean())
            self.threshold = self.threshold_factor * mean_pairwise
        else:
            self.threshold = np.inf
        self._info = self.info_indices()

    @staticmethod
    def latest_estimate(history: Sequence) -> np.ndarray | None:
        """The mean (d,) of the newest observation in ``history``, or None when there is none."""
        for _, obs in reversed(normalize_history(history)):
            if obs is not None:
                return np.asarray(obs.mean, dtype=float)
        return None

    def nearest_category(self, estimate) -> tuple[int, float]:
        """Column of the nearest prototype to ``estimate`` (d,) and its Euclidean distance
        (in normalized coordinates for a table with a property space of its own).

        Ties go to the category that comes first in the table.

        Raises
        ------
        InvalidInputError
            For an estimate of another dimension than the table's, naming both.
        """
        y = np.asarray(estimate, dtype=float)
        dim = self._prototypes.shape[1]
        if y.shape != (dim,):
            raise InvalidInputError(
                f"the estimate has shape {y.shape} but the reward table's prototypes are over "
                f"d = {dim} properties; expected shape ({dim},)")
        if self._space is not None:
            y = self._space.normalize(y)
        d = np.linalg.norm(self._prototypes - y[None], axis=1)
        k = int(np.argmin(d))
        return k, float(d[k])

    def choose(self, belief, subgoal: str, rng: np.random.Generator,
               history: Sequence = ()) -> str:
        """The nearest category's best task action, or a (new) random info action.

        Parameters
        ----------
        belief : object
            Ignored (SVR-NN keeps no belief).
        subgoal : str
            One of ``table.subgoals``.
        rng : numpy.random.Generator
            One draw when an info action is chosen, none otherwise.
        history : sequence
            The newest observation in it is the property estimate.

        Returns
        -------
        str

        Raises
        ------
        UnknownNameError
            For an unknown subgoal (lists the known ones).
        InvalidInputError
            For a malformed rng or history.
        """
        task = self.task_indices(subgoal)
        entries = normalize_history(history)
        check_generator(rng)
        estimate = self.latest_estimate(entries)
        if estimate is not None:
            k, dist = self.nearest_category(estimate)
            if dist <= self.threshold or len(self._info) == 0:
                # first maximum: ties go to the earlier task action in table order
                best = task[int(np.argmax(np.asarray(self.table.rewards)[task, k]))]
                return self.table.actions[int(best)]
        pool = self._info
        if self.prefer_new_info:
            done = {action for action, _ in entries}
            fresh = pool[[self.table.actions[j] not in done for j in pool]]
            if len(fresh):
                pool = fresh
        if len(pool) == 0:
            raise InvalidInputError(
                "SVR-NN needs an information action to estimate the object, and the reward "
                "table has none")
        return self.table.actions[int(pool[rng.integers(len(pool))])]
