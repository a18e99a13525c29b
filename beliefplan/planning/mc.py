"""Monte-Carlo lookahead with value of information (registry id ``"mc"``).

The belief is drawn once per decision as ``M`` particles (property vectors of objects the
robot might face). A probe is simulated by picking a particle, adding the perceiver's
error for that probe (a Gaussian with the action's out-of-fold residual covariance) and
reweighting every particle by the likelihood of that estimate: the updated copy of the
belief. :func:`~beliefplan.planning.lookahead.q_values` recurses over such copies to the
configured depth, with the subgoal's task actions as terminal rewards (the reward table at
the particles) and the probes' costs. The value of a probe is therefore what it is expected
to change in the decision, not a reward the table grants it.
"""

from __future__ import annotations

import numbers
from collections import Counter
from collections.abc import Mapping, Sequence

import numpy as np

from beliefplan.errors import InvalidInputError, ParameterRangeError
from beliefplan.planning.base import (
    Planner,
    _check_samples,
    _draw,
    check_generator,
    normalize_history,
)
from beliefplan.planning.lookahead import BeliefProblem, Lookahead, _check_depth, decide
from beliefplan.properties import N_PROPERTIES

__all__ = ["FoodProblem", "MCPlanner"]

#: Perceiver error assumed when no observation model is given (std 0.1 per property).
DEFAULT_OBS_STD = 0.1


class FoodProblem(BeliefProblem):
    """One decision on one object, over weighted particles.

    Beliefs are pairs ``(weights (M,), uses)``: particle weights and how often each
    information action has been used on the path so far.

    Parameters
    ----------
    table : RewardTable
    rows : numpy.ndarray of int, shape (A,)
        Table rows of the allowed actions.
    particles : numpy.ndarray, shape (M, 6)
    obs_covs : dict of str to numpy.ndarray, shape (6, 6)
        Observation covariance per information action.
    info_rewards : {"cost", "table"}
        ``"cost"``: a probe earns only the negative part of its table reward minus
        ``info_cost``; ``"table"``: its table reward as is (the paper's incentives).
    info_cost : float
    discount : float
    max_info_uses : int or None
        Uses of one information action allowed along a path (counting ``used``).
    used : Counter
        Uses on the object before this decision.
    no_act_value : float or None
        Value of ending the trial with no task action (None: the robot must act).
    """

    def __init__(self, table, rows, particles, obs_covs, info_rewards="cost",
                 info_cost=0.02, discount=1.0, max_info_uses=None, used=None,
                 no_act_value=None):
        self.rows = np.asarray(rows, dtype=np.intp)
        self.actions = tuple(table.actions[j] for j in self.rows)
        kinds = [table.kinds[j] for j in self.rows]
        self.terminal = np.array([k == "task" for k in kinds])
        self.discount = float(discount)
        self.particles = particles
        r = np.asarray(table.rewards_all(particles), dtype=float)[:, self.rows]  # (M, A)
        info = ~self.terminal
        if info_rewards == "cost":
            r[:, info] = np.minimum(r[:, info], 0.0) - info_cost
        else:
            r[:, info] = r[:, info] - info_cost
        self.r = r
        self.max_info_uses = max_info_uses
        self._chol, self._prec = {}, {}
        for a in np.flatnonzero(info):
            cov = obs_covs[self.actions[a]]
            self._chol[a] = np.linalg.cholesky(cov)
            self._prec[a] = np.linalg.inv(cov)
        start = used or Counter()
        self.root_uses = tuple(int(start.get(a, 0)) for a in self.actions)
        self.no_act_value = -np.inf if no_act_value is None else float(no_act_value)

    def root(self) -> tuple:
        m = len(self.particles)
        return np.full(m, 1.0 / m), self.root_uses

    def rewards(self, belief) -> np.ndarray:
        return belief[0] @ self.r

    def stop_value(self, belief) -> float:
        return self.no_act_value

    def allowed(self, belief, depth_used):
        if self.max_info_uses is None:
            return np.ones(len(self.actions), dtype=bool)
        uses = np.asarray(belief[1])
        return self.terminal | (uses < self.max_info_uses)

    def branches(self, belief, action, n, rng):
        w, uses = belief
        idx = rng.choice(len(w), size=n, p=w)
        z = rng.standard_normal((n, N_PROPERTIES))
        obs = self.particles[idx] + z @ self._chol[action].T  # (n, 6)
        d = obs[:, None, :] - self.particles[None, :, :]  # (n, M, 6)
        maha = np.einsum("nmi,ij,nmj->nm", d, self._prec[action], d)
        with np.errstate(divide="ignore"):
            logw = np.log(w)[None, :] - 0.5 * maha
        logw -= logw.max(axis=1, keepdims=True)
        post = np.exp(logw)
        post /= post.sum(axis=1, keepdims=True)
        new_uses = tuple(u + (k == action) for k, u in enumerate(uses))
        return np.full(n, 1.0 / n), [(row, new_uses) for row in post]


