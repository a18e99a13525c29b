"""What every decision loop is built from: the planners' table, their settings and the prior.

The runner's trials (:mod:`beliefplan.experiment.runner`), :class:`beliefplan.Agent` and the
Gymnasium environment (:mod:`beliefplan.envs.food_probe`) build their
:class:`~beliefplan.planning.loop.DecisionLoop` from a :class:`DecisionSetup`, so that the
table a planner reads (only the info actions the perceiver observes, no column of a category
the perceiver never learned), the planners' default settings and the prior are made in one
place.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from beliefplan.errors import InvalidInputError

__all__ = ["DAMAGE_AWARE", "DEFAULT_PLANNER_OPTIONS", "SIMULATING", "DecisionSetup",
           "hidden_categories", "observable_table", "planner_kwargs", "planner_options"]

#: Planner settings the runner uses unless ``planner_options`` says otherwise. Greedy performs
#: each info action at most once per object (then only task actions remain), as the paper's
#: robot gathers information with different actions and SVR-NN draws a new one: a repeated
#: probe of the same kind mostly repeats its regressor's bias for that food (the errors are
#: far from independent), so it adds little. Without the limit greedy keeps probing wherever
#: the perceived properties fall between prototypes whose best task actions differ (the
#: expected reward of acting stays below the info actions' reward): on the default salad
#: run (seed 0) 51/60 successes, 9 of them trials that never act in 6 steps, against 56/60
#: with it. ``planner_options={"greedy": {"max_info_uses": None}}`` lifts the limit. The
#: planners' own defaults are these (``make("greedy", table)`` behaves as the runner's);
#: they stay spelled out here so that a run directory's configuration names them.
DEFAULT_PLANNER_OPTIONS = {"greedy": {"max_info_uses": 1}}

#: The planners that simulate probes: they get the perceiver's errors and the horizon.
SIMULATING = ("mc", "pouct", "mc-safe", "pouct-safe")
#: The damage-aware planners: under the task rule ``probe_damage="spoils"`` they get the
#: kitchen's measured probe damage (:func:`~beliefplan.experiment.outcomes.collect_probe_damage`).
DAMAGE_AWARE = ("greedy-safe", "greedy-safe-1probe", "mc-safe", "pouct-safe")


def hidden_categories(catalog, unseen: Sequence[str] = ()) -> tuple[str, ...]:
    """The categories no planner may see a column of: those held out of training
    (``unseen``) and those the catalog marks unseen (tofu), in catalog order."""
    trained = set(catalog.names(include_unseen=False))
    return tuple(c for c in catalog.names() if c in unseen or c not in trained)


def planner_options(strategy: str, given: Mapping | None = None) -> dict:
    """A planner's settings: ``given`` over :data:`DEFAULT_PLANNER_OPTIONS`."""
    return {**DEFAULT_PLANNER_OPTIONS.get(strategy, {}), **(given or {})}


def planner_kwargs(strategy: str, options: Mapping, perceiver, table, max_steps: int,
                   no_task_action: str = "undecided", probe_damage=None) -> dict:
    """The keyword arguments a run builds a planner with (``make(strategy, table, **kw)``).

    Parameters
    ----------
    strategy : str
        The registry id.
    options : mapping
        The user's options for it (over :data:`DEFAULT_PLANNER_OPTIONS`, already merged).
    perceiver : Perceiver
        Fitted; ``cov_`` gives the planners that simulate probes their observation errors.
    table : RewardTable
        The table the planner reads.
    max_steps : int
        The task's horizon.
    no_task_action : {"undecided", "failure"}
        What a trial that never acts counts as.
    probe_damage : mapping, optional
        The probability that each probe spoils each subgoal at the table's columns
        (:meth:`~beliefplan.experiment.outcomes.ProbeDamage.probabilities`), for the
        damage-aware planners (``greedy-safe``, ``mc-safe``); None: they plan as their
        blind counterparts.

    Returns
    -------
    dict
    """
    kw = dict(options)
    if strategy in SIMULATING:
        # they simulate the perceiver's own out-of-fold errors (derived from the models,
        # so the run directory's options need not hold them)
        kw.setdefault("obs_covs", {a: perceiver.cov_[a] for a in table.info_actions})
        # they plan to the task's own horizon and know what not acting is worth there
        # (undecided: nothing gained or lost; failure: the robot must act)
        kw.setdefault("max_steps", max_steps)
        kw.setdefault("no_act_value", 0.0 if no_task_action == "undecided" else None)
    if strategy in DAMAGE_AWARE and probe_damage is not None:
        kw.setdefault("probe_damage", probe_damage)
    return kw


