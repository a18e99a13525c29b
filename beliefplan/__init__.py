"""beliefplan: belief-space manipulation planning with haptic perception of deformable food."""

from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from beliefplan.properties import PROPERTIES
from beliefplan.recording import HapticRecording

try:
    __version__ = version("beliefplan")
except PackageNotFoundError:  # running from a source tree without an install
    __version__ = "0.0.0+unknown"

# Gymnasium's "beliefplan/FoodProbe-v0", registered without importing gymnasium here
# (see beliefplan.envs); nothing happens when gymnasium is not installed.
from beliefplan.envs import register_on_import

register_on_import()

# sim/, tasks/ and rewards/ sit beside this folder in a checkout (pyproject.toml maps them
# into the package at install). Imported from the checkout root, where the source tree
# shadows an installed copy, they are found there: the checkout root joins the search path
# of beliefplan's subpackages.
_ROOT = Path(__file__).resolve().parent.parent
if not (Path(__file__).resolve().parent / "sim").is_dir() and all(
        (_ROOT / name / "__init__.py").is_file() for name in ("sim", "tasks", "rewards")):
    __path__.append(str(_ROOT))

# The runner pulls in the simulator, scikit-learn and the planners; ``import beliefplan``
# stays light by importing it on first use.
_LAZY = {"run_task": "beliefplan.experiment.runner", "TaskResult": "beliefplan.experiment.runner",
         "run_config": "beliefplan.experiment.runner", "RunConfig": "beliefplan.experiment.config",
         "Agent": "beliefplan.agent", "PropertySpace": "beliefplan.properties",
         "register_perceiver": "beliefplan.experiment.perceivers",
         "unregister_perceiver": "beliefplan.experiment.perceivers"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'beliefplan' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_LAZY])


__all__ = ["PROPERTIES", "Agent", "HapticRecording", "PropertySpace", "RunConfig", "TaskResult",
           "__version__", "register_perceiver", "run_config", "run_task",
           "unregister_perceiver"]
