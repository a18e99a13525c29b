"""Gemici & Saxena's planner: the action of highest expected immediate reward.

Draw M samples from the belief, interpolate every action's reward at every sample (one
vectorized :meth:`RewardTable.rewards_all` call), average over the samples and take the
allowed action with the highest mean (Sec. VII-B). Information actions earn their place
through their own rewards: the expert table gives them a moderate reward everywhere, so they
win while the belief still puts weight on categories where every task action is risky.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import numpy as np

from beliefplan.errors import InvalidInputError
from beliefplan.planning.base import (
    DEFAULT_SAMPLES,
    Planner,
    _draw,
    check_generator,
    check_probe_damage,
    check_spoil_value,
    normalize_history,
)
from beliefplan.planning.mc import check_horizon
from beliefplan.validation import check_scalar

__all__ = ["GreedyPlanner"]


class GreedyPlanner(Planner):
    """Monte-Carlo expected-immediate-reward planner (the paper's; registry id ``"greedy"``).

    Parameters
    ----------
    table : RewardTable
        Rewards of the actions over the property space.
    n_samples : int
        Samples M drawn from the belief per decision (>= 1; the paper does not give M).
    max_info_uses : int or None
        How many times one information action may be performed on one object. With an
        integer ``n >= 0``, an info action that appears ``n`` or more times in ``history``
        is no longer allowed; when every info action is used up, only the subgoal's task
        actions remain. Default 1, as the paper's robot gathers information with different
        actions and as ``run_task`` runs it (the choice and its seed:
        :data:`beliefplan.experiment.runner.DEFAULT_PLANNER_OPTIONS`). ``None``: without
        limit, so the planner may repeat the most rewarding info action.
    clip : bool
        Clip the belief samples to the property range ([0, 1], or the bounds of the table's
        own property space) before interpolating
        (default False: the interpolation is defined everywhere, and clipping would pile
        the Gaussian tails onto the faces of the cube).
    max_steps : int or None
        Actions a trial allows on one object. With a limit, the last step offers no info
        action (nothing could follow the probe); ``None`` (default, the paper's planner):
        the planner does not know the horizon and may probe at the last step.
    no_act_value : float or None
        Needs ``max_steps``: where the action the planner would take is a task action whose
        expected reward is below this value (at the last step, or with every probe used
        up), :meth:`choose` returns None (stop). ``None`` (default): act.
    max_probes : int or None
        How many info actions, of any kind, one object may get (``None``, the default: no
        limit beyond ``max_info_uses``). ``1`` is the greedy of the registry id
        ``"greedy-1probe"``: it chooses its first probe as greedy does and then must act,
        so paired against ``"greedy"`` it measures what the later probes tell the belief.
    probe_damage : mapping, optional
        ``{subgoal: {info action: {category: p}}}``, the probability that a probe spoils
        the subgoal (:func:`~beliefplan.planning.base.check_probe_damage`). With it, a
        probe is worth its reward where it leaves the object whole and ``spoil_value``
        where it spoils it (:meth:`expected_values`): the registry id ``"greedy-safe"``,
        to which ``run_task`` gives the kitchen's measured damage under the task rule
        ``probe_damage="spoils"``. None (default): the paper's planner, blind to damage.
    spoil_value : float
        The value of an object a probe spoiled, on the table's scale (default -1: a sure
        failure).

    Raises
    ------
    InvalidInputError
        For a bad ``n_samples`` or ``max_info_uses``, or a table without the reward-table
        interface.

    Notes
    -----
    Ties (equal mean rewards, e.g. a belief whose samples all lie on one prototype) go to
    the action that comes first in the table's action order, so a decision depends only on
    the samples. The samples, and hence the decision, depend on ``rng``.
    """

    def __init__(self, table, n_samples: int = DEFAULT_SAMPLES,
                 max_info_uses: int | None = 1, clip: bool = False,
                 max_steps: int | None = None, no_act_value: float | None = None,
                 max_probes: int | None = None, probe_damage=None,
                 spoil_value: float = -1.0):
        super().__init__(table)
        self.n_samples = check_scalar(n_samples, "n_samples", low=1)
        # None: no limit
        self.max_info_uses = check_scalar(max_info_uses, "max_info_uses", low=0, optional=True)
        self.max_probes = check_scalar(max_probes, "max_probes", low=0, optional=True)
        if not isinstance(clip, bool | np.bool_):
            raise InvalidInputError(f"clip must be True or False; got {clip!r}")
        self.clip = bool(clip)
        self.max_steps, self.no_act_value = check_horizon(max_steps, no_act_value)
        if self.no_act_value is not None and self.max_steps is None:
            # without the horizon the planner never reaches the step where it may stop, so
            # the setting would silently do nothing
            raise InvalidInputError("no_act_value needs max_steps (the step limit at which "
                                    "the planner may stop instead of acting); got "
                                    f"no_act_value={no_act_value!r} and max_steps=None")
        self._damage = check_probe_damage(table, probe_damage)
        self.probe_damage = probe_damage
        self.spoil_value = check_spoil_value(spoil_value)

    def candidates(self, subgoal: str, history: Sequence = ()) -> np.ndarray:
        """Rows of ``table.actions`` the planner may choose now, in table order.

        Parameters
        ----------
        subgoal : str
        history : sequence, optional
            See :func:`~beliefplan.planning.base.normalize_history`.

        Returns
        -------
        numpy.ndarray of int, shape (n,)
            The allowed actions less the info actions used up (see ``max_info_uses`` and
            ``max_probes``).
        """
        idx = self.allowed_indices(subgoal)
        entries = normalize_history(history)
        if self.max_steps is not None and len(entries) >= self.max_steps - 1:
            return idx[[self.table.kinds[j] != "info" for j in idx]]  # the last step: act
        if self.max_probes is not None and len(entries) >= self.max_probes:
            return idx[[self.table.kinds[j] != "info" for j in idx]]  # probes used up: act
        if self.max_info_uses is None:
            return idx
        used = Counter(action for action, _ in entries)
        keep = [self.table.kinds[j] != "info" or used[self.table.actions[j]] < self.max_info_uses
                for j in idx]
        return idx[keep]

    def choose(self, belief, subgoal: str, rng: np.random.Generator,
               history: Sequence = ()) -> str | None:
        """The allowed action with the highest Monte-Carlo expected reward.

        Parameters
        ----------
        belief : MixtureBelief
            Only ``belief.sample(n_samples, rng)`` is used.
        subgoal : str
            One of ``table.subgoals``.
        rng : numpy.random.Generator
        history : sequence, optional
            Only counted, for ``max_info_uses``.

        Returns
        -------
        str or None
            None: stop (only with ``max_steps`` and ``no_act_value``).

        Raises
        ------
        UnknownNameError
            For an unknown subgoal (lists the known ones).
        InvalidInputError
            For a malformed belief, rng or history.
        """
        idx = self.candidates(subgoal, history)
        check_generator(rng)
        values = self.expected_values(_draw(belief, self.n_samples, rng, self.clip,
                                            self.table), subgoal)
        if not np.all(np.isfinite(values[idx])):  # argmax would silently take a NaN
            raise InvalidInputError(
                "expected rewards are not finite; the belief's samples or the table are broken")
        # argmax returns the first maximum: ties go to the earlier action in table order
        best = int(idx[np.argmax(values[idx])])
        if (self.no_act_value is not None and self.max_steps is not None
                and self.table.kinds[best] != "info" and values[best] < self.no_act_value):
            return None  # the last step, or only task actions left: none beats not acting
        return self.table.actions[best]
