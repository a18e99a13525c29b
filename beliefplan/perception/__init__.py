"""Perception: haptic recordings to property estimates with uncertainty.

A :class:`Perceiver` is fitted on labelled recordings and then turns one recording into an
:class:`Observation` (mean and covariance in property space). :class:`SVRPerceiver` is the
per-action linear nu-SVR of Gemici & Saxena; :func:`perception_table` reproduces their
Table II.
"""

from beliefplan.perception.base import Observation, Perceiver, check_is_fitted
from beliefplan.perception.evaluate import format_table, nrmse, perception_table
from beliefplan.perception.svr import SVRPerceiver

__all__ = [
    "Observation",
    "Perceiver",
    "SVRPerceiver",
    "check_is_fitted",
    "format_table",
    "nrmse",
    "perception_table",
]