class MCPlanner(Planner):
    """Monte-Carlo lookahead planner over the belief (registry id ``"mc"``).

    Parameters
    ----------
    table : RewardTable
    depth : int
        Probes the lookahead may take before it must act (0 acts on the immediate
        expected reward; default 2).
    n_samples : int
        Particles M drawn from the belief per decision.
    n_obs : int
        Simulated observations per probe and lookahead node.
    obs_covs : mapping of str to array_like, shape (6, 6), optional
        The perceiver's error covariance per information action (e.g. an
        :class:`~beliefplan.perception.SVRPerceiver`'s ``cov_``); default an isotropic
        standard deviation of :data:`DEFAULT_OBS_STD`.
    info_rewards : {"cost", "table"}
        How a probe's immediate reward is read from the table (see :class:`FoodProblem`).
    info_cost : float
        Cost of one probe (>= 0), subtracted from its immediate reward.
    discount : float
        In (0, 1].
    max_info_uses : int or None
        Uses of one information action per object (on the object and along lookahead
        paths); ``None``: unlimited.
    max_steps : int or None
        Actions a trial allows on one object (the task's step limit): the lookahead never
        plans a probe for which no step would be left to act (its depth shrinks to the
        steps left minus one; once they are spent, it acts or stops). ``None``: no limit.
    no_act_value : float or None
        Value of a trial that ends with no task action, on the table's reward scale:
        where it beats every task action's expected reward (and probing cannot change
        that), :meth:`choose` returns None, i.e. stop. ``None`` (default): the robot
        must act (as on ``salad``, where a trial without a task action has failed).
        ``0.0`` fits a task that counts such a trial apart as undecided (``food``): a
        task action the table rates below zero is expected to do worse than not acting.

    Raises
    ------
    InvalidInputError, ParameterRangeError
        For parameters out of range (the message names the parameter and its range).
    """

    def __init__(self, table, depth: int = 2, n_samples: int = 400, n_obs: int = 8,
                 obs_covs: Mapping | None = None, info_rewards: str = "cost",
                 info_cost: float = 0.02, discount: float = 1.0,
                 max_info_uses: int | None = 1, max_steps: int | None = None,
                 no_act_value: float | None = None):
        super().__init__(table)
        self.depth = _check_depth(depth)
        self.n_samples = _check_samples("n_samples", n_samples)
        self.n_obs = _check_samples("n_obs", n_obs)
        if info_rewards not in ("cost", "table"):
            raise InvalidInputError(f"info_rewards must be 'cost' or 'table'; got {info_rewards!r}")
        self.info_rewards = info_rewards
        self.info_cost = _check_real("info_cost", info_cost, 0.0, np.inf)
        self.discount = _check_real("discount", discount, 0.0, 1.0, low_open=True)
        self.max_info_uses = _check_optional_int("max_info_uses", max_info_uses, 0)
        self.max_steps = _check_optional_int("max_steps", max_steps, 1)
        self.no_act_value = (None if no_act_value is None else
                             _check_real("no_act_value", no_act_value, -np.inf, np.inf))
        self.obs_covs = _check_covs(obs_covs, [table.actions[j] for j in self.info_indices()])

    def problem(self, belief, subgoal: str, rng: np.random.Generator,
                history: Sequence = ()) -> FoodProblem:
        """The lookahead problem of one decision (particles drawn with ``rng``)."""
        rows = self.allowed_indices(subgoal)
        used = Counter(action for action, _ in normalize_history(history))
        particles = _draw(belief, self.n_samples, rng)
        return FoodProblem(self.table, rows, particles, self.obs_covs, self.info_rewards,
                           self.info_cost, self.discount, self.max_info_uses, used,
                           self.no_act_value)

    def plan_depth(self, history: Sequence = ()) -> int:
        """The lookahead depth of a decision after ``history`` (the step limit's share)."""
        if self.max_steps is None:
            return self.depth
        left = self.max_steps - len(normalize_history(history))
        return max(0, min(self.depth, left - 1))  # its own budget spent: act (or stop) now

    def plan(self, belief, subgoal: str, rng: np.random.Generator,
             history: Sequence = ()) -> Lookahead:
        """The decision with every action's value and each probe's value of information."""
        check_generator(rng)
        depth = self.plan_depth(history)
        prob = self.problem(belief, subgoal, rng, history)
        out = decide(prob, prob.root(), depth, self.n_obs, rng)
        value = out.stop if out.action is None else out.q[out.action]
        if not np.isfinite(value):
            raise InvalidInputError("lookahead values are not finite; the belief or the "
                                    "table is broken")
        return out

    def choose(self, belief, subgoal: str, rng: np.random.Generator,
               history: Sequence = ()) -> str | None:
        """The allowed action of highest lookahead value, or None to stop (see
        :meth:`plan`; only with ``no_act_value`` set)."""
        return self.plan(belief, subgoal, rng, history).action


