"""The PyBullet kitchen: arms, controllers, tools, food, material model, actions, sensors,
and the robots' sensing profiles."""

from beliefplan.sim.actions import ACTIONS, INFO_ACTIONS
from beliefplan.sim.food.catalog import FoodObject, category_names, get_category
from beliefplan.sim.kitchen import Kitchen
from beliefplan.sim.robots import Robot, robot_names

__all__ = ["ACTIONS", "INFO_ACTIONS", "FoodObject", "Kitchen", "Robot", "category_names",
           "get_category", "robot_names"]
