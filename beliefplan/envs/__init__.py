"""Gymnasium environments: ``beliefplan/FoodProbe-v0`` (:class:`FoodProbeEnv`).

``import beliefplan`` registers the environment with Gymnasium's registry when Gymnasium is
installed, without importing Gymnasium itself (it would add tens of milliseconds to every
``import beliefplan``): if Gymnasium is already imported the id is registered at once,
otherwise a one-shot import hook registers it as soon as Gymnasium finishes importing. The
registry entry point is a string, so the environment's module (the simulator, the
perception models) loads only on :func:`gymnasium.make`::

    import beliefplan
    import gymnasium as gym

    env = gym.make("beliefplan/FoodProbe-v0", subgoal="cut", models=models)

``gym.make("beliefplan:beliefplan/FoodProbe-v0")`` works without the first import.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys

__all__ = ["ENTRY_POINT", "ENV_ID", "BatchedAsyncVectorEnv", "FoodProbeEnv", "register_envs",
           "register_on_import"]

#: The registered id.
ENV_ID = "beliefplan/FoodProbe-v0"
#: Where Gymnasium finds the class (loaded on first ``make``).
ENTRY_POINT = "beliefplan.envs.food_probe:FoodProbeEnv"


def register_envs() -> None:
    """Register :data:`ENV_ID` with Gymnasium (imports Gymnasium; idempotent)."""
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point=ENTRY_POINT)


class _AfterImport(importlib.abc.MetaPathFinder):
    """Registers the environments right after ``gymnasium`` has been imported, then leaves."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        exec_module = loader.exec_module

        def exec_then_register(module):
            exec_module(module)
            register_envs()

        loader.exec_module = exec_then_register
        return spec


def register_on_import() -> None:
    """Called by ``import beliefplan``: register now, later, or never (no Gymnasium)."""
    if "gymnasium.envs.registration" in sys.modules:
        register_envs()
    elif importlib.util.find_spec("gymnasium") is not None:
        if not any(isinstance(f, _AfterImport) for f in sys.meta_path):
            sys.meta_path.insert(0, _AfterImport())


def __getattr__(name: str):
    if name == "FoodProbeEnv":
        from beliefplan.envs.food_probe import FoodProbeEnv

        return FoodProbeEnv
    if name == "BatchedAsyncVectorEnv":
        from beliefplan.envs.vector import BatchedAsyncVectorEnv

        return BatchedAsyncVectorEnv
    raise AttributeError(f"module 'beliefplan.envs' has no attribute {name!r}")
