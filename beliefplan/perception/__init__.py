"""Perception: haptic recordings to property estimates with uncertainty.

A :class:`Perceiver` is fitted on labelled recordings and then turns one recording into an
:class:`Observation` (mean and covariance in property space). :class:`SVRPerceiver` is the
per-action linear nu-SVR of Gemici & Saxena; :func:`perception_table` reproduces their
Table II. :class:`GroupVAEPerceiver` (the Sequential Group VAE) and
:class:`LatentFilterPerceiver` learn latent codes from the signals and accumulate an object's
probes (``observe(recording, context=previous)``).
"""

from beliefplan.perception.base import Observation, Perceiver, check_is_fitted
from beliefplan.perception.evaluate import format_table, nrmse, perception_table
from beliefplan.perception.svr import SVRPerceiver

_LATENT = ("GroupVAEPerceiver", "LatentFilterPerceiver", "LatentPerceiver", "load_perceiver")


def __getattr__(name):
    # the latent perceivers import torch: only when asked for
    if name in _LATENT:
        from beliefplan.perception import latent

        return getattr(latent, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "GroupVAEPerceiver",
    "LatentFilterPerceiver",
    "LatentPerceiver",
    "Observation",
    "Perceiver",
    "SVRPerceiver",
    "check_is_fitted",
    "format_table",
    "load_perceiver",
    "nrmse",
    "perception_table",
]
