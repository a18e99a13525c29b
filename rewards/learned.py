"""Reward tables learned from task outcomes instead of written by an expert.

Each task action gets an outcome model over property space: scikit-learn's
``GaussianProcessClassifier`` (an RBF kernel with one length scale per property, fitted by
maximum marginal likelihood) on the true properties of the instances it was executed on and
whether it succeeded. A task action's reward on a category is ``2 p - 1`` for its predicted
success probability ``p`` at the category's prototype, so a sure success is worth 1 and a
sure failure -1, as on the expert scale. An action that always (or never) succeeded is a
constant, its Laplace-smoothed rate: a classifier needs both classes.

Info actions have no outcome: their reward on a category is the median, over the subgoals,
of the best task action's reward there, less ``margin``. So a robot sure of the category
acts (the best action beats probing by the margin where the subgoal is as feasible as
usual), and an unsure one probes whenever acting blindly is worth less than what a
decisive probe leads to.
"""

from __future__ import annotations

import numpy as np

from beliefplan.errors import InvalidInputError
from beliefplan.properties import as_space
from beliefplan.rewards.instance import InstanceOutcomes
from beliefplan.rewards.table import RewardTable

__all__ = ["learn_table", "outcome_probabilities"]


def outcome_probabilities(X, success, at, *, random_state: int = 0) -> np.ndarray:
    """Success probability of one action at some points of property space.

    Parameters
    ----------
    X : array_like, shape (n, d)
        Properties of the objects the action was executed on.
    success : array_like of bool, shape (n,)
    at : array_like, shape (m, d)
        Where to predict.
    random_state : int
        The optimizer restarts' seed.

    Returns
    -------
    numpy.ndarray, shape (m,)
    """
    X = np.asarray(X, dtype=float)
    y = np.asarray(success, dtype=bool)
    at = np.asarray(at, dtype=float)
    if X.ndim != 2 or y.shape != (X.shape[0],) or at.ndim != 2 or at.shape[1] != X.shape[1]:
        raise InvalidInputError(f"need X (n, d), success (n,), at (m, d); got {X.shape}, "
                                f"{y.shape}, {at.shape}")
    # the same model the instance tables keep (one class: Laplace's rule of succession)
    return InstanceOutcomes(X, {"action": y}, random_state=random_state).probabilities(at)[:, 0]


def learn_table(X, success, actions, subgoals, info_actions, prototypes, categories, *,
                name: str = "learned", margin: float = 0.05, notes: str | None = None,
                learned_from=None, random_state: int = 0, properties=None,
                instance: bool = False, extent=None) -> RewardTable:
    """A reward table from task outcomes.

    Parameters
    ----------
    X : array_like, shape (n, d)
        True properties of the instances (in the units of ``properties``).
    success : array_like of bool, shape (n, A)
        Whether each task action succeeded on each instance.
    actions, subgoals : sequence of str, length A
        The task actions and the subgoal each serves.
    info_actions : sequence of str
    prototypes : array_like, shape (K, d)
        Where the table's columns sit (the training categories' labels).
    categories : sequence of str, length K
    name : str
    margin : float
        How much the best task action on a category beats probing it (>= 0).
    notes : str, optional
        The table's notes.
    learned_from : sequence of str, optional
        The categories of the instances behind ``X`` (default: ``categories``); recorded in
        the table, so that a run holding one of them out can refuse it.
    random_state : int
    properties : PropertySpace, optional
        The property space of ``X`` and ``prototypes`` (default: the six properties on
        [0, 1]). The outcome models are fitted in its normalized coordinates, where the
        kernel's length scales are meant, and the table records it.
    instance : bool
        Also keep the outcome models in the table (:mod:`beliefplan.rewards.instance`), so
        that task rewards are read at each belief sample, not interpolated from the
        prototypes (default False: the table of prototype rewards only).
    extent : array_like, shape (n, c), optional
        With ``instance``: what the camera measured of each instance
        (:func:`beliefplan.sim.vision.look`); the kept models read it beside the properties
        (the table's :meth:`~beliefplan.rewards.RewardTable.seeing`). The prototypes'
        rewards come from models over the properties alone either way, so the table's
        columns do not depend on it.

    Returns
    -------
    RewardTable
    """
    if extent is not None and not instance:
        raise InvalidInputError("extent is read by the outcome models an instance table "
                                "keeps: pass instance=True with it")
    learned_from = tuple(categories if learned_from is None else learned_from)
    success = np.asarray(success, dtype=bool)
    protos = np.asarray(prototypes, dtype=float)
    actions, subgoals = tuple(actions), tuple(subgoals)
    if success.ndim != 2 or success.shape[1] != len(actions) or len(subgoals) != len(actions):
        raise InvalidInputError(f"success must have shape (n, {len(actions)}) with one "
                                f"subgoal per action; got {success.shape}")
    if not 0.0 <= margin < 1.0:
        raise InvalidInputError(f"margin must lie in [0, 1); got {margin}")
    space = as_space(properties)
    # the kernel's length scales are in units of the span
    fit_x, fit_at = space.normalize(X), space.normalize(protos)
    # one classifier per task action (:mod:`beliefplan.rewards.instance`), read at the
    # prototypes; an instance table keeps them
    models = InstanceOutcomes(fit_x, {a: success[:, j] for j, a in enumerate(actions)},
                              random_state=random_state)
    task = 2.0 * models.probabilities(fit_at).T - 1.0
    best = np.array([task[[j for j, s in enumerate(subgoals) if s == sg]].max(0)
                     for sg in dict.fromkeys(subgoals)])
    info = np.clip(np.median(best, axis=0) - margin, -1.0, 1.0)
    data = {"name": name, "notes": notes or "Learned from task outcomes.",
            "categories": {c: [float(v) for v in p]
                           for c, p in zip(categories, protos, strict=True)},
            "actions": {}, "learned_from": [str(c) for c in learned_from]}
    if not space.is_default:
        data["properties"] = space.to_dict()
    for a in info_actions:
        data["actions"][a] = {"kind": "info", "subgoal": None,
                              "rewards": {c: round(float(r), 4)
                                          for c, r in zip(categories, info, strict=True)}}
    for j, a in enumerate(actions):
        data["actions"][a] = {"kind": "task", "subgoal": subgoals[j],
                              "rewards": {c: round(float(r), 4)
                                          for c, r in zip(categories, task[j], strict=True)}}
    if instance:
        if extent is not None:
            models = InstanceOutcomes(fit_x, {a: success[:, j] for j, a in enumerate(actions)},
                                      random_state=random_state, extent=extent)
        data["instance_outcomes"] = models.to_dict()
    return RewardTable.from_dict(data, source=f"learned table {name!r}")
