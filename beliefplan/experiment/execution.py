"""Where trials run: local worker processes or Ray actors.

Every trial depends on ``(seed, i)`` alone (:mod:`beliefplan.experiment.trials`), so the
results do not depend on the backend, the number of workers or the order in which trials
complete.
"""

from __future__ import annotations

import multiprocessing as mp
import os

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.experiment.trials import close_context, init_context, init_worker

__all__ = ["EXECUTION_BACKENDS", "check_backend", "map_jobs"]

#: Where ``run_task``'s trials run (``executor=``; ``beliefplan run --executor``).
EXECUTION_BACKENDS = ("local", "ray")


def check_backend(backend) -> None:
    if backend not in EXECUTION_BACKENDS:
        raise UnknownNameError("execution backend", backend, EXECUTION_BACKENDS)
    if backend == "ray":
        import importlib.util

        if importlib.util.find_spec("ray") is None:
            raise InvalidInputError("executor 'ray' needs the ray package: "
                                    "pip install 'beliefplan[ray]'")


def map_jobs(fn, jobs, ctx_args, workers, backend, init=None):
    """Yield ``fn(job)`` for every job, in completion order, on the chosen backend.

    ``init`` is ``(init, close, worker_init)``: the per-process context's set-up from
    ``ctx_args``, its tear-down and a pool worker's set-up (default: the trials' own).
    """
    if not jobs:
        return
    init_context, close_context, init_worker = init or _TRIALS
    if backend == "ray":
        yield from _ray_map(fn, jobs, ctx_args, workers, init_context)
        return
    n_workers = (os.cpu_count() or 1) if workers is None else workers
    n_workers = max(1, min(n_workers, len(jobs)))
    if n_workers == 1:
        init_context(*ctx_args)
        try:
            for job in jobs:
                yield fn(job)
        finally:
            close_context()
        return
    # fork: the fitted models reach the workers without pickling; one kitchen each
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    with mp.get_context(method).Pool(n_workers, initializer=init_worker,
                                     initargs=ctx_args) as pool:
        # a trial costs 0.1-1 s against microseconds of messaging: one at a time balances
        # the load best; unordered, so a finished trial is written at once
        yield from pool.imap_unordered(fn, jobs)


_TRIALS = (init_context, close_context, init_worker)


class _TrialActor:
    """A Ray actor: one kitchen and the run's models, jobs one at a time."""

    def __init__(self, init, ctx_args):
        init(*ctx_args)

    def run(self, fn, job):
        return fn(job)


def _ray_map(fn, jobs, ctx_args, workers, init):
    import ray

    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    actors = []
    try:
        n = workers or int(ray.cluster_resources().get("CPU", 1))
        n = max(1, min(n, len(jobs)))
        actor_cls = ray.remote(num_cpus=1)(_TrialActor)
        ctx_ref = ray.put(ctx_args)
        actors = [actor_cls.remote(init, ctx_ref) for _ in range(n)]
        todo = iter(jobs)
        pending = {}
        for actor in actors:
            job = next(todo, None)
            if job is not None:
                pending[actor.run.remote(fn, job)] = actor
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            actor = pending.pop(ref)
            try:
                item = ray.get(ref)
            except ray.exceptions.RayTaskError as exc:
                cause = getattr(exc, "cause", None)
                if isinstance(cause, Exception):
                    raise cause from None
                raise
            job = next(todo, None)
            if job is not None:
                pending[actor.run.remote(fn, job)] = actor
            yield item
    finally:
        for actor in actors:
            ray.kill(actor)
        if started:
            ray.shutdown()
