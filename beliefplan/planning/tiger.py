"""The classic Tiger POMDP as a :class:`~beliefplan.planning.lookahead.BeliefProblem`.

A tiger is behind the left or the right door. Listening costs 1 and hears the tiger on the
correct side with probability 0.85; opening the tiger's door costs 100, the other door pays
10. The belief is the probability that the tiger is on the left. In the repeated form the
tiger is placed anew after a door opens; in the episodic form the episode ends.
"""

from __future__ import annotations

import numpy as np

from beliefplan.planning.lookahead import BeliefProblem

LISTEN, OPEN_LEFT, OPEN_RIGHT = 0, 1, 2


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
