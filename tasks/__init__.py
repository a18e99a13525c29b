"""Task specifications (which objects, subgoals, steps and scoring) and their registry.

Built in (data files in this package):

``"food"``
    Every held-out test object of the haptic data set with each of the four subgoals, at
    most 3 steps; the headline is the failure rate (a task action that fails in the kitchen),
    trials that never act within 3 steps are counted apart as undecided (Gemici & Saxena,
    Figs. 10 and 11).
``"salad"``
    The paper's 60 subgoal trials (9 flip, 7 move, 15 split, 29 cut) on salad ingredients
    with the unseen tofu among them, at most 6 steps; the headline is the success rate, and
    a trial that never acts has failed (Table III).

:func:`load_task` takes a built-in name or the path of a user's own spec file; the format is
described in :mod:`beliefplan.tasks.registry`. :func:`beliefplan.run_task` runs a task.
"""

from beliefplan.tasks.registry import (
    DATASET_TEST,
    TaskSpec,
    TaskSpecError,
    load_task,
    task_names,
)

__all__ = ["DATASET_TEST", "TaskSpec", "TaskSpecError", "load_task", "task_names"]
