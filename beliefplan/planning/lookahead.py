"""Belief-space lookahead over a small problem interface (sparse sampling).

A :class:`BeliefProblem` says, for a belief, what every action earns immediately, which
actions end the episode (task actions, opening a door), and which beliefs an information
action can lead to with what probability (enumerated for discrete observations, sampled
otherwise). :func:`q_values` then computes, to a depth ``d``::

    V_0(b)    = max(stop(b), max over terminal a of r(b, a))   (act, or stop)
    Q_d(b, a) = r(b, a)                                     (a terminal)
    Q_d(b, a) = r(b, a) + gamma * sum_o p(o | b, a) V_{d-1}(b'_o)   (a informative)
    V_d(b)    = max(stop(b), max over allowed a of Q_d(b, a))

where ``stop(b)`` is the value of ending the episode with no terminal action at all
(``-inf`` unless the problem allows it: then the robot must act). The value of information
is ``Q_d(b, probe) - max(stop(b), max_terminal Q_d)``, explicit in :class:`Lookahead`.
With ``n`` sampled observations per informative action the cost grows as
``(A_info * n) ** d``; it is written by hand because no maintained library plans over
arbitrary belief objects (pomdp_py needs explicit state/observation models and a global
random module).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from beliefplan.errors import InvalidInputError
from beliefplan.validation import check_scalar

__all__ = ["BeliefProblem", "Lookahead", "q_values"]

#: Deepest lookahead accepted (the cost is exponential in the depth).
MAX_DEPTH = 8


class BeliefProblem(ABC):
    """What a lookahead planner needs to know about a problem.

    Attributes
    ----------
    actions : tuple of str
        Action names, in a fixed order.
    terminal : numpy.ndarray of bool, shape (A,)
        True for actions that end the episode (no observation follows).
    discount : float
        In (0, 1].
    """

    actions: tuple
    terminal: np.ndarray
    discount: float = 1.0

    @abstractmethod
    def rewards(self, belief) -> np.ndarray:
        """Expected immediate reward of every action under ``belief``, shape (A,)."""

    @abstractmethod
    def branches(self, belief, action: int, n: int, rng: np.random.Generator):
        """Where an informative action leads.

        Returns
        -------
        probs : numpy.ndarray, shape (k,)
            Probabilities of the ``k`` branches (summing to 1).
        beliefs : list of length k
            The updated belief of each branch.
        """

    def allowed(self, belief, depth_used: int) -> np.ndarray:
        """Mask (A,) of the actions allowed ``depth_used`` steps into the lookahead."""
        return np.ones(len(self.actions), dtype=bool)

    def continuation(self, belief) -> float:
        """Value that follows a terminal action (0: the episode ends)."""
        return 0.0

    def stop_value(self, belief) -> float:
        """Value of ending the episode without a terminal action (``-inf``: not allowed)."""
        return -np.inf

    def root_q(self, belief, depth: int, n: int, rng: np.random.Generator) -> np.ndarray:
        """:func:`q_values` at ``belief``, the values a decision rests on; a problem may
        compute them faster (the same values, the same draws from ``rng``)."""
        return q_values(self, belief, depth, n, rng)


def check_depth(depth) -> int:
    """A lookahead depth in [0, :data:`MAX_DEPTH`]."""
    return check_scalar(depth, "depth", low=0, high=MAX_DEPTH, context="lookahead")


def _value(problem: BeliefProblem, belief, depth: int, used: int, n: int, rng) -> float:
    return max(float(np.max(q_values(problem, belief, depth, n, rng, _used=used))),
               float(problem.stop_value(belief)))


def q_values(problem: BeliefProblem, belief, depth: int, n: int,
             rng: np.random.Generator, _used: int = 0) -> np.ndarray:
    """Action values ``Q_depth(belief, a)``, shape (A,); ``-inf`` where not allowed.

    Parameters
    ----------
    problem : BeliefProblem
    belief : object
        Whatever the problem's beliefs are.
    depth : int
        Informative actions that may still be taken before a terminal one (0: act now).
    n : int
        Observations sampled per informative action (problems with enumerable
        observations may ignore it).
    rng : numpy.random.Generator
    """
    r = np.asarray(problem.rewards(belief), dtype=float)
    allowed = np.asarray(problem.allowed(belief, _used), dtype=bool)
    q = np.full(len(problem.actions), -np.inf)
    term = problem.terminal & allowed
    if term.any():
        cont = problem.continuation(belief)
        q[term] = r[term] + (problem.discount * cont if cont else 0.0)
    if depth > 0:
        for a in np.flatnonzero(allowed & ~problem.terminal):
            probs, children = problem.branches(belief, int(a), n, rng)
            v = sum(float(p) * _value(problem, child, depth - 1, _used + 1, n, rng)
                    for p, child in zip(probs, children, strict=True))
            q[a] = r[a] + problem.discount * v
    if not np.any(np.isfinite(q)) and not np.isfinite(problem.stop_value(belief)):
        raise InvalidInputError("no action is allowed at this point of the lookahead "
                                "(a problem must allow a terminal action or stopping at "
                                "depth 0)")
    return q


@dataclass(frozen=True)
class Lookahead:
    """One decision and what it rests on.

    Attributes
    ----------
    action : str or None
        None: stopping (ending the episode with no terminal action) is worth the most.
    q : dict of str to float
        Every allowed action's value.
    act_now : float
        The best terminal action's value (acting without more information).
    value_of_information : dict of str to float
        Per informative action, its value minus the best of ``act_now`` and ``stop``
        (positive: probing pays).
    stop : float
        The value of stopping (``-inf`` where the problem does not allow it).
    """

    action: str | None
    q: dict
    act_now: float
    value_of_information: dict
    stop: float = -np.inf


def decide(problem: BeliefProblem, belief, depth: int, n: int,
           rng: np.random.Generator) -> Lookahead:
    """The best action and its lookahead values (ties go to the earlier action, and an
    action to stopping)."""
    depth = check_depth(depth)
    q = np.asarray(problem.root_q(belief, depth, n, rng), dtype=float)
    stop = float(problem.stop_value(belief))
    finite = np.isfinite(q)
    action = None
    if finite.any():
        best = int(np.flatnonzero(finite)[np.argmax(q[finite])])
        if q[best] >= stop:
            action = problem.actions[best]
    term = finite & problem.terminal
    act_now = float(q[term].max()) if term.any() else -np.inf
    base = max(act_now, stop)
    voi = {problem.actions[a]: float(q[a] - base)
           for a in np.flatnonzero(finite & ~problem.terminal)}
    return Lookahead(action,
                     {problem.actions[a]: float(q[a]) for a in np.flatnonzero(finite)},
                     act_now, voi, stop)


def stationary_continuation(make_problem, reset_belief, depth: int, n: int = 0,
                            rng: np.random.Generator | None = None, tol: float = 1e-6,
                            max_iter: int = 1000) -> float:
    """The value that follows a terminal action in a repeated problem, as a fixed point.

    In a repeated problem (the Tiger is placed anew after a door opens) a terminal action
    is followed by the value of the reset belief. Starting from 0, this iterates
    ``c <- V_depth(reset_belief)`` under ``make_problem(c)`` until it settles.

    Parameters
    ----------
    make_problem : callable
        ``continuation -> BeliefProblem``.
    reset_belief : object
    depth, n : int
    rng : numpy.random.Generator, optional
        For problems that sample observations (default seeded 0 each iteration, so the
        iteration is deterministic).
    tol : float
    max_iter : int

    Returns
    -------
    float

    Raises
    ------
    InvalidInputError
        When the iteration does not settle (the lookahead's values diverge).
    """
    depth = check_depth(depth)
    c = 0.0
    for _ in range(max_iter):
        gen = np.random.default_rng(0) if rng is None else rng
        v = _value(make_problem(c), reset_belief, depth, 0, n, gen)
        if not np.isfinite(v):
            break
        if abs(v - c) <= tol * max(1.0, abs(v)):
            return v
        c = v
    raise InvalidInputError(f"the continuation value did not settle in {max_iter} iterations "
                            f"(last {c!r}); a discount below 1 is needed")
