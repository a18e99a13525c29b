"""One trial of a task: its object, its random streams and the loop of decisions.

:func:`make_trials` lays out a run's trials (object, subgoal, seed) from ``(seed, i)``
alone; :func:`run_job` runs one strategy on one of them, or an oracle row, in a per-process
context (:func:`init_context`: the kitchen, perceiver, prior, tables and planners) that the
local worker pool or the Ray actors (:mod:`beliefplan.experiment.execution`) set up once.

Common random numbers: trial ``i`` meets the same object instance, and a probe at step
``s`` of trial ``i`` gets the same sensor-noise stream, whatever the strategy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from beliefplan.errors import InvalidInputError, SimulationError
from beliefplan.experiment.models import HeldOutInstance
from beliefplan.experiment.results import (
    BY_PROBE_REASON,
    BeliefSummary,
    ObservationSummary,
    TrialRecord,
)
from beliefplan.planning.loop import DecisionLoop

__all__ = ["ORACLE", "Trial", "TrialContext", "best_task_actions", "close_context",
           "init_context", "init_worker", "make_trials", "oracle_row", "run_job", "run_job_line",
           "trial_extent", "trial_streams"]

# Stream ids under the run seed: object instances, per-trial noise and decisions, and the
# camera's look at the object (drawn only for a table that reads it, so that no other
# run's streams move).
_OBJECT_STREAM, _TRIAL_STREAM, _VIEW_STREAM = 1, 2, 3


@dataclass(frozen=True)
class Trial:
    """One trial: its object (category, seed, data-set instance) and subgoal."""

    index: int
    category: str
    subgoal: str
    object_seed: int
    instance_id: int | None  # a data-set test instance, or None for a fresh one


def best_task_actions(table, subgoal: str, category: str, properties) -> tuple[str, ...]:
    """The subgoal's best task actions for an object (all of them when rewards tie).

    Parameters
    ----------
    table : RewardTable
    subgoal : str
    category : str
        The object's true category: its column of the table decides when the table has it.
    properties : array_like, shape (6,)
        The object's true properties: the table is interpolated there for a category the
        table lacks.

    Returns
    -------
    tuple of str
    """
    acts = table.actions_for(subgoal)
    if category in table.categories:
        col = table.category_index(category)
        values = np.array([table.rewards[table.action_index(a), col] for a in acts])
    else:
        values = np.array([float(table.reward(a, np.asarray(properties, float)))
                           for a in acts])
    top = values.max()
    return tuple(a for a, v in zip(acts, values, strict=True) if v >= top - 1e-12)


@dataclass(frozen=True)
class TrialContext:
    """What every trial of a run shares, set up once per process (:func:`init_context`)."""

    kitchen: object  # the trials' kitchen (with the run's faults)
    perceiver: object
    prior: object  # MixtureBelief before any probe
    table: object  # the planners' table
    planners: dict  # strategy -> Planner
    max_steps: int
    no_act: str  # what a trial that never acts counts as ("undecided" or "failure")
    best_table: object  # the table that names each object's best actions
    clean: object  # the oracle's kitchen, without injected faults
    probe_damage: str  # the task's rule for a cut or split a probe already did


_CTX: TrialContext | None = None  # this process's context
#: The reason of a cut or split subgoal an earlier probe spoiled (``probe_damage="spoils"``).
SPOILED_REASON = "spoiled: an earlier probe left it in pieces"
#: The job "strategy" of an oracle row (not a planner name: those cannot start with "<").
ORACLE = "<oracle>"


def init_worker(*args) -> None:
    """A pool worker: Ctrl-C is the parent's to handle (one line, not a traceback per
    worker); then the same context as a serial run."""
    import signal
    import sys

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if "torch" in sys.modules:  # a latent perceiver: one thread per worker process, so
        # that N workers on N cores do not fight over them
        sys.modules["torch"].set_num_threads(1)
    init_context(*args)


def init_context(kitchen_seed, perceiver, prior, table, planners, max_steps, no_act,
                  faults=None, best_table=None, catalog=None, robot=None,
                  probe_damage="reaches"):
    global _CTX
    from beliefplan.sim import Kitchen

    # the run's food catalog reaches every worker (a user's categories are sampled there),
    # and the robot that recorded the training data senses the trials' probes
    kitchen = Kitchen(seed=kitchen_seed, faults=faults, catalog=catalog, robot=robot)
    # the oracle executes on undamaged copies in a kitchen without injected faults
    clean = (kitchen if faults is None or not faults.active
             else Kitchen(seed=kitchen_seed, catalog=catalog, robot=robot))
    _CTX = TrialContext(kitchen, perceiver, prior, table, planners, max_steps, no_act,
                        table if best_table is None else best_table, clean, probe_damage)


def close_context():
    global _CTX
    if _CTX is not None:
        _CTX.kitchen.close()
        if _CTX.clean is not _CTX.kitchen:
            _CTX.clean.close()
    _CTX = None


def trial_streams(seed: int, index: int, max_steps: int):
    """Per-step probe noise generators and the decision generator of one trial."""
    probe_ss, plan_ss = np.random.SeedSequence([seed, _TRIAL_STREAM, index]).spawn(2)
    return ([np.random.default_rng(s) for s in probe_ss.spawn(max_steps)],
            np.random.default_rng(plan_ss))


def run_job(job) -> TrialRecord | dict:
    strategy, trial, seed = job
    ctx = _CTX
    kitchen, prior, max_steps, best_table = ctx.kitchen, ctx.prior, ctx.max_steps, ctx.best_table
    if strategy == ORACLE:
        return oracle_row(ctx.clean, best_table, trial, seed)
    obj = kitchen.sample_object(trial.category, rng=np.random.default_rng(trial.object_seed))
    if trial.instance_id is not None:
        obj.instance_id = trial.instance_id
    extent = None
    if ctx.table.reads_extent or best_table.reads_extent:
        extent = trial_extent(kitchen, obj, seed, trial.index)
    best = best_task_actions(best_table.seeing(extent), trial.subgoal, obj.category,
                             obj.properties)
    probe_rngs, rng = trial_streams(seed, trial.index, max_steps)
    # the Agent's loop; the kitchen's probes are folded in as they come (out of the
    # training data or not: the published figures were made so)
    loop = DecisionLoop(ctx.perceiver, ctx.table, ctx.planners[strategy], prior,
                        trial.subgoal, max_steps, rng, out_of_distribution="use",
                        extent=extent)
    kinds, observations, beliefs = [], [], [BeliefSummary.of(prior)]
    outcome = None
    try:
        # None: the planner stops (no task action beats not acting) or the steps ran out
        while (action := loop.next_action()) is not None and loop.decision is None:
            step = len(loop.actions) - 1
            obs = loop.observe(kitchen.probe(obj, action, rng=probe_rngs[step]))
            kinds.append("info")
            observations.append(ObservationSummary.of(obs))
            beliefs.append(BeliefSummary.of(loop.belief))
        if loop.decision is not None:
            kinds.append("best" if action in best else "other")
            observations.append(None)
            beliefs.append(beliefs[-1])  # a task action does not change the belief
            outcome = kitchen.execute(obj, action)
    except SimulationError as exc:
        raise SimulationError(
            f"trial {trial.index} ({strategy}, {trial.category}, {trial.subgoal}): "
            f"{exc.message}", exc.action, exc.step) from exc
    actions = loop.actions
    if outcome is None:
        result = "failure" if ctx.no_act == "failure" else "undecided"
        probes = f"{len(actions)} probe" + ("" if len(actions) == 1 else "s")
        # fewer actions than steps and none of them a task action: the planner stopped
        reason = (f"stopped after {probes}: no task action expected to beat not acting"
                  if len(actions) < max_steps else f"no task action in {max_steps} steps")
        details = {}
    elif ctx.probe_damage == "spoils" and outcome.reason == BY_PROBE_REASON:
        # the task's rule: a probe that tore the object apart did not cut or split it
        result, reason, details = "failure", SPOILED_REASON, {}
    else:
        result = "success" if outcome.success else "failure"
        reason, details = str(outcome.reason), dict(outcome.details)
    return TrialRecord(strategy, trial.index, trial.category, trial.subgoal, trial.instance_id,
                       tuple(actions), tuple(kinds), result, reason, best, details,
                       tuple(observations), tuple(beliefs))


def trial_extent(kitchen, obj, seed: int | None, index: int) -> np.ndarray:
    """What the camera measures of trial ``index``'s object before its first probe.

    Drawn from a stream of its own under the run seed, so every strategy (and the oracle)
    sees the same measurement and no other stream moves; without a run seed, the
    noise-free extent.

    Returns
    -------
    numpy.ndarray, shape (3,)
        :func:`beliefplan.sim.vision.look`.
    """
    from beliefplan.sim.vision import look

    if seed is None:
        return look(obj, np.random.default_rng(0), 0.0)
    return look(obj, np.random.default_rng(np.random.SeedSequence(
        [seed, _VIEW_STREAM, index])), kitchen.robot.sensor_noise)


def run_job_line(job) -> tuple[TrialRecord | dict, bytes | None]:
    """:func:`run_job` and the record's ``trials.jsonl`` line, encoded in the worker (none
    for an oracle row: the run directory keeps it in the summary)."""
    from beliefplan.experiment.rundir import encode_record

    rec = run_job(job)
    return rec, (None if isinstance(rec, dict) else encode_record(rec))


def make_trials(spec, n: int, seed: int, test_instances) -> list[Trial]:
    base = spec.base_trials(test_instances)
    if not base:
        raise InvalidInputError(f"task {spec.name!r} has no trials (the data set holds no "
                                "test instances)")
    out = []
    for i in range(n):
        obj, subgoal = base[i % len(base)]
        fresh = int(np.random.SeedSequence([seed, _OBJECT_STREAM, i]).generate_state(1)[0])
        if isinstance(obj, HeldOutInstance):
            # the first pass meets the data set's own test instances; later passes new ones
            if i < len(base):
                out.append(Trial(i, obj.category, subgoal, obj.seed, obj.instance_id))
            else:
                out.append(Trial(i, obj.category, subgoal, fresh, None))
        else:
            out.append(Trial(i, obj, subgoal, fresh, None))
    return out



def oracle_row(kitchen, table, trial, seed: int | None = None) -> dict:
    """Every task action of a trial's subgoal, each on a fresh, unprobed copy of its object.

    Parameters
    ----------
    kitchen : Kitchen
        Without injected faults.
    table : RewardTable
        Defines the true category's best task actions.
    trial
        A runner trial (``index``, ``category``, ``subgoal``, ``object_seed``,
        ``instance_id``).
    seed : int, optional
        The run seed, recorded in the row when given.

    Returns
    -------
    dict
        ``{"trial", "category", "subgoal", "best", "works"}`` (and ``"seed"``): the best
        actions and those that succeed.
    """
    def fresh():
        obj = kitchen.sample_object(trial.category,
                                    rng=np.random.default_rng(trial.object_seed))
        if trial.instance_id is not None:
            obj.instance_id = trial.instance_id
        return obj

    obj = fresh()
    seen = (table.seeing(trial_extent(kitchen, obj, seed, trial.index))
            if table.reads_extent else table)
    best = best_task_actions(seen, trial.subgoal, obj.category, obj.properties)
    works = tuple(a for a in table.actions_for(trial.subgoal)
                  if kitchen.execute(fresh(), a).success)
    row = {"trial": trial.index, "category": trial.category, "subgoal": trial.subgoal,
           "best": best, "works": works}
    return row if seed is None else {"seed": int(seed), **row}
