"""Several environments behind each worker process: a vector env for fast (bank-mode) steps.

Gymnasium's :class:`~gymnasium.vector.AsyncVectorEnv` runs one environment per process and
pays one round trip per environment and step (the action and the info pickled, a pipe
wake-up each way). On a 2-core machine that round trip costs about as long as a bank-mode
step itself, so two such workers step no faster than one environment in one process
(``benchmarks/bench_env.py``). Neither Gymnasium nor Stable-Baselines3 puts several
environments behind one worker, so this module does, with Gymnasium's own parts: each worker
holds a :class:`~gymnasium.vector.SyncVectorEnv` of its share of the environments and
answers one message per vector step, so the round trip is paid once for all of them.

Given the same environment functions and seeds, :class:`BatchedAsyncVectorEnv` returns what a
:class:`~gymnasium.vector.SyncVectorEnv` over them returns, bit for bit: observations,
rewards, flags and infos, with the same next-step autoreset::

    from beliefplan.envs import BatchedAsyncVectorEnv

    vec = BatchedAsyncVectorEnv([make] * 16, workers=2)   # 8 environments per worker
    obs, infos = vec.reset(seed=0)
    obs, rewards, terminated, truncated, infos = vec.step(actions)
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence

import numpy as np

from beliefplan.validation import InvalidInputError, check_scalar

__all__ = ["BatchedAsyncVectorEnv"]


def _worker(pipe, parent_pipe, env_fns) -> None:
    """Serve one :class:`~gymnasium.vector.SyncVectorEnv` of ``env_fns`` over ``pipe``."""
    from gymnasium.vector import SyncVectorEnv
    from gymnasium.vector.utils import concatenate, create_empty_array

    parent_pipe.close()
    try:
        vec = SyncVectorEnv(env_fns, copy=False)  # the pipe copies what it sends
    except Exception as exc:  # sent back to be raised where the vector was built
        pipe.send(("error", _picklable(exc)))
        pipe.close()
        return
    space = vec.single_action_space
    pipe.send(("ok", (vec.single_observation_space, space, vec.metadata)))
    while True:
        try:
            cmd, arg = pipe.recv()
        except (EOFError, KeyboardInterrupt):  # the parent went away
            break
        try:
            if cmd == "step":
                out = vec.step(concatenate(space, arg, create_empty_array(space, len(arg))))
            elif cmd == "reset":
                out = vec.reset(**arg)
            elif cmd == "call":
                name, args, kwargs = arg
                out = vec.call(name, *args, **kwargs)
            else:  # "close"
                vec.close()
                pipe.send(("ok", None))
                break
            pipe.send(("ok", out))
        except Exception as exc:
            pipe.send(("error", _picklable(exc)))
    pipe.close()


def _picklable(exc: BaseException) -> BaseException:
    """``exc`` itself where it pickles, else a RuntimeError with its type and message."""
    import pickle

    try:
        pickle.dumps(exc)
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


def _merge_infos(parts: Sequence[dict], sizes: Sequence[int]) -> dict:
    """One vector info dict from the workers' (Gymnasium's layout: a value array per key and
    a boolean ``_key`` mask of the environments that set it), in environment order."""
    keys = list(dict.fromkeys(k for p in parts for k in p))
    out: dict = {}
    for key in keys:
        if key.startswith("_") and key[1:] in keys:
            continue  # a mask: built with its key
        if any(isinstance(p.get(key), dict) for p in parts):
            out[key] = _merge_infos([p.get(key, {}) for p in parts], sizes)
        else:
            like = next(p[key] for p in parts if key in p)
            out[key] = np.concatenate([
                p[key] if key in p else _unset((n, *like.shape[1:]), like.dtype)
                for p, n in zip(parts, sizes, strict=True)])
        if f"_{key}" in keys:
            out[f"_{key}"] = np.concatenate([
                p[f"_{key}"] if f"_{key}" in p else np.zeros(n, dtype=bool)
                for p, n in zip(parts, sizes, strict=True)])
    return out


def _unset(shape: tuple, dtype) -> np.ndarray:
    """The values (``shape[0]`` environments) of a key no environment of a worker set
    (Gymnasium's fill)."""
    return np.full(shape, None, dtype=object) if dtype.kind == "O" else np.zeros(shape, dtype)


def _vector_env_base():
    from gymnasium.vector import VectorEnv

    return VectorEnv


class BatchedAsyncVectorEnv(_vector_env_base()):
    """A vector environment that steps its environments in ``workers`` processes, several per
    process.

    Parameters
    ----------
    env_fns : sequence of callable
        One function per environment, each returning a :class:`gymnasium.Env` (with a
        ``spawn`` or ``forkserver`` context they must pickle). All must share their spaces.
    workers : int, default 2
        Worker processes, 1 to ``len(env_fns)``; the environments are split among them in
        order, as evenly as can be (``numpy.array_split``).
    context : str, optional
        The :mod:`multiprocessing` start method (``"fork"``, ``"spawn"``, ``"forkserver"``);
        the platform's default when omitted.

    Attributes
    ----------
    num_envs : int
        The environments.
    chunks : list of ndarray of int
        The environments each worker steps.

    Raises
    ------
    InvalidInputError
        ``env_fns`` is empty or ``workers`` is not an integer in ``[1, len(env_fns)]``.

    Notes
    -----
    The infos follow Gymnasium's vector layout; an exception in a worker is raised in the
    caller with a note naming the worker and its environments. Only the next-step autoreset
    (Gymnasium's default) is supported.
    """

    def __init__(self, env_fns: Sequence[Callable], workers: int = 2,
                 context: str | None = None):
        from gymnasium.vector import AutoresetMode
        from gymnasium.vector.utils import batch_space

        env_fns = list(env_fns)
        if not env_fns:
            raise InvalidInputError("env_fns must hold at least one environment function")
        self.num_envs = len(env_fns)
        workers = check_scalar(workers, "workers", low=1, high=self.num_envs)
        self.chunks = np.array_split(np.arange(self.num_envs), workers)
        self._sizes = [len(c) for c in self.chunks]
        self.closed = False
        self._pipes, self._procs = [], []
        ctx = multiprocessing.get_context(context)
        for chunk in self.chunks:
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_worker, daemon=True,
                               args=(child, parent, [env_fns[i] for i in chunk]))
            proc.start()
            child.close()
            self._pipes.append(parent)
            self._procs.append(proc)
        try:
            spaces = self._gather()
        except Exception:
            self.close()
            raise
        self.single_observation_space, self.single_action_space, meta = spaces[0]
        for w, (obs_space, act_space, _) in enumerate(spaces[1:], 1):
            if obs_space != self.single_observation_space or act_space != self.single_action_space:
                self.close()
                raise InvalidInputError(
                    f"the environments of worker {w} have other spaces than worker 0's "
                    f"(observation {obs_space} vs {self.single_observation_space}, action "
                    f"{act_space} vs {self.single_action_space})")
        # one batched space per worker's share, built once (batch_space deep-copies)
        self._chunk_spaces = {n: batch_space(self.single_observation_space, n)
                              for n in set(self._sizes)}
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {**meta, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self.render_mode = None

    def _gather(self) -> list:
        """Every worker's answer, in order; the first error raised once all have answered
        (so no answer is left in a pipe)."""
        answers, error = [], None
        for w, pipe in enumerate(self._pipes):
            try:
                status, value = pipe.recv()
            except EOFError:
                status, value = "error", RuntimeError(
                    f"worker {w} exited (exit code {self._procs[w].exitcode})")
            if status == "error" and error is None:
                chunk = self.chunks[w]
                value.add_note(f"in BatchedAsyncVectorEnv worker {w} "
                               f"(environments {chunk[0]}-{chunk[-1]})")
                error = value
            answers.append(value)
        if error is not None:
            raise error
        return answers

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict | None = None):
        """Reset every environment; an int ``seed`` seeds environment ``i`` with
        ``seed + i`` (as Gymnasium's vector envs do), a sequence gives one per environment.

        Returns
        -------
        observations : ndarray, shape (num_envs, ...)
        infos : dict
        """
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise InvalidInputError(f"seed must give one seed per environment: expected "
                                        f"{self.num_envs}, got {len(seeds)}")
        for pipe, chunk in zip(self._pipes, self.chunks, strict=True):
            pipe.send(("reset", {"seed": [seeds[i] for i in chunk], "options": options}))
        parts = self._gather()
        return (self._observations([p[0] for p in parts]),
                _merge_infos([p[1] for p in parts], self._sizes))

    def step(self, actions):
        """Step every environment with its action (``actions``: the batched action space's).

        Returns
        -------
        observations : ndarray, shape (num_envs, ...)
        rewards : ndarray of float, shape (num_envs,)
        terminations, truncations : ndarray of bool, shape (num_envs,)
        infos : dict
        """
        from gymnasium.vector.utils import iterate

        acts = list(iterate(self.action_space, actions))
        if len(acts) != self.num_envs:
            raise InvalidInputError(f"actions must give one action per environment: expected "
                                    f"{self.num_envs}, got {len(acts)}")
        for pipe, chunk in zip(self._pipes, self.chunks, strict=True):
            pipe.send(("step", [acts[i] for i in chunk]))
        parts = self._gather()
        return (self._observations([p[0] for p in parts]),
                np.concatenate([p[1] for p in parts]),
                np.concatenate([p[2] for p in parts]),
                np.concatenate([p[3] for p in parts]),
                _merge_infos([p[4] for p in parts], self._sizes))

    def call(self, name: str, *args, **kwargs) -> tuple:
        """Call (or read) ``name`` on every environment; the results in environment order."""
        for pipe in self._pipes:
            pipe.send(("call", (name, args, kwargs)))
        return tuple(x for part in self._gather() for x in part)

    def get_attr(self, name: str) -> tuple:
        """Every environment's attribute ``name``, in environment order."""
        return self.call(name)

    def _observations(self, parts):
        from gymnasium.vector.utils import concatenate, create_empty_array, iterate

        if all(isinstance(p, np.ndarray) for p in parts):  # a Box: the rows in order
            return np.concatenate(parts)
        items = [x for part, n in zip(parts, self._sizes, strict=True)
                 for x in iterate(self._chunk_spaces[n], part)]
        return concatenate(self.single_observation_space, items,
                           create_empty_array(self.single_observation_space, self.num_envs))

    def close_extras(self, **kwargs) -> None:
        """Close every worker's environments and end the workers."""
        for pipe, proc in zip(self._pipes, self._procs, strict=True):
            if proc.is_alive():
                try:
                    pipe.send(("close", None))
                    pipe.recv()
                except (BrokenPipeError, EOFError, OSError):
                    pass
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
            pipe.close()
        self._pipes, self._procs = [], []
