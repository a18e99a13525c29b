"""The paper's Random strategy: any information action or one of the subgoal's task actions.

Given a subgoal, it "chooses either an information gathering action or one of the actions
that are designed to reach that subgoal" and "disregards actions designed to reach other
subgoals" (Gemici & Saxena, Sec. VII-C). The belief is ignored.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from beliefplan.errors import InvalidInputError, ParameterRangeError
from beliefplan.planning.base import Planner, check_generator, normalize_history

__all__ = ["RandomPlanner"]


class RandomPlanner(Planner):
    """Uniformly random allowed action (registry id ``"random"``).

    Parameters
    ----------
    table : RewardTable
        Defines the actions, their kinds and subgoals (the rewards are not used).
    info_probability : float or None
        ``None`` (default): every allowed action (the subgoal's task actions and the
        information actions) is equally likely. A number ``p`` in [0, 1]: an information
        action with probability ``p`` (then uniformly which), else a uniformly chosen task
        action of the subgoal; ``p = 0.5`` reads the paper's "either ... or" as a coin flip.

    Raises
    ------
    InvalidInputError
        For a table without the reward-table interface or a non-numeric probability.
    ParameterRangeError
        For ``info_probability`` outside [0, 1].
    """

    def __init__(self, table, info_probability: float | None = None):
        super().__init__(table)
        if info_probability is not None:
            try:
                p = float(info_probability)
            except (TypeError, ValueError):
                raise InvalidInputError(
                    f"info_probability must be None or a number in [0, 1]; "
                    f"got {info_probability!r}"
                ) from None
            if not (np.isfinite(p) and 0.0 <= p <= 1.0):
                raise ParameterRangeError("info_probability", info_probability, 0.0, 1.0,
                                          "RandomPlanner")
            info_probability = p
        self.info_probability = info_probability

    def choose(self, belief, subgoal: str, rng: np.random.Generator,
               history: Sequence = ()) -> str:
        """A random allowed action.

        Parameters
        ----------
        belief : object
            Ignored (part of the interface).
        subgoal : str
            One of ``table.subgoals``.
        rng : numpy.random.Generator
            One or two draws per decision.
        history : sequence, optional
            Checked, otherwise ignored.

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
        idx = self.allowed_indices(subgoal)
        normalize_history(history)
        check_generator(rng)
        if self.info_probability is None:
            return self.table.actions[int(idx[rng.integers(len(idx))])]
        info = self.info_indices()
        task = self.task_indices(subgoal)
        group = info if (len(task) == 0 or (len(info) and rng.random() < self.info_probability)
                         ) else task
        return self.table.actions[int(group[rng.integers(len(group))])]
