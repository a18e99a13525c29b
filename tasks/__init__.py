"""Task specifications (which objects, subgoals, steps and trials) and their registry.

The food and salad tasks arrive with the planners; this package holds their data files.
"""
