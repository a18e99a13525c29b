"""Property labels from several experts' orderings, by a quadratic program (cvxpy).

Each expert orders the categories per property (ties allowed); projected linearly onto
[0, 1] an ordering gives that expert's labels. The consensus labels, per property, are the
values ``x`` in [0, 1] closest to every expert's labels in the least-squares sense, subject
to the order all experts agree on: wherever every expert ranks ``a`` strictly below ``b``,
``x_a + margin <= x_b``. Pairs the experts disagree on, or tie, are left free (so the
result may tie them). The catalog keeps the single ordering of ``expert_a`` as its labels
(the data set, the reward table and the tests rest on them); this module reports how far
the consensus lies from them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources

import numpy as np

from beliefplan.errors import InvalidInputError
from beliefplan.properties import PROPERTIES
from beliefplan.sim.food.catalog import _labels, category_names, label_matrix
from beliefplan.validation import check_scalar

__all__ = ["ConsensusLabels", "consensus_labels", "expert_orderings"]


def expert_orderings() -> dict:
    """The shipped experts' orderings: expert -> property -> groups, lowest first."""
    text = resources.files("beliefplan.sim.food").joinpath("experts.json").read_text()
    return json.loads(text)["experts"]


@dataclass(frozen=True)
class ConsensusLabels:
    """Consensus labels and how they relate to the experts.

    Attributes
    ----------
    names : tuple of str
    labels : numpy.ndarray, shape (C, 6)
    expert_labels : dict of str to numpy.ndarray, shape (C, 6)
    constraints : dict of str to int
        Number of consensus order constraints per property.
    """

    names: tuple
    labels: np.ndarray
    expert_labels: dict
    constraints: dict

    def distance(self, other: np.ndarray) -> np.ndarray:
        """Root-mean-square difference per property to labels (C, 6) in ``names`` order."""
        return np.sqrt(np.mean((self.labels - np.asarray(other)) ** 2, axis=0))

    def max_difference(self, other: np.ndarray) -> float:
        """Largest absolute difference to labels (C, 6)."""
        return float(np.max(np.abs(self.labels - np.asarray(other))))


def _ranks(groups: list) -> dict:
    return {c: r for r, g in enumerate(groups) for c in g}


def consensus_labels(orderings: dict | None = None, margin: float = 0.02) -> ConsensusLabels:
    """Solve the consensus quadratic program, one property at a time.

    Parameters
    ----------
    orderings : dict, optional
        expert -> property -> groups; default :func:`expert_orderings`.
    margin : float
        Least gap between categories all experts order strictly (>= 0).

    Returns
    -------
    ConsensusLabels

    Raises
    ------
    InvalidInputError
        For malformed orderings, or a margin the consensus order cannot keep within
        [0, 1] (names the property and the chain length).
    """
    import cvxpy as cp

    margin = check_scalar(margin, "margin", "real", low=0.0, high=1.0,
                          context="consensus_labels")
    orderings = expert_orderings() if orderings is None else orderings
    if not isinstance(orderings, dict) or not orderings:
        raise InvalidInputError("orderings must map expert names to their orderings")
    names = list(category_names())
    experts = {}
    for e, o in orderings.items():
        missing = [p for p in PROPERTIES if p not in o]
        if missing:
            raise InvalidInputError(f"expert {e!r} gives no ordering of {missing[0]!r}")
        lab = _labels(o, names)
        experts[e] = np.array([lab[n] for n in names])
    out = np.zeros((len(names), len(PROPERTIES)))
    counts = {}
    for j, prop in enumerate(PROPERTIES):
        ranks = [_ranks(o[prop]) for o in orderings.values()]
        pairs = [(a, b) for a in range(len(names)) for b in range(len(names))
                 if all(r[names[a]] < r[names[b]] for r in ranks)]
        counts[prop] = len(pairs)
        x = cp.Variable(len(names))
        targets = np.stack([lab[:, j] for lab in experts.values()])
        cons = [x >= 0, x <= 1]
        if pairs:
            lo = np.array([a for a, _ in pairs])
            hi = np.array([b for _, b in pairs])
            cons.append(x[lo] + margin <= x[hi])
        prob = cp.Problem(cp.Minimize(cp.sum_squares(targets - x[None, :])), cons)
        prob.solve()
        if prob.status in ("infeasible", "infeasible_inaccurate") or x.value is None:
            depth = max(max(r.values()) for r in ranks)
            raise InvalidInputError(
                f"consensus labels of {prop!r} are infeasible: the experts' common order "
                f"needs gaps of {margin} along a chain of up to {depth + 1} categories "
                f"within [0, 1]; lower the margin")
        out[:, j] = np.clip(x.value, 0.0, 1.0)
    return ConsensusLabels(tuple(names), out, experts, counts)


def report(margin: float = 0.02) -> str:
    """How far the consensus lies from the catalog's single-ordering labels."""
    res = consensus_labels(margin=margin)
    single = label_matrix(res.names)
    lines = [f"consensus labels from {len(res.expert_labels)} experts (margin {margin}):",
             "property            RMS to catalog  max |diff|  constraints"]
    rms = res.distance(single)
    for j, prop in enumerate(PROPERTIES):
        worst = np.abs(res.labels[:, j] - single[:, j]).max()
        lines.append(f"{prop:18s}  {rms[j]:14.3f}  {worst:10.3f}  {res.constraints[prop]:11d}")
    lines.append(f"overall RMS {np.sqrt(np.mean((res.labels - single) ** 2)):.3f}, "
                 f"max {res.max_difference(single):.3f}")
    return "\n".join(lines)
