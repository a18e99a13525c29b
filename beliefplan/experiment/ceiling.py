"""What a task allows at best: every task action tried on undamaged copies of its objects.

A planner's success rate on a task is bounded by the kitchen: some instances sit past a
physical margin for every action (a tofu stuck to the board, a bread that tears the
steadying fork out). :func:`task_ceiling` meets the same objects as
:func:`~beliefplan.run_task` with the same seed and, for each trial, executes every task
action of its subgoal on a fresh, unprobed copy of the object. It reports how often the
table's best action for the object's true category succeeds (a perfect perceiver acting at
once) and how often some action does (an oracle that knows the instance). A planner can
still pass the second figure, only through successes a probe made (an object a probe left in
pieces counts as cut or split; see ``successes_by_probe`` in the results). The kitchen runs
without injected faults.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from tqdm.auto import tqdm

# oracle_row: one trial's row, in the trials module (the runner runs it as a job too)
from beliefplan.experiment.trials import oracle_row

__all__ = ["Ceiling", "oracle_row", "task_ceiling"]


@dataclass(frozen=True)
class Ceiling:
    """The kitchen's bound on a task.

    Attributes
    ----------
    task : str
    seed : int
    trials : int
    best_success : int
        Trials where one of the table's best actions for the true category succeeds.
    any_success : int
        Trials where some task action of the subgoal succeeds.
    per_trial : tuple of dict
        ``{"trial", "category", "subgoal", "best", "works"}``: the best actions and those
        that succeed, per trial.
    """

    task: str
    seed: int
    trials: int
    best_success: int
    any_success: int
    per_trial: tuple

    def __str__(self) -> str:
        n = max(self.trials, 1)
        return (f"task {self.task!r}, seed {self.seed}, {self.trials} trials on undamaged "
                f"objects: the true category's best action succeeds on "
                f"{self.best_success}/{self.trials} ({100 * self.best_success / n:.1f} %), "
                f"some task action on {self.any_success}/{self.trials} "
                f"({100 * self.any_success / n:.1f} %)")


def task_ceiling(name, *, trials: int | None = None, seed: int = 0, rewards=None,
                 models=None, dataset=None, cache_dir: str | os.PathLike | None = None,
                 progress: bool = True, catalog=None) -> Ceiling:
    """Execute every task action on fresh copies of a task's objects.

    Parameters
    ----------
    name : str, path or TaskSpec
        As :func:`~beliefplan.run_task`.
    trials, seed : int
        As :func:`~beliefplan.run_task` (the same seed meets the same objects).
    rewards : str, path or RewardTable, optional
        The table whose best actions are scored (default ``"expert"``).
    models : FittedModels, optional
        Only their held-out test objects and kitchen seed are used (fitted or read from
        the cache when not given).
    dataset, cache_dir, progress, catalog
        As :func:`~beliefplan.run_task`.

    Returns
    -------
    Ceiling
    """
    from beliefplan.experiment.models import check_models_catalog, fit_models, run_catalog
    from beliefplan.experiment.trials import make_trials
    from beliefplan.rewards import RewardTable
    from beliefplan.sim import Kitchen
    from beliefplan.tasks import load_task
    from beliefplan.validation import check_scalar

    catalog = run_catalog(dataset, catalog)
    spec = load_task(name, catalog=catalog)
    seed = check_scalar(seed, "seed", low=0)
    table = rewards if isinstance(rewards, RewardTable) else RewardTable.load(
        rewards or "expert")
    if models is None:
        models = fit_models(dataset, cache_dir=cache_dir, progress=progress, catalog=catalog)
    check_models_catalog(models, catalog)
    n = (len(spec.base_trials(models.test_instances)) if trials is None
         else check_scalar(trials, "trials", low=1))
    kitchen = Kitchen(seed=models.kitchen_seed, catalog=catalog,
                      robot=getattr(models, "robot", None))
    rows = []
    try:
        for t in tqdm(make_trials(spec, n, seed, models.test_instances),
                      desc=f"{spec.name} ceiling", unit="trial", disable=not progress):
            rows.append(oracle_row(kitchen, table, t))
    finally:
        kitchen.close()
    return Ceiling(spec.name, seed, n,
                   sum(any(a in r["works"] for a in r["best"]) for r in rows),
                   sum(bool(r["works"]) for r in rows), tuple(rows))
