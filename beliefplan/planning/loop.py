"""The decision loop of one object: ask the planner, probe, fold the probe into the belief,
until a task action (or nothing) comes back.

:class:`DecisionLoop` is the one loop the package runs: the runner's trials drive it with
the kitchen's probes (:func:`beliefplan.experiment.trials.run_job`), and
:class:`beliefplan.Agent` (which builds it from names and checks every input) drives it with
a robot of the caller's own.
"""

from __future__ import annotations

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.perception.base import Observation, fold, integrate
from beliefplan.planning.base import expected_rewards
from beliefplan.recording import HapticRecording

__all__ = ["EXPECTED_REWARD_SAMPLES", "OUT_OF_DISTRIBUTION", "DecisionLoop",
           "is_out_of_distribution"]

#: Belief samples behind :meth:`DecisionLoop.expected_rewards` (its own generator: asking
#: never moves the decisions' random stream).
EXPECTED_REWARD_SAMPLES = 2000
#: What :class:`DecisionLoop` may do with a probe flagged far outside the training data.
OUT_OF_DISTRIBUTION = ("skip", "use")


class DecisionLoop:
    """One object's decisions, probe by probe, from parts already built and checked.

    Parameters
    ----------
    perceiver : Perceiver
        Fitted.
    table : RewardTable
        The planner's table (its info actions the perceiver observes).
    planner : Planner or None
        Built on ``table``; reset here. None: the caller chooses every action (a learning
        agent in :mod:`beliefplan.envs`) and only :meth:`observe` is used.
    prior : MixtureBelief
        The belief before any probe.
    subgoal : str
        One of the table's subgoals.
    max_steps : int
        Actions allowed (probes and the task action).
    rng : numpy.random.Generator
        The planner's random stream.
    out_of_distribution : {"skip", "use"}
        A probe flagged ``meta["out_of_distribution"]``: kept out of the belief and of the
        history the planner is told (``"skip"``), or folded in like any other (``"use"``).
    extent : array_like, shape (c,), optional
        What the camera measured of the object before any probe
        (:func:`beliefplan.sim.vision.look`): required by a table whose outcome models read
        it (:attr:`RewardTable.reads_extent`), which the loop and its planner then read at
        this object's extent; ignored otherwise.

    Attributes
    ----------
    belief : MixtureBelief
    history : list of (str, Observation)
        Every probe observed (skipped ones included).
    skipped : list of int
        Indices into ``history`` of the probes kept out of the belief.
    actions : list of str
        Every action returned so far (probes and the task action).
    decision : str or None
        The task action, once there is one.
    """

    def __init__(self, perceiver, table, planner, prior, subgoal: str, max_steps: int, rng,
                 out_of_distribution: str = "skip", extent=None):
        if out_of_distribution not in OUT_OF_DISTRIBUTION:
            raise UnknownNameError("out_of_distribution", out_of_distribution,
                                   OUT_OF_DISTRIBUTION)
        if getattr(table, "reads_extent", False):
            if extent is None:
                raise InvalidInputError(
                    f"reward table {table.name!r} reads the object's measured extent: pass "
                    "extent= (look(obj, rng), or your camera's widths and height in m)")
            table = table.seeing(extent)
            # the planner's own table (it may hide columns the loop's shows) at the same look
            if planner is not None and hasattr(planner, "seeing"):
                planner = planner.seeing(planner.table.seeing(extent))
        self.perceiver, self.table, self.planner = perceiver, table, planner
        self.prior, self.subgoal, self.max_steps, self.rng = prior, subgoal, max_steps, rng
        self.out_of_distribution = out_of_distribution
        if planner is not None:
            planner.reset()
        self.belief = prior
        self.history: list[tuple[str, Observation]] = []
        self.skipped: list[int] = []
        self.actions: list[str] = []
        self.decision: str | None = None
        self._pending: str | None = None  # a probe asked for and not yet observed
        self._stopped = False
        self._last: Observation | None = None

    # -- the loop -----------------------------------------------------------------------

    @property
    def info_actions(self) -> tuple[str, ...]:
        """The probes this agent may ask for."""
        return tuple(self.table.info_actions)

    @property
    def done(self) -> bool:
        """Whether no further action will come (a task action chosen, the planner stopped,
        or the steps used up)."""
        return (self.decision is not None or self._stopped
                or (self._pending is None and len(self.actions) >= self.max_steps))

    def next_action(self) -> str | None:
        """The next action: a probe to perform and :meth:`observe`, or the task action.

        Returns
        -------
        str or None
            An info action (probe the object with it, then call :meth:`observe`), a task
            action (the decision: execute it; every later call returns it again), or None:
            the planner stops (no task action beats not acting) or the steps are used up.
            Asked again before the probe is observed, the same probe comes back.
        """
        if self.planner is None:
            raise InvalidInputError("this loop has no planner: its caller chooses the actions")
        if self.decision is not None:
            return self.decision
        if self._pending is not None:
            return self._pending
        if self.done:
            return None
        # a skipped probe told the belief nothing, so it does not use up the planner's
        # probes of that action (it still counts as a step)
        told = [h for i, h in enumerate(self.history) if i not in self.skipped]
        action = self.planner.choose(self.belief, self.subgoal, self.rng, told)
        if action is None:
            self._stopped = True
            return None
        self.actions.append(action)
        if self.table.kinds[self.table.action_index(action)] == "info":
            self._pending = action
        else:
            self.decision = action
        return action

    def observe(self, recording: HapticRecording) -> Observation:
        """Fold one probe's recording into the belief.

        Parameters
        ----------
        recording : HapticRecording
            From any source; its ``action`` must be one the perceiver was fitted on. It is
            normally the probe :meth:`next_action` asked for; another probe is taken as it
            comes (and counts as a step).

        Returns
        -------
        Observation
            The perceiver's observation. One flagged ``meta["out_of_distribution"]`` is left
            out of the belief under ``out_of_distribution="skip"`` (its index goes to
            ``skipped``).

        Raises
        ------
        InvalidInputError
            After the decision, or for something that is not a recording.
        UnknownNameError
            For an action the perceiver was not fitted on.
        """
        if self.decision is not None:
            raise InvalidInputError(f"the agent has decided ({self.decision!r}); start a new "
                                    "one for the next object")
        if not isinstance(recording, HapticRecording):
            raise InvalidInputError(f"observe takes a HapticRecording; got "
                                    f"{type(recording).__name__}")
        if recording.action not in self.perceiver.actions_:
            raise UnknownNameError("probe action of the perceiver", recording.action,
                                   self.perceiver.actions_)
        obs, belief = integrate(self.perceiver, recording, self.belief, self.prior,
                                self._last)
        return self._fold(obs, belief)

    def take(self, obs: Observation) -> Observation:
        """Fold an observation the perceiver already made (a banked probe's) into the belief.

        As :meth:`observe` of the recording it was perceived from, without perceiving it
        again: the observation of a plain perceiver is one more piece of evidence; a
        sequential perceiver's, which already holds the object's earlier probes, updates
        the prior.

        Parameters
        ----------
        obs : Observation
            Of an action the perceiver was fitted on.

        Returns
        -------
        Observation
            ``obs``.

        Raises
        ------
        InvalidInputError, UnknownNameError
            As :meth:`observe`.
        """
        if self.decision is not None:
            raise InvalidInputError(f"the agent has decided ({self.decision!r}); start a new "
                                    "one for the next object")
        if not isinstance(obs, Observation):
            raise InvalidInputError(f"take takes an Observation; got {type(obs).__name__}")
        if obs.action not in self.perceiver.actions_:
            raise UnknownNameError("probe action of the perceiver", obs.action,
                                   self.perceiver.actions_)
        return self._fold(obs, fold(self.perceiver, obs, self.belief, self.prior))

    def _fold(self, obs: Observation, belief) -> Observation:
        if self._pending is None:
            self.actions.append(obs.action)  # a probe the agent did not ask for
        self._pending = None
        if self.out_of_distribution == "skip" and is_out_of_distribution(obs):
            # an extrapolated estimate is as tight as any other, so folding it in would
            # make the belief confident about an object the perceiver never saw the like of
            self.skipped.append(len(self.history))
        else:
            self.belief, self._last = belief, obs
        self.history.append((obs.action, obs))
        return obs

    # -- what it knows ------------------------------------------------------------------

    def expected_rewards(self, n_samples: int = EXPECTED_REWARD_SAMPLES, seed: int = 0) -> dict:
        """Each allowed action's expected reward under the current belief.

        Drawn from a generator of its own (``seed``), so asking never changes a decision.

        Returns
        -------
        dict of str to float
            In the table's action order.
        """
        samples = self.belief.sample(n_samples, np.random.default_rng(seed))
        values = expected_rewards(self.table, samples)
        return {self.table.actions[j]: float(values[j])
                for j in self.planner.allowed_indices(self.subgoal)}


def is_out_of_distribution(obs: Observation) -> bool:
    """Whether the perceiver flagged the observation as far outside its training data."""
    return bool((obs.meta or {}).get("out_of_distribution", False))
