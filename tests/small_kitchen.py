"""The small kitchen configuration several test modules share (fitted once per session by
conftest's ``small_models``)."""

#: The small kitchen data set (all four info actions, 60 instances) and linear fit that the
#: scenario, protocol, outcome, active-perception and report tests share: one data set, one
#: fit and one outcome matrix per session, in one cache.
SMALL = dict(n_probes=120, n_instances=60, seed=2)
SMALL_FIT = {"nu_grid": [0.5], "C_grid": [0.01, 0.1]}


def small_config():
    """:data:`SMALL` as a ``DatasetConfig``."""
    from beliefplan.data.dataset import DatasetConfig

    return DatasetConfig(**SMALL)


def small_fit():
    """:data:`SMALL_FIT` over the paper's linear nu-SVR settings."""
    from beliefplan.experiment.models import LINEAR_SVR_SETTINGS

    return {**LINEAR_SVR_SETTINGS, **SMALL_FIT}