def observable_table(table, observable: Sequence[str]):
    """The table without the info actions the perceiver cannot observe (not fitted).

    Parameters
    ----------
    table : RewardTable
    observable : sequence of str
        The info actions the perceiver was fitted on.

    Returns
    -------
    RewardTable
        ``table`` itself when the perceiver observes all its info actions.

    Warns
    -----
    UserWarning
        Naming the table and the info actions dropped, when some are.

    Raises
    ------
    InvalidInputError
        When the perceiver observes none of the table's info actions.
    """
    from beliefplan.rewards import RewardTable

    missing = [a for a in table.info_actions if a not in observable]
    if not missing:
        return table
    if len(missing) == len(table.info_actions):
        raise InvalidInputError(
            f"the perceiver observes none of the table's info actions "
            f"({', '.join(table.info_actions)}); it was fitted on {', '.join(observable)}")
    # a planner that never probes with them is a different experiment: say so
    warnings.warn(f"reward table {table.label}: dropping the info action(s) "
                  f"{', '.join(missing)}, which the perceiver cannot observe (it was fitted "
                  f"on {', '.join(observable)})", UserWarning, stacklevel=2)
    data = table.to_dict()
    for a in missing:
        del data["actions"][a]
    # keep the source, so that later errors still point at the file the user can edit
    return RewardTable.from_dict(data, source=table.source or "<dict>")


@dataclass(frozen=True)
class DecisionSetup:
    """The parts every object's decision loop shares: the planners' table, the perceiver
    and the prior.

    Build it with :meth:`build`; :meth:`planner` and :meth:`loop` make the rest.

    Attributes
    ----------
    table : RewardTable
        The planners' table: the given one without the columns of ``hidden`` and without
        the info actions the perceiver cannot observe.
    perceiver : Perceiver
        Fitted.
    prior : MixtureBelief
        The belief over the haptic categories before any probe.
    hidden : tuple of str
        The categories whose columns left the table (held out, or never seen in training).
    """

    table: object
    perceiver: object
    prior: object
    hidden: tuple = ()

    @classmethod
    def build(cls, table, perceiver, categories, *, hidden: Sequence[str] = (),
              prior: str = "uniform", rule: str = "bayes") -> DecisionSetup:
        """The setup of a fitted perceiver and its categories under a reward table.

        Parameters
        ----------
        table : RewardTable
            The given table.
        perceiver : Perceiver
            Fitted (``actions_`` names the info actions it observes).
        categories : HapticCategories
            The prior's components.
        hidden : sequence of str
            Categories the planners must not see a column of.
        prior : {"uniform", "counts"}
            The prior weights.
        rule : {"bayes", "paper"}
            The belief update rule.

        Returns
        -------
        DecisionSetup

        Warns
        -----
        UserWarning
            When info actions the perceiver cannot observe leave the table.
        """
        from beliefplan.belief import MixtureBelief

        hidden = tuple(dict.fromkeys(hidden))
        return cls(observable_table(table.without_categories(hidden), perceiver.actions_),
                   perceiver,
                   MixtureBelief.from_categories(categories, weights=prior, rule=rule), hidden)

    def planner_kwargs(self, strategy: str, options: Mapping, max_steps: int,
                       no_task_action: str = "undecided", probe_damage=None) -> dict:
        """:func:`planner_kwargs` on this setup's perceiver and table."""
        return planner_kwargs(strategy, options, self.perceiver, self.table, max_steps,
                              no_task_action, probe_damage)

    def planner(self, strategy: str, options: Mapping | None = None, *, max_steps: int,
                no_task_action: str = "undecided", probe_damage=None):
        """A registered planner on the table, with its defaults and the run's horizon.

        Returns
        -------
        Planner
        """
        from beliefplan.planning.registry import make

        return make(strategy, self.table, **self.planner_kwargs(
            strategy, planner_options(strategy, options), max_steps, no_task_action,
            probe_damage))

    def loop(self, planner, subgoal: str, max_steps: int, rng,
             out_of_distribution: str = "skip"):
        """One object's :class:`~beliefplan.planning.loop.DecisionLoop`, from the prior."""
        from beliefplan.planning.loop import DecisionLoop

        return DecisionLoop(self.perceiver, self.table, planner, self.prior, subgoal,
                            max_steps, rng, out_of_distribution=out_of_distribution)
