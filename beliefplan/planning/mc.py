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

from collections import Counter
from collections.abc import Mapping, Sequence
from functools import lru_cache

import numpy as np

from beliefplan.errors import InvalidInputError
from beliefplan.planning.base import (
    Planner,
    _draw,
    _table_dim,
    _table_space,
    check_generator,
    check_probe_damage,
    check_spoil_value,
    normalize_history,
    spoil_probabilities,
)
from beliefplan.planning.lookahead import (
    BeliefProblem,
    Lookahead,
    check_depth,
    decide,
    q_values,
)
from beliefplan.validation import check_scalar

__all__ = ["FoodProblem", "MCPlanner"]

#: Perceiver error assumed when no observation model is given: std 0.1 per property (of its
#: range, for a table with a property space of its own).
DEFAULT_OBS_STD = 0.1

#: Most particle weights :meth:`FoodProblem.root_q` holds at once (8 bytes each); larger
#: trees are evaluated by the recursion, node by node.
BATCH_LIMIT = 20_000_000


class FoodProblem(BeliefProblem):
    """One decision on one object, over weighted particles.

    Beliefs are pairs ``(weights (M,), uses)``: particle weights and how often each
    information action has been used on the path so far.

    Parameters
    ----------
    table : RewardTable
    rows : numpy.ndarray of int, shape (A,)
        Table rows of the allowed actions.
    particles : numpy.ndarray, shape (M, d)
        In the table's property space; d is taken from them.
    obs_covs : dict of str to numpy.ndarray, shape (d, d)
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
    spoil : numpy.ndarray, shape (M, A), optional
        Per particle and action, the probability that the probe spoils the subgoal
        (:func:`~beliefplan.planning.base.spoil_probabilities` at the particles). A probe
        then ends the trial at ``spoil_value`` with that probability: its immediate
        reward carries the expected loss, its branches only the mass that stays whole,
        and their posteriors are conditioned on the object staying whole (a particle that
        would have spoiled it is less likely afterwards). None: no probe spoils.
    spoil_value : float
    """

    def __init__(self, table, rows, particles, obs_covs, info_rewards="cost",
                 info_cost=0.02, discount=1.0, max_info_uses=None, used=None,
                 no_act_value=None, spoil=None, spoil_value=-1.0):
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
        self._keep = self._log_keep = None
        if spoil is not None:
            keep = 1.0 - np.clip(np.asarray(spoil, dtype=float), 0.0, 1.0)
            keep[:, self.terminal] = 1.0
            r[:, info] += (1.0 - keep[:, info]) * float(spoil_value)
            self._keep = keep
            # a probe sure to spoil every particle leaves branches of mass 0: their
            # posteriors stay defined (the observation's alone), not 0 / 0
            self._log_keep = np.log(np.maximum(keep, np.finfo(float).tiny))
        self.r = r
        self.max_info_uses = max_info_uses
        self._chol, self._prec = {}, {}
        self._quad = {}
        for a in np.flatnonzero(info):
            cov = obs_covs[self.actions[a]]
            self._chol[a] = np.linalg.cholesky(cov)
            self._prec[a] = np.linalg.inv(cov)
            pp = particles @ self._prec[a]  # (M, d): P p_m, and p_m' P p_m below
            self._quad[a] = (pp, np.einsum("mi,mi->m", pp, particles))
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
        """The recursion's branches, node by node (:meth:`root_q` simulates the same draws
        for a whole level at once)."""
        w, uses = belief
        idx = rng.choice(len(w), size=n, p=w)
        # d from the particles: the same draws as ever for the default six properties
        z = rng.standard_normal((n, self.particles.shape[1]))
        obs = self.particles[idx] + z @ self._chol[action].T  # (n, d)
        d = obs[:, None, :] - self.particles[None, :, :]  # (n, M, d)
        maha = np.einsum("nmi,ij,nmj->nm", d, self._prec[action], d)
        with np.errstate(divide="ignore"):
            logw = np.log(w)[None, :] - 0.5 * maha
        if self._keep is not None:  # the branch where the object stayed whole
            logw = logw + self._log_keep[None, :, action]
        logw -= logw.max(axis=1, keepdims=True)
        post = np.exp(logw)
        post /= post.sum(axis=1, keepdims=True)
        new_uses = tuple(u + (k == action) for k, u in enumerate(uses))
        probs = (np.full(n, 1.0 / n) if self._keep is None
                 else self._keep[idx, action] / n)
        return probs, [(row, new_uses) for row in post]

    def _posteriors(self, w, action, u, z):
        """Beliefs after ``n`` simulated estimates of one probe from each of ``E`` beliefs.

        Parameters
        ----------
        w : numpy.ndarray, shape (E, M)
            Particle weights of the beliefs the probe starts from.
        action : int
        u : numpy.ndarray, shape (E, n)
            Uniforms that pick the true particle of each estimate (by inverse CDF, as
            ``Generator.choice(M, p=w)`` does with the same draws).
        z : numpy.ndarray, shape (E, n, d)
            Standard normals of the perceiver's error.

        Returns
        -------
        post : numpy.ndarray, shape (E, n, M)
            Normalized posterior weights.
        idx : numpy.ndarray of int, shape (E, n)
            The true particle of each estimate.
        """
        cdf = np.cumsum(w, axis=1)
        cdf /= cdf[:, -1:]
        # searchsorted(cdf, u, side="right") row by row: the number of cdf entries <= u
        idx = (cdf[:, None, :] <= u[:, :, None]).sum(axis=2)
        obs = (self.particles[idx] + z @ self._chol[action].T).reshape(
            -1, self.particles.shape[1])
        # (o - p)' P (o - p) expanded: one (E n, d) x (d, M) product instead of an
        # (E, n, M, d) difference; the same to rounding (terms of at most a few hundred)
        pp, pq = self._quad[action]
        maha = (np.einsum("ki,ki->k", obs @ self._prec[action], obs)[:, None]
                - 2.0 * (obs @ pp.T) + pq[None, :]).reshape(idx.shape + (-1,))
        with np.errstate(divide="ignore"):
            logw = np.log(w)[:, None, :] - 0.5 * maha
        if self._keep is not None:  # the branch where the object stayed whole
            logw = logw + self._log_keep[None, None, :, action]
        logw -= logw.max(axis=2, keepdims=True)
        post = np.exp(logw)
        post /= post.sum(axis=2, keepdims=True)
        return post, idx

    def root_q(self, belief, depth: int, n: int, rng: np.random.Generator) -> np.ndarray:
        """:func:`~beliefplan.planning.lookahead.q_values` at ``belief``, level by level.

        The tree's shape depends only on the uses along each path, so every node's random
        draws are taken first, in the recursion's depth-first order (the same stream),
        and each level's probes are then simulated for all of its beliefs at once. The
        values agree with the recursion to rounding; trees too large to hold at once
        (over :data:`BATCH_LIMIT` particle weights) take the recursion itself.
        """
        with _blas_controller().limit(limits=1, user_api="blas"):
            return self._root_q(belief, depth, n, rng)

    def _root_q(self, belief, depth, n, rng):
        uses0 = belief[1]
        if self._tree_size(uses0, depth, n) * len(self.particles) > BATCH_LIMIT:
            return q_values(self, belief, depth, n, rng)
        # expansions[L]: (parent index at L, action, first child index at L + 1, u, z)
        expansions = [[] for _ in range(depth)]
        counts = [1] + [0] * depth
        dim = self.particles.shape[1]

        def visit(level, node, uses, left):
            if not left:
                return
            for a in self._expandable(uses):
                u = rng.random(n)
                z = rng.standard_normal((n, dim))
                first = counts[level + 1]
                counts[level + 1] += n
                expansions[level].append((node, a, first, u, z))
                if left > 1:
                    child = self._bump(uses, a)
                    for j in range(n):
                        visit(level + 1, first + j, child, left - 1)

        visit(0, 0, uses0, depth)
        weights = [belief[0][None, :]]
        kept = [{} for _ in range(depth)]  # per level and expansion: each branch's whole mass
        for level in range(depth):
            w_next = np.empty((counts[level + 1], len(self.particles)))
            by_action = {}
            for e in expansions[level]:
                by_action.setdefault(e[1], []).append(e)
            for a, group in by_action.items():
                parents = np.array([e[0] for e in group])
                post, idx = self._posteriors(weights[level][parents], a,
                                             np.stack([e[3] for e in group]),
                                             np.stack([e[4] for e in group]))
                for e, rows, i in zip(group, post, idx, strict=True):
                    w_next[e[2]:e[2] + n] = rows
                    if self._keep is not None:
                        kept[level][e[2]] = self._keep[i, a]
            weights.append(w_next)
        term, stop, p = self.terminal, self.no_act_value, 1.0 / n
        value = None
        for level in range(depth, -1, -1):
            r = weights[level] @ self.r  # (K, A)
            q = np.full(r.shape, -np.inf)
            q[:, term] = r[:, term]
            if level < depth and expansions[level]:
                nodes, acts, firsts = (np.array([e[i] for e in expansions[level]])
                                       for i in range(3))
                v = 0
                if self._keep is None:
                    for j in range(n):  # the recursion's sum over the branches, in its order
                        v = v + p * value[firsts + j]
                else:
                    keep = np.stack([kept[level][f] for f in firsts])  # (E, n)
                    for j in range(n):
                        v = v + keep[:, j] * p * value[firsts + j]
                q[nodes, acts] = r[nodes, acts] + self.discount * v
            if level == 0:
                return q[0]
            value = np.maximum(q.max(axis=1), stop)
        raise AssertionError("unreachable")

    def _tree_size(self, uses, left: int, n: int) -> int:
        """Nodes of the lookahead tree below ``uses`` with ``left`` probes to go."""
        if not left:
            return 1
        return 1 + sum(n * self._tree_size(self._bump(uses, a), left - 1, n)
                       for a in self._expandable(uses))

    def _expandable(self, uses) -> list:
        """Information actions allowed after ``uses``, in order."""
        lim = self.max_info_uses
        return [a for a in np.flatnonzero(~self.terminal) if lim is None or uses[a] < lim]

    @staticmethod
    def _bump(uses, a) -> tuple:
        return tuple(u + (k == a) for k, u in enumerate(uses))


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
    obs_covs : mapping of str to array_like, shape (d, d), optional
        The perceiver's error covariance per information action (e.g. an
        :class:`~beliefplan.perception.SVRPerceiver`'s ``cov_``), d the table's dimension;
        default an isotropic standard deviation of :data:`DEFAULT_OBS_STD` (times each
        property's range for a table with a property space of its own).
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
    probe_damage : mapping, optional
        ``{subgoal: {info action: {category: p}}}``, the probability that a probe spoils
        the subgoal (:func:`~beliefplan.planning.base.check_probe_damage`): the lookahead
        weighs each probe's information against the chance that it ends the trial at
        ``spoil_value`` (see :class:`FoodProblem`'s ``spoil``). The registry id
        ``"mc-safe"``, to which ``run_task`` gives the kitchen's measured damage under the
        task rule ``probe_damage="spoils"``. None (default): blind to damage.
    spoil_value : float
        The value of an object a probe spoiled, on the table's scale (default -1: a sure
        failure).

    Raises
    ------
    InvalidInputError, ParameterRangeError
        For parameters out of range (the message names the parameter and its range).
    """

    def __init__(self, table, depth: int = 2, n_samples: int = 400, n_obs: int = 8,
                 obs_covs: Mapping | None = None, info_rewards: str = "cost",
                 info_cost: float = 0.02, discount: float = 1.0,
                 max_info_uses: int | None = 1, max_steps: int | None = None,
                 no_act_value: float | None = None, probe_damage=None,
                 spoil_value: float = -1.0):
        super().__init__(table)
        self.depth = check_depth(depth)
        self.n_samples = check_scalar(n_samples, "n_samples", low=1)
        self.n_obs = check_scalar(n_obs, "n_obs", low=1)
        if info_rewards not in ("cost", "table"):
            raise InvalidInputError(f"info_rewards must be 'cost' or 'table'; got {info_rewards!r}")
        self.info_rewards = info_rewards
        self.info_cost = check_scalar(info_cost, "info_cost", "real", low=0.0, context="MCPlanner")
        self.discount = check_scalar(discount, "discount", "real", low=0.0, high=1.0,
                                     low_open=True, context="MCPlanner")
        self.max_info_uses = check_scalar(max_info_uses, "max_info_uses", low=0, optional=True)
        self.max_steps, self.no_act_value = check_horizon(max_steps, no_act_value)
        self.obs_covs = _check_covs(obs_covs, [table.actions[j] for j in self.info_indices()],
                                    table)
        self._damage = check_probe_damage(table, probe_damage)
        self.probe_damage = probe_damage
        self.spoil_value = check_spoil_value(spoil_value)

    def problem(self, belief, subgoal: str, rng: np.random.Generator,
                history: Sequence = ()) -> FoodProblem:
        """The lookahead problem of one decision (particles drawn with ``rng``)."""
        rows = self.allowed_indices(subgoal)
        used = Counter(action for action, _ in normalize_history(history))
        particles = _draw(belief, self.n_samples, rng, table=self.table)
        damage = self._damage.get(subgoal)
        spoil = (None if damage is None
                 else spoil_probabilities(self.table, damage, particles)[:, rows])
        return FoodProblem(self.table, rows, particles, self.obs_covs, self.info_rewards,
                           self.info_cost, self.discount, self.max_info_uses, used,
                           self.no_act_value, spoil, self.spoil_value)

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


@lru_cache(maxsize=1)
def _blas_controller():
    """The BLAS thread pools of this process (found once). The lookahead's products are
    small: on two busy cores OpenBLAS's threads made one of them 200 times slower than a
    single thread."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def check_horizon(max_steps, no_act_value) -> tuple[int | None, float | None]:
    """A planner's step limit (None or an int >= 1) and value of not acting (None or a
    number), checked; a typed error naming the parameter otherwise."""
    return (check_scalar(max_steps, "max_steps", low=1, optional=True),
            check_scalar(no_act_value, "no_act_value", "real", optional=True))




def _check_covs(obs_covs, info_actions, table) -> dict:
    """Observation covariances (d, d) per info action, d the table's dimension."""
    dim = _table_dim(table)
    if dim is None:
        raise InvalidInputError("table.prototypes must have shape (K, d)")
    if obs_covs is None:
        space = _table_space(table)
        if space is None:
            return {a: np.eye(dim) * DEFAULT_OBS_STD**2 for a in info_actions}
        # the default error is a share of each property's range, whatever its units
        return {a: np.diag((DEFAULT_OBS_STD * space.span) ** 2) for a in info_actions}
    if not isinstance(obs_covs, Mapping):
        raise InvalidInputError(f"obs_covs must map info actions to {dim}x{dim} covariances; "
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
        if c.shape != (dim, dim) or not np.all(np.isfinite(c)):
            raise InvalidInputError(f"obs_covs[{a!r}] must be a finite {dim}x{dim} matrix for "
                                    f"a table over d = {dim} properties; got shape {c.shape}")
        c = 0.5 * (c + c.T)
        try:
            np.linalg.cholesky(c)
        except np.linalg.LinAlgError:
            raise InvalidInputError(f"obs_covs[{a!r}] is not positive definite") from None
        out[a] = c
    return out
