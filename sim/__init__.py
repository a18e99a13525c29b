"""The PyBullet kitchen: arms, controllers, tools, food, material model, actions, sensors."""

from beliefplan.sim.actions import ACTIONS, INFO_ACTIONS
from beliefplan.sim.food.catalog import FoodObject, category_names, get_category
from beliefplan.sim.kitchen import Kitchen

__all__ = ["ACTIONS", "INFO_ACTIONS", "FoodObject", "Kitchen", "category_names", "get_category"]
