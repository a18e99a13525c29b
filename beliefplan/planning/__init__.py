"""Planning layer: decide, for a belief and a subgoal, whether to probe or to act.

Every planner implements :class:`Planner` (``choose(belief, subgoal, rng, history=())``)
over a reward table and is built by name with :func:`make`:

``"greedy"`` (:class:`GreedyPlanner`)
    Gemici & Saxena's planner: the allowed action with the highest Monte-Carlo expected
    immediate reward under the belief.
``"random"`` (:class:`RandomPlanner`)
    Their Random strategy: a uniformly random info action or task action of the subgoal.
``"svr-nn"`` (:class:`SVRNNPlanner`)
    Their SVR-NN baseline: the best task action of the category nearest to the latest
    estimate, or a new random info action when the estimate is far from every category.

``"mc"`` (:class:`MCPlanner`)
    Monte-Carlo lookahead over simulated probes: values probes by what they change in
    the decision (value of information), not by a reward of their own.
``"pouct"`` (:class:`~beliefplan.planning.tree.TreePlanner`)
    POUCT tree search (:mod:`beliefplan.planning.pomcp`) over the same particles and
    observation model as ``"mc"``, for horizons the lookahead cannot reach.

User planners plug in with :func:`register`, or from other packages as entry points of the
group ``"beliefplan.planners"`` (:mod:`beliefplan.planning.registry`);
:mod:`beliefplan.planning.lookahead` plans over any :class:`BeliefProblem` (e.g.
:class:`~beliefplan.planning.tiger.TigerProblem`).
"""

from beliefplan.planning.base import Planner, expected_rewards, normalize_history
from beliefplan.planning.greedy import GreedyPlanner
from beliefplan.planning.lookahead import BeliefProblem, Lookahead
from beliefplan.planning.mc import MCPlanner
from beliefplan.planning.random import RandomPlanner
from beliefplan.planning.registry import make, planner_names, register, unregister
from beliefplan.planning.svrnn import SVRNNPlanner

__all__ = [
    "BeliefProblem",
    "GreedyPlanner",
    "Lookahead",
    "MCPlanner",
    "Planner",
    "RandomPlanner",
    "SVRNNPlanner",
    "expected_rewards",
    "make",
    "normalize_history",
    "planner_names",
    "register",
    "unregister",
]
