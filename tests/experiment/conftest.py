"""Fixtures of the run-directory test modules."""

import pytest
from tiny_models import FIT, TINY

from beliefplan.experiment.runner import fit_models


@pytest.fixture(scope="module")
def cache(shared_tmp):
    """One model cache for the run-directory test modules of a session (the ``tiny-models``
    entry of :func:`shared_tmp`): the models are fitted once."""
    path = shared_tmp / "tiny-models"
    path.mkdir(exist_ok=True)
    fit_models(TINY, cache_dir=path, workers=2, progress=False, **FIT)
    return path
