"""Information-gathering rewards fitted by a quadratic program instead of by hand.

The greedy planner probes when some information action's expected reward exceeds that of
the best task action. Calibration asks for exactly that behaviour on a set of calibration
beliefs (samples of property vectors, e.g. beliefs of training objects after 0, 1 or 2
probes): where acting now risks failure (the chosen task action's reward is negative on
more than ``threshold`` of the belief's samples), every information action must beat the
best task action by ``margin``; elsewhere every one must fall short of it by ``margin``.

A reward is linear in the table's per-category rewards (inverse-distance interpolation),
so for each information action ``i`` with rewards ``r_i`` (K,) and belief ``n`` with mean
interpolation weights ``a_n`` (K,) the expected reward is ``a_n @ r_i``, and the
conditions are linear constraints. Slacks make the program always solvable; the objective
is the total slack plus ``closeness`` times the squared distance to the starting table's
rewards, so the result stays near what an expert wrote. With ``strict=True`` there are no
slacks, and an infeasible program is reported with the belief and condition that cannot
hold. cvxpy with its default solver (Clarabel) solves it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from beliefplan.errors import InvalidInputError
from beliefplan.validation import check_scalar

__all__ = ["Calibration", "calibrate", "calibration_targets", "check_unit"]


@dataclass(frozen=True)
class Calibration:
    """A calibrated table and how well it meets the conditions.

    Attributes
    ----------
    table : RewardTable
        The starting table with new information-action rewards.
    probe_needed : numpy.ndarray of bool, shape (N, G)
        Per calibration belief and subgoal: acting now risks failure above the threshold.
    agreement : float
        Share of (belief, subgoal) pairs where the calibrated table's greedy choice
        (probe or act) is the one asked for.
    agreement_before : float
        The same for the starting table.
    max_slack : float
        Largest violation of a margin condition (0 when every one holds).
    """

    table: object
    probe_needed: np.ndarray
    agreement: float
    agreement_before: float
    max_slack: float

    def save(self, path: str | os.PathLike):
        """Write the calibrated table (a file ``--rewards`` accepts)."""
        return self.table.save(path)


def check_unit(name: str, value, low: float, high: float) -> float:
    """``value`` as a float in ``[low, high]``; a typed error naming ``name`` otherwise."""
    return check_scalar(value, name, "real", low=low, high=high, context="calibrate")


def calibration_targets(table, samples: Sequence[np.ndarray], threshold: float):
    """Per belief and subgoal: the best task action's expected reward and whether acting
    now risks failure above ``threshold``.

    Returns
    -------
    best : numpy.ndarray, shape (N, G)
    probe : numpy.ndarray of bool, shape (N, G)
    weights : numpy.ndarray, shape (N, K)
        Mean interpolation weights of each belief's samples.
    """
    subgoals = table.subgoals
    best = np.empty((len(samples), len(subgoals)))
    probe = np.zeros_like(best, dtype=bool)
    weights = np.empty((len(samples), len(table.categories)))
    d = np.asarray(table.prototypes).shape[1]  # the table's property space sets d
    for n, y in enumerate(samples):
        y = np.asarray(y, dtype=float)
        if y.ndim != 2 or y.shape[1] != d or len(y) == 0:
            raise InvalidInputError(f"calibration belief {n}: samples must have shape "
                                    f"(S, {d}) for a table over d = {d} properties; "
                                    f"got {y.shape}")
        r = table.rewards_all(y)  # (S, A)
        weights[n] = table.interpolation_weights(y).mean(axis=0)
        for g, sg in enumerate(subgoals):
            rows = [table.action_index(a) for a in table.actions_for(sg)]
            mean = r[:, rows].mean(axis=0)
            j = rows[int(np.argmax(mean))]
            best[n, g] = mean.max()
            probe[n, g] = np.mean(r[:, j] < 0.0) > threshold
    return best, probe, weights


def _agreement(table, best, probe, weights) -> float:
    info = [table.action_index(a) for a in table.info_actions]
    top = (weights @ table.rewards[info].T).max(axis=1)  # (N,)
    return float(np.mean((top[:, None] > best) == probe))


def calibrate(table, samples: Sequence[np.ndarray], *, threshold: float = 0.2,
              margin: float = 0.05, closeness: float = 0.1, bounds=(-1.0, 1.0),
              strict: bool = False) -> Calibration:
    """Fit the information actions' rewards so that greedy probes exactly when it should.

    Parameters
    ----------
    table : RewardTable
        The starting table; its task rewards are kept.
    samples : sequence of numpy.ndarray, each of shape (S, d)
        Samples of each calibration belief, in the table's property space (d its
        dimension).
    threshold : float
        Failure risk in [0, 1) above which the robot must look before it acts.
    margin : float
        Required gap between the information and the task rewards (>= 0).
    closeness : float
        Weight (>= 0) of the squared distance to the starting rewards.
    bounds : (float, float)
        Range of the fitted rewards.
    strict : bool
        No slacks: raise when the conditions cannot all hold.

    Returns
    -------
    Calibration

    Raises
    ------
    ParameterRangeError
        For a parameter out of range.
    InvalidInputError
        For malformed samples, or (``strict``) conditions that cannot all hold: the
        message names the belief, the subgoal and the condition where a single one cannot
        hold, and otherwise says that probe and act cases conflict.
    """
    import cvxpy as cp

    threshold = check_unit("threshold", threshold, 0.0, 1.0 - 1e-9)
    margin = check_unit("margin", margin, 0.0, 2.0)
    closeness = check_unit("closeness", closeness, 0.0, np.inf)
    lo, hi = (float(b) for b in bounds)
    if not lo < hi:
        raise InvalidInputError(f"bounds must be (low, high) with low < high; got {bounds!r}")
    if len(samples) == 0:
        raise InvalidInputError("calibrate needs at least one calibration belief")
    best, probe, weights = calibration_targets(table, samples, threshold)
    before = _agreement(table, best, probe, weights)
    info = [table.action_index(a) for a in table.info_actions]
    r0 = table.rewards[info]  # (I, K)
    r = cp.Variable(r0.shape)
    need_n, need_g = np.nonzero(probe)
    act_n, act_g = np.nonzero(~probe)
    # one matrix product per side: cvxpy builds indexed expressions slowly
    lhs_probe = weights[need_n] @ r.T - best[need_n, need_g][:, None]  # must be >= margin
    lhs_act = best[act_n, act_g][:, None] - weights[act_n] @ r.T  # must be >= margin
    cons = [r >= lo, r <= hi]
    if strict:
        cons += [lhs_probe >= margin] if len(need_n) else []
        cons += [lhs_act >= margin] if len(act_n) else []
        objective = cp.Minimize(cp.sum_squares(r - r0))
    else:
        s_p = cp.Variable((len(need_n), len(info)), nonneg=True)
        s_a = cp.Variable((len(act_n), len(info)), nonneg=True)
        if len(need_n):
            cons.append(lhs_probe + s_p >= margin)
        if len(act_n):
            cons.append(lhs_act + s_a >= margin)
        objective = cp.Minimize(cp.sum(s_p) + cp.sum(s_a) + closeness * cp.sum_squares(r - r0))
    prob = cp.Problem(objective, cons)
    prob.solve(solver=cp.CLARABEL if "CLARABEL" in cp.installed_solvers() else None)
    if prob.status in ("infeasible", "infeasible_inaccurate"):
        raise InvalidInputError(_why_infeasible(table, best, probe, weights, margin, lo, hi))
    if r.value is None:
        raise InvalidInputError(f"the calibration program could not be solved ({prob.status})")
    new = table
    for i, a in enumerate(table.info_actions):
        new = new.with_rewards(a, np.clip(np.round(r.value[i], 4), lo, hi))
    after = _agreement(new, best, probe, weights)
    exp_new = weights @ new.rewards[info].T
    gap = np.concatenate([(exp_new[need_n] - best[need_n, need_g][:, None]).ravel(),
                          (best[act_n, act_g][:, None] - exp_new[act_n]).ravel()])
    slack = float(max(0.0, margin - gap.min())) if gap.size else 0.0
    return Calibration(new, probe, after, before, slack)


def _why_infeasible(table, best, probe, weights, margin, lo, hi) -> str:
    """Name a condition that cannot hold: a belief that must probe although even the
    largest allowed information reward cannot beat its best task action, or the pair of
    beliefs with the most similar weights and contradictory demands."""
    top = hi * np.ones(len(table.categories))
    for n, g in zip(*np.nonzero(probe), strict=True):
        if weights[n] @ top < best[n, g] + margin:
            return (f"infeasible calibration: belief {n} must probe for subgoal "
                    f"{table.subgoals[g]!r}, but no information reward <= {hi} beats its best "
                    f"task action ({best[n, g]:.3f}) by the margin {margin}")
    for n, g in zip(*np.nonzero(~probe), strict=True):
        if weights[n] @ (lo * np.ones(len(top))) > best[n, g] - margin:
            return (f"infeasible calibration: belief {n} must act for subgoal "
                    f"{table.subgoals[g]!r}, but no information reward >= {lo} stays below "
                    f"its best task action ({best[n, g]:.3f}) by the margin {margin}")
    return ("infeasible calibration: beliefs that must probe and beliefs that must act have "
            "interpolation weights too alike for any information rewards to separate them "
            "(even with no margin); change the threshold, or calibrate without strict")
