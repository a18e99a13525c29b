"""The tiny data set and linear fit that the run-directory test modules share."""

from beliefplan.data.dataset import DatasetConfig
from beliefplan.experiment.models import LINEAR_SVR_SETTINGS as LINEAR

#: Three categories, two info actions, 24 probes: models fitted in seconds.
TINY = DatasetConfig(n_probes=24, n_instances=12, categories=("apple", "bread", "tomato"),
                     actions=("split", "bend"), seed=5)
FIT = {"perception": {**LINEAR, "nu_grid": [0.5], "C_grid": [0.1], "cv": 2}}
