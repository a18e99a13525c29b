"""Reward tables and beliefs over their prototypes, shared by the planner tests."""

import numpy as np
import pytest

from beliefplan.belief import HapticCategories, MixtureBelief
from beliefplan.rewards import RewardTable


@pytest.fixture(scope="module")
def expert():
    return RewardTable.load("expert")


@pytest.fixture(scope="module")
def cost_only(expert):
    """The expert table whose probes only cost (-0.05 everywhere)."""
    table = expert
    for a in expert.info_actions:
        table = table.with_rewards(a, np.full(len(expert.categories), -0.05))
    return table


def _belief(table, weights, var):
    k = len(table.categories)
    cats = HapticCategories(means=table.prototypes, covs=np.tile(np.eye(6) * var, (k, 1, 1)),
                            counts=np.ones(k, dtype=int), actions=np.array(["pierce"] * k))
    return MixtureBelief.from_categories(cats, weights=np.asarray(weights, dtype=float))


@pytest.fixture(scope="session")
def belief_over():
    """``belief_over(table, weights, var)``: a mixture over the table's prototypes."""
    return _belief
