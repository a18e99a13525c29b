"""Belief layer: haptic categories (Dirichlet-process mixtures) and the mixture belief.

:func:`discover_categories` turns per-action property estimates into
:class:`HapticCategories`; :meth:`MixtureBelief.from_categories` starts a belief over them,
and :meth:`MixtureBelief.update` integrates perception :class:`~beliefplan.perception.Observation`
objects one by one, returning a new belief each time.
"""

from beliefplan.belief.categories import HapticCategories, discover_categories
from beliefplan.belief.mixture import RULES, MixtureBelief

__all__ = ["RULES", "HapticCategories", "MixtureBelief", "discover_categories"]
