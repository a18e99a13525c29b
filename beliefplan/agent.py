"""A robot loop without the kitchen: the decisions of a trial, one step at a time.

:class:`Agent` holds what a trial of :func:`beliefplan.run_task` holds (a fitted perceiver,
the prior over haptic categories, a planner reading a reward table, a subgoal) and lets the
caller do the acting: ask :meth:`Agent.next_action`, probe the object with a robot of one's
own, hand the recording to :meth:`Agent.observe`, repeat until a task action comes back.
It is the runner's own loop (:class:`~beliefplan.planning.loop.DecisionLoop`), built from
names and checked: with the same inputs (models, table, planner settings, decision
generator and recordings) it makes the same decisions as ``run_task``'s trials.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.planning.base import Planner
from beliefplan.planning.loop import OUT_OF_DISTRIBUTION, DecisionLoop, is_out_of_distribution
from beliefplan.properties import DEFAULT_SPACE
from beliefplan.validation import check_scalar

__all__ = ["Agent", "nearest_categories"]

class Agent(DecisionLoop):
    """Decide, probe by probe, whether to keep probing an object or to act on it.

    Parameters
    ----------
    models : FittedModels, mapping or tuple
        The fitted perceiver and the haptic categories: a
        :class:`~beliefplan.experiment.models.FittedModels` (what ``fit_models`` returns),
        a mapping with ``"perceiver"`` and ``"categories"``, or a ``(perceiver,
        categories)`` pair.
    table : RewardTable, str or path
        The reward table (a built-in name such as ``"expert"``, a file, or a table). Its
        info actions the perceiver was not fitted on are dropped, and the columns of
        ``unseen`` categories, as ``run_task`` does. Its property space must be the
        perceiver's.
    planner : str or Planner
        A registry id (``"greedy"``, ``"mc"``, ...; built with ``run_task``'s defaults and
        ``planner_options``) or a planner built on ``table``.
    subgoal : str
        One of the table's subgoals (``"cut"``, ``"split"``, ...).
    max_steps : int
        Actions allowed on the object (probes and the task action), as a task's
        ``max_steps``; after that :meth:`next_action` returns None.
    rng : numpy.random.Generator or int, optional
        The planner's random stream (an int seeds a new generator; default 0). To repeat
        trial ``i`` of a run with seed ``s``:
        ``beliefplan.experiment.trials.trial_streams(s, i, max_steps)[1]``.
    prior, rule : str
        The prior weights (``"uniform"`` or ``"counts"``) and the belief update rule
        (``"bayes"`` or ``"paper"``), as ``run_task`` takes them.
    planner_options : mapping, optional
        Keyword arguments of the planner (over ``run_task``'s defaults), for a registry id.
    no_task_action : {"undecided", "failure"}
        What not acting counts as (the planners that plan to the horizon read it).
    unseen : sequence of str
        Categories the planners must not read in the table: ``run_task`` hides those its
        catalog marks unseen (tofu) and those of ``--unseen``.
    out_of_distribution : {"skip", "use"}
        What to do with a probe whose recording the perceiver flags as lying far outside
        its training data (``Observation.meta["out_of_distribution"]``, e.g. a flat
        all-zero recording): ``"skip"`` (default) keeps it in ``history`` but out of the
        belief and out of what the planner is told of the history, so that the planner
        probes again or, when the steps run out, does not act;
        ``"use"`` folds it in like any other (``run_task``'s trials do, in the kitchen).
    extent : array_like, shape (3,), optional
        The object's narrow width, wide width and height as a camera measured them, m
        (:func:`beliefplan.sim.vision.look`): required by a table whose outcome models
        read it (``learn_rewards(instance=True, extent=True)``), ignored otherwise.

    Attributes
    ----------
    space : PropertySpace
        The perceiver's property space (the table's too).
    belief : MixtureBelief
        The current belief.
    prior : MixtureBelief
        The belief before any probe.
    history : list of (str, Observation)
        The probes observed so far (skipped ones included).
    skipped : list of int
        Indices into ``history`` of the probes kept out of the belief (see
        ``out_of_distribution``).
    actions : list of str
        Every action returned so far (probes and the task action).
    decision : str or None
        The task action chosen, once there is one.

    Examples
    --------
    >>> agent = Agent(models, "expert", subgoal="cut")          # doctest: +SKIP
    >>> while (action := agent.next_action()) in agent.info_actions:   # doctest: +SKIP
    ...     agent.observe(my_robot.probe(action))
    >>> my_robot.execute(action)                                 # doctest: +SKIP
    """

    def __init__(self, models, table, planner="greedy", subgoal: str | None = None, *,
                 max_steps: int = 3, rng=None, prior: str = "uniform", rule: str = "bayes",
                 planner_options: Mapping | None = None, no_task_action: str = "undecided",
                 unseen=(), out_of_distribution: str = "skip", extent=None):
        from beliefplan.planning.setup import DecisionSetup
        from beliefplan.rewards import RewardTable

        self.perceiver, categories = _unpack(models)
        given = table if isinstance(table, RewardTable) else RewardTable.load(table)
        self.space = space = getattr(self.perceiver, "properties_", None) or DEFAULT_SPACE
        if given.properties != space:
            raise InvalidInputError(
                f"reward table {given.name!r} is over {given.properties!r} but the perceiver "
                f"estimates {space!r}: the table's prototypes must be in the perceiver's "
                "property space")
        if isinstance(unseen, str) or not all(isinstance(c, str) for c in unseen):
            raise InvalidInputError(f"unseen must be a sequence of category names; got "
                                    f"{unseen!r}")
        setup = DecisionSetup.build(given, self.perceiver, categories, hidden=unseen,
                                    prior=prior, rule=rule)
        self.table = setup.table
        if not isinstance(subgoal, str) or subgoal not in self.table.subgoals:
            raise UnknownNameError("subgoal", subgoal, self.table.subgoals)
        self.subgoal = subgoal
        self.max_steps = check_scalar(max_steps, "max_steps", low=1)
        if no_task_action not in ("undecided", "failure"):
            raise UnknownNameError("no_task_action", no_task_action, ("undecided", "failure"))
        if out_of_distribution not in OUT_OF_DISTRIBUTION:  # before a planner is built
            raise UnknownNameError("out_of_distribution", out_of_distribution,
                                   OUT_OF_DISTRIBUTION)
        if isinstance(planner, Planner):
            if planner_options:
                raise InvalidInputError("planner_options apply to a planner given by name; "
                                        "this one is already built")
            self.planner = planner
        elif isinstance(planner, str):
            self.planner = setup.planner(planner, planner_options, max_steps=self.max_steps,
                                         no_task_action=no_task_action)
        else:
            raise InvalidInputError(f"planner must be a registry id or a Planner; got "
                                    f"{type(planner).__name__}")
        if rng is None or (isinstance(rng, int | np.integer) and not isinstance(rng, bool)):
            rng = np.random.default_rng(0 if rng is None else int(rng))
        if not isinstance(rng, np.random.Generator):
            raise InvalidInputError(f"rng must be a numpy Generator or an int seed; got "
                                    f"{type(rng).__name__}")
        super().__init__(self.perceiver, self.table, self.planner, setup.prior, subgoal,
                         self.max_steps, rng, out_of_distribution, extent)

    def explain(self) -> str:
        """What the agent believes and why it acts: a few lines of text.

        The probes and their estimates, the belief's mean and spread per property (in the
        perceiver's units), its most likely haptic categories, and the expected reward of
        every allowed action.
        """
        space = self.space
        units = [f" {u}" if u else "" for u in space.units]
        lines = [f"subgoal {self.subgoal!r}, {len(self.actions)} of {self.max_steps} steps "
                 f"taken"]
        for i, (action, obs) in enumerate(self.history, 1):
            est = ", ".join(f"{n} {v:.3g}{u}" for n, v, u in
                            zip(space.names, obs.mean, units, strict=True))
            lines.append(f"  probe {i}: {action} -> {est}")
            if is_out_of_distribution(obs):
                what = ("not folded into the belief" if i - 1 in self.skipped
                        else "folded in all the same (out_of_distribution='use')")
                lines.append(f"    far outside the training data (feature distance "
                             f"{obs.meta['feature_distance']:.3g} > "
                             f"{obs.meta['feature_distance_limit']:.3g}): {what}")
        mean, std = self.belief.mean(), np.sqrt(np.diag(self.belief.cov()))
        lines.append("belief: " + ", ".join(
            f"{n} {m:.3g} ± {s:.2g}{u}" for n, m, s, u in
            zip(space.names, mean, std, units, strict=True)))
        top = np.argsort(-self.belief.weights, kind="stable")[:3]
        names, dists = nearest_categories(self.table, self.belief.means[top])
        lines.append("  categories (discovered; the table's nearest prototype and its "
                     "normalized distance): " + ", ".join(
                         f"#{int(k)} ~{c} {d:.2f} weight {self.belief.weights[k]:.2f}"
                         for k, c, d in zip(top, names, dists, strict=True)))
        lines.append("expected rewards: " + ", ".join(
            f"{a} {v:+.2f}" for a, v in self.expected_rewards().items()))
        if self.decision is not None:
            lines.append(f"decision: {self.decision}")
        elif self._pending is not None:
            lines.append(f"next: probe with {self._pending}")
        elif self._stopped:
            lines.append("stopped: no task action is expected to beat not acting")
        elif self.done:
            lines.append(f"undecided after {self.max_steps} steps")
        return "\n".join(lines)


def nearest_categories(table, points) -> tuple[list[str], np.ndarray]:
    """The table's category nearest each point, and how near.

    Parameters
    ----------
    table : RewardTable
    points : array_like, shape (n, d)
        In the table's property space (e.g. a belief's component means).

    Returns
    -------
    names : list of str, length n
        The category of the nearest prototype.
    distances : numpy.ndarray, shape (n,)
        Euclidean distances in normalized coordinates (each property scaled to [0, 1] by
        its bounds, as the table interpolates), so 0.1 is a tenth of a property's range.
    """
    space = table.properties
    y = space.normalize(np.asarray(points, dtype=float).reshape(-1, space.dim))
    d = np.linalg.norm(y[:, None, :] - space.normalize(table.prototypes)[None], axis=2)
    k = np.argmin(d, axis=1)
    return [table.categories[i] for i in k], d[np.arange(len(k)), k]


def _unpack(models):
    """``(perceiver, categories)`` from what :class:`Agent` takes as ``models``."""
    from beliefplan.belief import HapticCategories

    if isinstance(models, Mapping):
        missing = [k for k in ("perceiver", "categories") if k not in models]
        if missing:
            raise InvalidInputError(f"models lacks {missing[0]!r}; give FittedModels, a "
                                    "mapping with 'perceiver' and 'categories', or a pair")
        perceiver, categories = models["perceiver"], models["categories"]
    elif isinstance(models, tuple) and len(models) == 2:
        perceiver, categories = models
    elif hasattr(models, "perceiver") and hasattr(models, "categories"):
        perceiver, categories = models.perceiver, models.categories
    else:
        raise InvalidInputError(f"models must be FittedModels, a mapping with 'perceiver' and "
                                f"'categories', or a (perceiver, categories) pair; got "
                                f"{type(models).__name__}")
    if not hasattr(perceiver, "observe") or not hasattr(perceiver, "actions_"):
        raise InvalidInputError(f"models' perceiver must be a fitted Perceiver; got "
                                f"{type(perceiver).__name__}")
    if not isinstance(categories, HapticCategories):
        raise InvalidInputError(f"models' categories must be HapticCategories; got "
                                f"{type(categories).__name__}")
    return perceiver, categories
