"""The tree search (POUCT) as a planner of the food and salad tasks (registry id ``"pouct"``).

:class:`TreePlanner` runs :class:`~beliefplan.planning.pomcp.POUCT` over the same belief
particles and observation model as :class:`~beliefplan.planning.mc.MCPlanner`: particles
drawn from the belief are the states (an object's properties do not change while it is
probed), a task action ends the episode with the table's reward at the particle, and a probe
costs what it costs ``mc`` (``info_rewards="cost"``: the negative part of its table reward
minus ``info_cost``) and returns an observation.

POUCT's tree branches on observations, so they must be discrete: a simulated estimate (the
particle plus the perceiver's error, drawn from ``obs_covs``) is read as the table prototype
nearest to it in that error's Mahalanobis distance, i.e. "which known category the probe
looked like". ``n_obs`` estimates per particle and probe are drawn once per decision, so a
simulation's step is a table lookup. The rollout below the tree acts at once with the task
action (or stop) best in expectation under the root belief: what acting without the
probes above would give, so a probe's value is what it changes. The choice rests on
backed-up maxima (:meth:`~beliefplan.planning.pomcp.POUCT.backed_up_q`). Repeated probes of
one kind are offered at the root only while ``max_info_uses`` allows; deeper in the tree
they draw fresh, independent errors (a simplification the lookahead of ``mc`` makes too
when its limit is lifted).
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Mapping, Sequence

import numpy as np

from beliefplan.errors import InvalidInputError
from beliefplan.planning.base import (
    Planner,
    _draw,
    check_generator,
    check_probe_damage,
    check_spoil_value,
    normalize_history,
    spoil_probabilities,
)
from beliefplan.planning.mc import (
    FoodProblem,
    _check_covs,
    check_horizon,
)
from beliefplan.planning.pomcp import POUCT, GenerativeModel, ParticleBelief, SearchResult
from beliefplan.validation import check_scalar

__all__ = ["DEFAULT_HORIZON", "FoodModel", "TreePlanner"]

#: Steps the search looks ahead when the planner has no step limit (``max_steps=None``).
DEFAULT_HORIZON = 6


class FoodModel(GenerativeModel):
    """One object's decision as a generative model over particle indices and steps.

    A state is ``particle * horizon + steps taken``. A probe that leaves no step to act
    ends the episode with ``out_of_steps`` on top of its cost (what a trial without a task
    action is worth), so the search cannot dodge a bad task action by probing to its
    depth limit.

    Parameters
    ----------
    rewards : numpy.ndarray, shape (M, A)
        Immediate reward of each action at each particle (probes: their cost).
    terminal : numpy.ndarray of bool, shape (A,)
        Which actions end the episode (the task actions, and the stop action if any).
    observations : dict of int to numpy.ndarray of int, shape (M, n_obs)
        Per info action: pre-drawn discrete observations at each particle.
    horizon : int
        Steps left on the object (>= 1).
    out_of_steps : float
        Value of running out of steps without a task action.
    discount : float
    spoil : numpy.ndarray, shape (M, A), optional
        The chance that each action spoils the subgoal at each particle (probes only): such
        a step ends the episode with ``spoil_value`` on top of its cost. None: no probe
        spoils anything. Where a chance is 0 no random number is drawn, so a damage of zero
        searches exactly as the blind model does.
    spoil_value : float
    """

    def __init__(self, rewards: np.ndarray, terminal: np.ndarray, observations: Mapping,
                 horizon: int, out_of_steps: float, discount: float = 1.0, spoil=None,
                 spoil_value: float = -1.0):
        self.n_actions = int(rewards.shape[1])
        self.discount = float(discount)
        self.horizon = int(horizon)
        # plain lists: the search's hot loop indexes them one at a time
        self._r = rewards.tolist()
        self._terminal = [bool(t) for t in terminal]
        self._obs = {a: o.tolist() for a, o in observations.items()}
        self._n_obs = next((o.shape[1] for o in observations.values()), 1)
        self._out = float(out_of_steps)
        self._spoil = None if spoil is None else np.asarray(spoil, dtype=float).tolist()
        self._spoil_value = float(spoil_value)

    def roots(self, n_particles: int) -> np.ndarray:
        """The states before any step, one per particle."""
        return np.arange(n_particles) * self.horizon

    def step(self, state, action: int, rng):
        m, t = divmod(state, self.horizon)
        reward = self._r[m][action]
        if self._terminal[action]:
            return state, 0, reward, True
        # no draw where nothing can spoil: a damage of zero searches as the blind one does
        p = 0.0 if self._spoil is None else self._spoil[m][action]
        if p > 0.0 and rng.random() < p:
            return state, 0, reward + self._spoil_value, True  # the probe spoiled it
        if t + 2 > self.horizon:  # this probe takes the last step: no task action follows
            return state, 0, reward + self._out, True
        return state + 1, self._obs[action][m][rng.integers(self._n_obs)], reward, False


class TreePlanner(Planner):
    """POUCT tree search over the belief's particles (registry id ``"pouct"``).

    Parameters
    ----------
    table : RewardTable
    simulations : int
        Simulations per decision.
    n_samples : int
        Particles M drawn from the belief per decision (the search's states).
    n_obs : int
        Simulated estimates per particle and probe (drawn once per decision).
    exploration : float
        UCB1 constant (of the order of the spread of the table's rewards).
    obs_covs : mapping of str to array_like, shape (d, d), optional
        The perceiver's error covariance per information action (as for ``mc``; the
        runner passes the perceiver's ``cov_``); default isotropic, standard deviation
        :data:`~beliefplan.planning.mc.DEFAULT_OBS_STD`.
    info_cost : float
        Cost of one probe (>= 0).
    discount : float
        In (0, 1].
    max_info_uses : int or None
        Uses of one information action per object at the root (see the module notes).
    max_steps : int or None
        Actions a trial allows on one object: the horizon of the search is the steps left.
    no_act_value : float or None
        Value of ending the trial with no task action: offered as a stop action when set
        (``choose`` then returns None for it), as for ``mc``.
    probe_damage : mapping, optional
        ``{subgoal: {info action: {category: p}}}``, the chance that a probe spoils the
        subgoal (:func:`~beliefplan.planning.base.check_probe_damage`), interpolated at each
        particle as the rewards are. A simulated probe then spoils the object with that
        chance, ending the episode at ``spoil_value``, so only the branches where it stays
        whole go on. The registry id ``"pouct-safe"``, to which ``run_task`` gives the
        kitchen's measured damage under ``probe_damage="spoils"``. None (default): blind.
    spoil_value : float
        The value of an object a probe spoiled (default -1: a sure failure).

    Raises
    ------
    InvalidInputError, ParameterRangeError
        For parameters out of range.
    """

    def __init__(self, table, simulations: int = 4000, n_samples: int = 400, n_obs: int = 8,
                 exploration: float = 2.0, obs_covs: Mapping | None = None,
                 info_cost: float = 0.02, discount: float = 1.0,
                 max_info_uses: int | None = 1, max_steps: int | None = None,
                 no_act_value: float | None = None, probe_damage=None,
                 spoil_value: float = -1.0):
        super().__init__(table)
        self.simulations = check_scalar(simulations, "simulations", low=1)
        self.n_samples = check_scalar(n_samples, "n_samples", low=1)
        self.n_obs = check_scalar(n_obs, "n_obs", low=1)
        self.exploration = check_scalar(exploration, "exploration", "real", low=0.0,
                                        context="TreePlanner")
        self.info_cost = check_scalar(info_cost, "info_cost", "real", low=0.0,
                                      context="TreePlanner")
        self.discount = check_scalar(discount, "discount", "real", low=0.0, high=1.0,
                                     low_open=True, context="TreePlanner")
        self.max_info_uses = check_scalar(max_info_uses, "max_info_uses", low=0, optional=True)
        self.max_steps, self.no_act_value = check_horizon(max_steps, no_act_value)
        info = [table.actions[j] for j in self.info_indices()]
        self.obs_covs = _check_covs(obs_covs, info, table)
        self._protos = np.asarray(table.prototypes, dtype=float)
        self._damage = check_probe_damage(table, probe_damage)
        self.probe_damage = probe_damage
        self.spoil_value = check_spoil_value(spoil_value)

    def _observe(self, problem: FoodProblem, a: int, rng) -> np.ndarray:
        """Discrete observations (M, n_obs) of probe ``a`` of ``problem``: the prototype
        nearest to each estimate simulated with the lookahead's own error model."""
        particles = problem.particles
        z = rng.standard_normal((len(particles), self.n_obs, particles.shape[1]))
        est = particles[:, None, :] + z @ problem._chol[a].T  # (M, n_obs, d)
        d = est[:, :, None, :] - self._protos[None, None, :, :]  # (M, n_obs, K, d)
        maha = np.einsum("mokd,de,moke->mok", d, problem._prec[a], d)
        return np.argmin(maha, axis=2)

    def search(self, belief, subgoal: str, rng: np.random.Generator,
               history: Sequence = ()) -> tuple[SearchResult, tuple]:
        """One decision's tree search.

        Returns
        -------
        result : SearchResult
            The root's statistics over the searched actions; ``q`` holds the backed-up
            values (:meth:`~beliefplan.planning.pomcp.POUCT.backed_up_q`) the choice
            rests on.
        names : tuple of str or None
            The action of each of the result's indices (None: stop).
        """
        check_generator(rng)
        hist = normalize_history(history)
        used = Counter(a for a, _ in hist)
        rows = [j for j in self.allowed_indices(subgoal)
                if self.table.kinds[j] == "task" or self.max_info_uses is None
                or used[self.table.actions[j]] < self.max_info_uses]
        left = None if self.max_steps is None else self.max_steps - len(hist)
        if left is not None and left <= 1:  # no step left to act after a probe
            rows = [j for j in rows if self.table.kinds[j] == "task"]
        particles = _draw(belief, self.n_samples, rng, table=self.table)
        # the lookahead's problem holds the rewards (probes: their cost) and error model
        problem = FoodProblem(self.table, rows, particles, self.obs_covs, "cost",
                              self.info_cost)
        obs = {i: self._observe(problem, i, rng) for i in np.flatnonzero(~problem.terminal)}
        r, terminal, names = problem.r, problem.terminal, list(problem.actions)
        if self.no_act_value is not None:
            r = np.column_stack([r, np.full(len(particles), self.no_act_value)])
            terminal = np.append(terminal, True)
            names.append(None)
        horizon = max(1, left) if left is not None else DEFAULT_HORIZON
        # a trial that runs out of steps is undecided (no_act_value) or has failed (the
        # table's worst outcome)
        out = (self.no_act_value if self.no_act_value is not None
               else float(self.table.rewards.min()))
        spoil = None
        if subgoal in self._damage:
            spoil = spoil_probabilities(self.table, self._damage[subgoal],
                                        particles)[:, problem.rows]
            if self.no_act_value is not None:  # stopping spoils nothing
                spoil = np.column_stack([spoil, np.zeros(len(particles))])
        model = FoodModel(r, terminal, obs, horizon, out, self.discount, spoil,
                          self.spoil_value)
        # below the tree: act at once with the action best in expectation under the root
        # belief (the greedy planner's choice, ignoring what the probes above revealed)
        mean = r.mean(axis=0)
        act = int(np.flatnonzero(terminal)[np.argmax(mean[terminal])])

        def act_now(state, stream):
            return act

        tree = POUCT(model, simulations=self.simulations, depth=horizon,
                     exploration=self.exploration, discount=self.discount,
                     rollout_policy=act_now)
        result = tree.search(ParticleBelief(model.roots(len(particles))), rng)
        # decide on backed-up maxima: a probe's mean return also averages the exploratory
        # task actions tried after it, which would undervalue probing
        q = tree.backed_up_q()
        best = int(np.argmax(q))
        result = dataclasses.replace(result, q=q, action=best, value=float(q[best]))
        if not np.isfinite(result.value):
            raise InvalidInputError("tree search values are not finite; the belief or the "
                                    "table is broken")
        return result, tuple(names)

    def choose(self, belief, subgoal: str, rng: np.random.Generator,
               history: Sequence = ()) -> str | None:
        """The root action of highest backed-up value, or None to stop (only with
        ``no_act_value`` set)."""
        result, names = self.search(belief, subgoal, rng, history)
        return names[result.action]