def _check_optional_int(name: str, value, low: int) -> int | None:
    """None, or ``value`` as an int >= ``low``; a typed error naming ``name`` otherwise."""
    if value is None:
        return None
    if not isinstance(value, numbers.Integral) or isinstance(value, bool) or value < low:
        raise InvalidInputError(f"{name} must be None or an integer >= {low}; got {value!r}")
    return int(value)


def _check_real(name, value, low, high, low_open=False) -> float:
    if isinstance(value, bool | str | bytes):
        raise InvalidInputError(f"{name} must be a number; got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number; got {value!r}") from None
    if not np.isfinite(v) or v > high or v < low or (low_open and v == low):
        raise ParameterRangeError(name, value, low, high, "MCPlanner")
    return v


def _check_covs(obs_covs, info_actions) -> dict:
    if obs_covs is None:
        return {a: np.eye(N_PROPERTIES) * DEFAULT_OBS_STD**2 for a in info_actions}
    if not isinstance(obs_covs, Mapping):
        raise InvalidInputError(f"obs_covs must map info actions to 6x6 covariances; "
                                f"got {type(obs_covs).__name__}")
    out = {}
    for a in info_actions:
        if a not in obs_covs:
            raise InvalidInputError(f"obs_covs lacks the info action {a!r}; "
                                    f"has {sorted(obs_covs)}")
        try:
            c = np.asarray(obs_covs[a], dtype=float)
        except (TypeError, ValueError):
            raise InvalidInputError(f"obs_covs[{a!r}] is not numeric") from None
        if c.shape != (N_PROPERTIES, N_PROPERTIES) or not np.all(np.isfinite(c)):
            raise InvalidInputError(f"obs_covs[{a!r}] must be a finite 6x6 matrix; "
                                    f"got shape {c.shape}")
        c = 0.5 * (c + c.T)
        try:
            np.linalg.cholesky(c)
        except np.linalg.LinAlgError:
            raise InvalidInputError(f"obs_covs[{a!r}] is not positive definite") from None
        out[a] = c
    return out
