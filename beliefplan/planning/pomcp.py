"""POMCP / POUCT Monte-Carlo tree search over belief particles, for deep horizons.

The sparse-sampling lookahead of :mod:`beliefplan.planning.lookahead` costs
``(A_info * n) ** d`` and stops at a depth of 8. For deeper horizons this module grows a
search tree of action-observation histories instead (Silver and Veness, 2010): every
simulation draws a state from the root belief's particles, descends the tree choosing
actions by UCB1, adds one new history node where it leaves the tree, and finishes with a
rollout (uniform random or a given policy) to the depth limit. The tree's action values at
the root are the planner's answer.

The problem is a *generative model*: :meth:`GenerativeModel.step` maps an integer state and
action to the next state, an integer observation, a reward and whether the episode ended.
The hot loop is plain Python on lists and ints (numpy scalars are slower to index one at a
time), and random numbers are drawn from the numpy Generator in blocks
(:class:`UniformStream`), so a simulation allocates almost nothing.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from beliefplan.errors import InvalidInputError
from beliefplan.validation import check_scalar

__all__ = ["POUCT", "GenerativeModel", "ParticleBelief", "SearchResult", "UniformStream"]

#: Deepest horizon accepted (a simulation's cost is linear in it).
MAX_DEPTH = 1000
#: Most simulations accepted in one search.
MAX_SIMULATIONS = 100_000_000


class UniformStream:
    """Uniform random numbers on [0, 1) from a numpy Generator, drawn in blocks.

    One ``Generator.random()`` call costs about as much as a whole Tiger step; drawing
    ``block`` numbers at once and handing them out of a Python list is several times
    cheaper, and the stream stays a deterministic function of the generator.

    Parameters
    ----------
    rng : numpy.random.Generator
    block : int
        Numbers drawn per refill.
    """

    __slots__ = ("_block", "_buf", "_i", "_rng")

    def __init__(self, rng: np.random.Generator, block: int = 1 << 15):
        self._rng, self._block = rng, block
        self._buf: list = []
        self._i = 0

    def random(self) -> float:
        """The next uniform number in [0, 1)."""
        i = self._i
        if i >= len(self._buf):
            self._buf = self._rng.random(self._block).tolist()
            i = 0
        self._i = i + 1
        return self._buf[i]

    def integers(self, high: int) -> int:
        """A uniform integer in ``[0, high)``."""
        return int(self.random() * high)


class GenerativeModel(ABC):
    """A POMDP given by a simulator, with integer actions.

    Attributes
    ----------
    n_actions : int
        Actions are ``0 .. n_actions - 1``.
    discount : float
        In (0, 1].
    """

    n_actions: int
    discount: float = 1.0

    @abstractmethod
    def step(self, state, action: int, rng: UniformStream):
        """Simulate one step.

        Parameters
        ----------
        state
            A state (an int where the problem allows, for speed).
        action : int
        rng : UniformStream
            Source of randomness (``random()``, ``integers(high)``).

        Returns
        -------
        next_state, observation, reward : object, hashable, float
        terminal : bool
            True if the episode ended (nothing follows).
        """


class ParticleBelief:
    """A belief held as a numpy array of state particles (equally weighted).

    Parameters
    ----------
    particles : array_like, shape (n,)
    """

    def __init__(self, particles):
        self.particles = np.asarray(particles)
        if self.particles.ndim != 1 or len(self.particles) == 0:
            raise InvalidInputError(
                f"particles must be a non-empty 1-D array; got shape {self.particles.shape}")

    def sample_state(self, rng: np.random.Generator):
        """One state drawn uniformly from the particles."""
        return self.particles[rng.integers(len(self.particles))].item()

    def sample_states(self, n: int, rng: np.random.Generator) -> list:
        """``n`` states drawn with replacement, as a Python list (for the hot loop)."""
        return self.particles[rng.integers(len(self.particles), size=n)].tolist()


@dataclass(frozen=True)
class SearchResult:
    """What one tree search found at the root.

    Attributes
    ----------
    action : int
        The action with the highest value among those tried.
    q : numpy.ndarray, shape (A,)
        Mean discounted return of each root action (``-inf`` if never tried).
    visits : numpy.ndarray of int, shape (A,)
    value : float
        ``max(q)``, the root value estimate (biased low by exploration).
    backed_up : float
        The root value with maxima backed up through the tree
        (:meth:`POUCT.backed_up_value`).
    simulations : int
        Visits of the root (a kept tree's earlier ones included).
    nodes : int
        History nodes in the tree.
    """

    action: int
    q: np.ndarray
    visits: np.ndarray
    value: float
    backed_up: float
    simulations: int
    nodes: int




class POUCT:
    """Partially observable UCT (POMCP's search without particle reinvigoration).

    Parameters
    ----------
    model : GenerativeModel
    simulations : int
        Simulations per search, in [1, 1e8].
    depth : int
        Planning horizon in steps (tree and rollout together), in [1, 1000].
    exploration : float
        UCB1 constant ``c`` in ``Q + c * sqrt(log N / n)``, >= 0; of the order of the
        spread of the returns.
    discount : float, optional
        In (0, 1]; the model's by default.
    rollout_policy : callable, optional
        ``policy(state, rng) -> action`` used below the tree; uniform random actions if
        None.

    Notes
    -----
    The tree lives in flat lists indexed by node id (``n_visits``) and by
    ``node * A + action`` (``q_visits``, ``q_value``, ``q_children``: observation -> child
    id), so a simulation creates at most one dict and no node objects.
    """

    def __init__(self, model: GenerativeModel, simulations: int = 1000, depth: int = 20,
                 exploration: float = 100.0, discount: float | None = None,
                 rollout_policy=None):
        if not isinstance(model, GenerativeModel):
            raise InvalidInputError(f"model must be a GenerativeModel; got {type(model).__name__}")
        self.model = model
        self.simulations = check_scalar(simulations, "simulations", low=1, high=MAX_SIMULATIONS,
                                        context="POUCT")
        self.depth = check_scalar(depth, "depth", low=1, high=MAX_DEPTH, context="POUCT")
        self.exploration = check_scalar(exploration, "exploration", "real", low=0.0,
                                        context="POUCT")
        self.discount = check_scalar(model.discount if discount is None else discount,
                                     "discount", "real", low=0.0, high=1.0, low_open=True,
                                     context="POUCT")
        if rollout_policy is not None and not callable(rollout_policy):
            raise InvalidInputError("rollout_policy must be callable(state, rng) -> action")
        self.rollout_policy = rollout_policy
        self._reset()

    def _reset(self) -> None:
        self.n_visits: list[int] = [0]
        self.v_value: list[float] = [0.0]  # mean return from each node on
        self.q_reward: list[float] = [0.0] * self.model.n_actions  # mean immediate reward
        self.q_visits: list[int] = [0] * self.model.n_actions
        self.q_value: list[float] = [0.0] * self.model.n_actions
        self.q_children: list[dict | None] = [None] * self.model.n_actions
        # next states reached through each root (action, observation): the posterior
        self._root_particles: dict = {}

    def search(self, belief, rng: np.random.Generator, keep_tree: bool = False) -> SearchResult:
        """Run ``simulations`` simulations from ``belief``; return the root's statistics.

        Parameters
        ----------
        belief : ParticleBelief or array_like of states
        rng : numpy.random.Generator
            The only source of randomness (same seed, same tree).
        keep_tree : bool
            Add to the tree kept by :meth:`advance` instead of starting afresh.

        Returns
        -------
        SearchResult
        """
        if not isinstance(belief, ParticleBelief):
            belief = ParticleBelief(belief)
        if not isinstance(rng, np.random.Generator):
            raise InvalidInputError("rng must be a numpy.random.Generator")
        if not keep_tree:
            self._reset()
        self._root_particles = {}
        stream = UniformStream(rng)
        # draw all root states at once: one vectorized call instead of one per simulation
        for state in belief.sample_states(self.simulations, rng):
            self._simulate(state, stream)
        return self.result()

    def result(self) -> SearchResult:
        """Statistics of the current tree's root."""
        n_a = self.model.n_actions
        visits = np.array(self.q_visits[:n_a], dtype=int)
        q = np.where(visits > 0, np.array(self.q_value[:n_a]), -np.inf)
        best = int(np.argmax(q))
        return SearchResult(action=best, q=q, visits=visits, value=float(q[best]),
                            backed_up=self.backed_up_value(),
                            simulations=int(self.n_visits[0]), nodes=len(self.n_visits))

    def backed_up_value(self, min_visits: int = 20) -> float:
        """Root value with maxima backed up through the tree instead of sample means.

        A node's mean return also averages the exploratory actions UCB1 tried below it, so
        it underestimates the value of acting well. Here a node visited at least
        ``min_visits`` times is worth the best of its actions, each worth its mean
        immediate reward plus the discounted, visit-weighted worth of its children
        (simulations that ended or hit the depth limit there add nothing); a rarer node is
        worth its mean return, since a maximum over few noisy samples is biased upwards.
        """
        return float(np.max(self.backed_up_q(min_visits)))

    def backed_up_q(self, min_visits: int = 20) -> np.ndarray:
        """The root actions' values with maxima backed up (see :meth:`backed_up_value`).

        Returns
        -------
        numpy.ndarray, shape (n_actions,)
            ``-inf`` for an action never tried at the root.
        """
        n_a, gamma = self.model.n_actions, self.discount
        n_visits, q_visits = self.n_visits, self.q_visits
        worth = list(self.v_value)

        def action_worth(q: int) -> float:
            nq = q_visits[q]
            if nq == 0:
                return -math.inf
            children = self.q_children[q]
            cont = 0.0
            if children:
                cont = sum(n_visits[ch] * worth[ch] for ch in children.values()) / nq
            return self.q_reward[q] + gamma * cont

        # children are always created after their parents: one pass from the last node back
        for node in range(len(n_visits) - 1, 0, -1):
            if n_visits[node] >= min_visits:
                worth[node] = max(action_worth(q) for q in range(node * n_a, node * n_a + n_a))
        return np.array([action_worth(q) for q in range(n_a)])

    def posterior(self, action: int, observation, n: int, rng: np.random.Generator,
                  belief=None, max_tries: int = 100_000) -> ParticleBelief:
        """Particles of the belief after ``action`` and ``observation`` at the root.

        Starts from the next states the last search reached through that branch and tops
        them up to ``n`` by rejection sampling from ``belief`` (the last search's root
        belief), the usual POMCP remedy for particle deprivation.

        Raises
        ------
        InvalidInputError
            If no particle consistent with the observation is found in ``max_tries``.
        """
        out = list(self._root_particles.get((action, observation), ()))[:n]
        if len(out) < n:
            if belief is None:
                raise InvalidInputError(
                    f"only {len(out)} particles reached observation {observation!r}; "
                    "pass belief to top them up")
            if not isinstance(belief, ParticleBelief):
                belief = ParticleBelief(belief)
            stream = UniformStream(rng)
            tries = 0
            while len(out) < n:
                for s in belief.sample_states(min(4 * (n - len(out)), max_tries), rng):
                    nxt, obs, _, _ = self.model.step(s, action, stream)
                    tries += 1
                    if obs == observation:
                        out.append(nxt)
                        if len(out) == n:
                            break
                if tries >= max_tries and len(out) < n:
                    raise InvalidInputError(
                        f"observation {observation!r} after action {action} was reached by "
                        f"{len(out)} of {tries} simulated particles; need {n}")
        return ParticleBelief(np.asarray(out))

    def advance(self, action: int, observation) -> bool:
        """Make the subtree below the root's ``(action, observation)`` the new root.

        Its statistics then seed the next ``search(..., keep_tree=True)``, as POMCP reuses
        its tree between real steps. Call :meth:`posterior` first (it reads the old root).

        Returns
        -------
        bool
            False if that branch was never simulated (the tree is then empty).
        """
        n_a = self.model.n_actions
        children = self.q_children[int(action)] if 0 <= int(action) < n_a else None
        start = children.get(observation) if children else None
        if start is None:
            self._reset()
            return False
        old = (self.n_visits, self.v_value, self.q_reward, self.q_visits, self.q_value,
               self.q_children)
        self._reset()
        n_visits, v_value, q_reward, q_visits, q_value, q_children = (
            [], [], [], [], [], [])
        # breadth first, so that children keep larger ids than their parents
        order = [start]
        for node in order:
            n_visits.append(old[0][node])
            v_value.append(old[1][node])
            for q in range(node * n_a, node * n_a + n_a):
                q_reward.append(old[2][q])
                q_visits.append(old[3][q])
                q_value.append(old[4][q])
                kids = old[5][q]
                if kids is None:
                    q_children.append(None)
                    continue
                remapped = {}
                for obs, ch in kids.items():
                    remapped[obs] = len(order)
                    order.append(ch)
                q_children.append(remapped)
        self.n_visits, self.v_value, self.q_reward = n_visits, v_value, q_reward
        self.q_visits, self.q_value, self.q_children = q_visits, q_value, q_children
        return True

    # -- the hot loop ------------------------------------------------------------------

    def _simulate(self, state, rng: UniformStream) -> None:
        n_a = self.model.n_actions
        step = self.model.step
        gamma, c, depth = self.discount, self.exploration, self.depth
        n_visits, v_value, q_visits, q_value, q_reward, q_children = (
            self.n_visits, self.v_value, self.q_visits, self.q_value, self.q_reward,
            self.q_children)
        log, sqrt = math.log, math.sqrt
        path: list[int] = []  # q-node indices visited, root first
        nodes: list[int] = []  # node ids visited (the new leaf included), root first
        rewards: list[float] = []
        node, d, tail = 0, 0, 0.0
        while True:
            # UCB1; an untried action goes first (in index order, so ties are seeded)
            base = node * n_a
            n = n_visits[node]
            best, best_u = base, -math.inf
            if n:
                k = c * sqrt(log(n))
                for q in range(base, base + n_a):
                    nq = q_visits[q]
                    if nq == 0:
                        best = q
                        break
                    u = q_value[q] + k / sqrt(nq)
                    if u > best_u:
                        best, best_u = q, u
            nodes.append(node)
            state, obs, r, done = step(state, best - base, rng)
            path.append(best)
            rewards.append(r)
            d += 1
            if d == 1:
                key = (best - base, obs)
                bucket = self._root_particles.get(key)
                if bucket is None:
                    self._root_particles[key] = [state]
                else:
                    bucket.append(state)
            if done or d >= depth:
                break
            children = q_children[best]
            if children is None:
                children = q_children[best] = {}
            child = children.get(obs)
            if child is None:
                # leave the tree: add one node, then estimate its value by a rollout
                children[obs] = len(n_visits)
                n_visits.append(0)  # counted in the backup below
                v_value.append(0.0)
                nodes.append(len(n_visits) - 1)
                q_reward.extend([0.0] * n_a)
                q_visits.extend([0] * n_a)
                q_value.extend([0.0] * n_a)
                q_children.extend([None] * n_a)
                tail = self._rollout(state, depth - d, rng)
                break
            node = child
        # back up discounted returns from the leaf to the root
        ret = tail
        if len(nodes) > len(path):  # the new leaf: its value is the rollout's
            leaf = nodes[-1]
            n_visits[leaf] = 1
            v_value[leaf] = tail
        for i in range(len(path) - 1, -1, -1):
            r = rewards[i]
            ret = r + gamma * ret
            q = path[i]
            nq = q_visits[q] + 1
            q_visits[q] = nq
            q_value[q] += (ret - q_value[q]) / nq
            q_reward[q] += (r - q_reward[q]) / nq
            node = nodes[i]
            nv = n_visits[node] + 1
            n_visits[node] = nv
            v_value[node] += (ret - v_value[node]) / nv

    def _rollout(self, state, steps: int, rng: UniformStream) -> float:
        step, gamma, n_a = self.model.step, self.discount, self.model.n_actions
        policy = self.rollout_policy
        ret, g = 0.0, 1.0
        for _ in range(steps):
            a = int(rng.random() * n_a) if policy is None else policy(state, rng)
            state, _, r, done = step(state, a, rng)
            ret += g * r
            if done:
                break
            g *= gamma
        return ret
