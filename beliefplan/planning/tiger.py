"""The classic Tiger POMDP as a :class:`~beliefplan.planning.lookahead.BeliefProblem`.

A tiger is behind the left or the right door. Listening costs 1 and hears the tiger on the
correct side with probability 0.85; opening the tiger's door costs 100, the other door pays
10. The belief is the probability that the tiger is on the left. In the repeated form the
tiger is placed anew after a door opens; in the episodic form the episode ends.

Two forms of the same problem: :class:`TigerProblem` for the exact lookahead
(:mod:`beliefplan.planning.lookahead`), :class:`TigerModel` as a generative model for the
tree search (:mod:`beliefplan.planning.pomcp`).
"""

from __future__ import annotations

import numpy as np

from beliefplan.planning.lookahead import BeliefProblem
from beliefplan.planning.pomcp import GenerativeModel, ParticleBelief
from beliefplan.validation import check_scalar

#: Actions; states (0: tiger behind the left door) and observations (0: heard left).
LISTEN, OPEN_LEFT, OPEN_RIGHT = 0, 1, 2
TIGER_LEFT, TIGER_RIGHT = 0, 1


class TigerProblem(BeliefProblem):
    """Tiger with enumerated observations (the lookahead is exact and deterministic).

    Parameters
    ----------
    accuracy : float
        Probability of hearing the tiger on its side.
    listen_cost, penalty, prize : float
    discount : float
    continuation : float
        Value credited after a door opens (0: the lookahead treats opening as the end).
    """

    actions = ("listen", "open-left", "open-right")
    terminal = np.array([False, True, True])

    def __init__(self, accuracy: float = 0.85, listen_cost: float = 1.0,
                 penalty: float = 100.0, prize: float = 10.0, discount: float = 0.95,
                 continuation: float = 0.0):
        self.accuracy, self.listen_cost = accuracy, listen_cost
        self.penalty, self.prize, self.discount = penalty, prize, discount
        self._continuation = continuation

    def rewards(self, belief) -> np.ndarray:
        p = float(belief)  # P(tiger left)
        return np.array([-self.listen_cost,
                         p * -self.penalty + (1 - p) * self.prize,
                         (1 - p) * -self.penalty + p * self.prize])

    def hear(self, belief: float, heard_left: bool) -> tuple[float, float]:
        """Probability of hearing left (or right) and the belief after it."""
        a = self.accuracy
        like_l, like_r = (a, 1 - a) if heard_left else (1 - a, a)
        z = belief * like_l + (1 - belief) * like_r
        return z, belief * like_l / z

    def branches(self, belief, action, n, rng):
        p_l, b_l = self.hear(float(belief), True)
        p_r, b_r = self.hear(float(belief), False)
        return np.array([p_l, p_r]), [b_l, b_r]

    def continuation(self, belief) -> float:
        return self._continuation


class TigerModel(GenerativeModel):
    """The classic Tiger POMDP as a generative model (integer states and observations).

    Parameters
    ----------
    accuracy : float
        Probability of hearing the tiger on its side.
    listen_cost, penalty, prize : float
    discount : float
    episodic : bool
        True: the episode ends when a door opens. False (the repeated form): the tiger is
        placed anew and the observation after opening is uniform noise.
    """

    n_actions = 3
    actions = ("listen", "open-left", "open-right")

    def __init__(self, accuracy: float = 0.85, listen_cost: float = 1.0,
                 penalty: float = 100.0, prize: float = 10.0, discount: float = 0.95,
                 episodic: bool = True):
        self.accuracy = check_scalar(accuracy, "accuracy", "real", low=0.0, high=1.0,
                                     context="POUCT")
        self.listen_cost, self.penalty, self.prize = listen_cost, penalty, prize
        self.discount = check_scalar(discount, "discount", "real", low=0.0, high=1.0,
                                     low_open=True, context="POUCT")
        self.episodic = bool(episodic)

    def step(self, state, action, rng):
        if action == LISTEN:
            obs = state if rng.random() < self.accuracy else 1 - state
            return state, obs, -self.listen_cost, False
        # open-left (1) is right when the tiger is right (state 1), and vice versa
        reward = self.prize if (action == OPEN_LEFT) == (state == TIGER_RIGHT) else -self.penalty
        if self.episodic:
            return state, 0, reward, True
        return int(rng.random() * 2), int(rng.random() * 2), reward, False

    def particles(self, p_left: float, n: int) -> ParticleBelief:
        """``n`` particles with a fraction ``p_left`` of them tiger-left (deterministic)."""
        p = check_scalar(p_left, "p_left", "real", low=0.0, high=1.0, context="POUCT")
        k = int(round(p * n))
        return ParticleBelief(np.r_[np.zeros(k, dtype=np.int64), np.ones(n - k, dtype=np.int64)])
