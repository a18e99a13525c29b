"""One exception hierarchy for the whole package.

Every error a user can provoke is a :class:`BeliefplanError`; each subclass also
derives from the built-in exception a Python user would expect (``KeyError``,
``ValueError``, ...), so ``except ValueError`` keeps working. Warnings derive from
``UserWarning``.
"""

from __future__ import annotations

from collections.abc import Iterable


class BeliefplanError(Exception):
    """Base class of every error raised by beliefplan."""


class UnknownNameError(BeliefplanError, KeyError):
    """A name (action, category, feature set, channel, ...) is not registered.

    Parameters
    ----------
    kind : str
        What was looked up, e.g. ``"action"``.
    name : str
        The name that was given.
    known : iterable of str
        The names that would have been accepted.
    """

    def __init__(self, kind: str, name: object, known: Iterable[str]):
        self.kind = kind
        self.name = name
        self.known = tuple(known)
        super().__init__(f"unknown {kind} {name!r}; known: {', '.join(self.known)}")

    def __str__(self) -> str:  # KeyError would repr() the message
        return str(self.args[0])

    def __reduce__(self):  # rebuild from the constructor's arguments (e.g. across processes)
        return (type(self), (self.kind, self.name, self.known))


class MissingPluginError(UnknownNameError):
    """A planner or perceiver that a run recorded is neither built in nor installed.

    Parameters
    ----------
    kind : str
        ``"planner"`` or ``"perceiver"``.
    name : str
        The recorded name.
    group : str
        The entry-point group a package would declare it in (``"beliefplan.planners"``).
    known : iterable of str
        The names available now.
    source : str
        The file that recorded it (a run directory's ``config.json``).
    distribution, version : str, optional
        The distribution (and its version) the run recorded as its provider.
    hint : str
        What else makes the name known (appended to the message).
    """

    def __init__(self, kind: str, name: object, group: str, known: Iterable[str],
                 source: str, distribution: str | None = None, version: str | None = None,
                 hint: str = ""):
        super().__init__(kind, name, known)
        self.group, self.source, self.distribution, self.version = (group, source,
                                                                     distribution, version)
        self.hint = hint
        if distribution:
            pip = f"pip install '{distribution}{f'=={version}' if version else ''}'"
        else:
            pip = "pip install the package that declares it; the run did not record which"
        self.args = (f"{kind} {name!r} recorded in {source} is not registered: install the "
                     f"package that provides the {group!r} entry point {name!r} ({pip})"
                     f"{hint}; known: {', '.join(self.known)}",)

    def __reduce__(self):
        return (type(self), (self.kind, self.name, self.group, self.known, self.source,
                             self.distribution, self.version, self.hint))


class InvalidInputError(BeliefplanError, ValueError):
    """User input has the wrong shape, type, value or range."""


class ParameterRangeError(InvalidInputError):
    """A numeric parameter lies outside its safe range.

    Parameters
    ----------
    name : str
        The parameter's name.
    value : float
        The value that was given.
    low, high : float
        The closed safe range.
    context : str
        Where the parameter belongs, e.g. ``"action 'pierce'"``.
    """

    def __init__(self, name: str, value: float, low: float, high: float, context: str = ""):
        self.name, self.value, self.low, self.high = name, value, low, high
        self.context = context
        where = f" of {context}" if context else ""
        super().__init__(
            f"parameter {name!r}{where} is {value!r}; its safe range is [{low}, {high}]"
        )

    def __reduce__(self):
        return (type(self), (self.name, self.value, self.low, self.high, self.context))


class FileFieldError(InvalidInputError):
    """A data file (or dict) is malformed; names the file, line and dotted field.

    Subclasses set :attr:`kind` (e.g. ``"reward table"``), which starts the message.

    Parameters
    ----------
    source : str
        The file (or ``"<dict>"``) that was read.
    field : str or None
        Dotted path of the offending field, e.g. ``"actions.cut_saw.rewards"``.
    message : str
        What was expected and what came.
    line : int, optional
        Line number, for JSON syntax errors.
    """

    kind = "file"

    def __init__(self, source: str, field: str | None, message: str, line: int | None = None):
        self.source, self.field, self.message, self.line = source, field, message, line
        where = str(source)
        if line is not None:
            where += f", line {line}"
        if field is not None:
            where += f", field {field!r}"
        super().__init__(f"{self.kind} {where}: {message}")

    def __reduce__(self):
        return (type(self), (self.source, self.field, self.message, self.line))


class RecordingFileError(FileFieldError):
    """A lab's recordings folder (:func:`beliefplan.io.load_recordings`) is malformed."""

    kind = "recordings file"


class RecordingError(InvalidInputError):
    """A haptic recording is malformed (names the channel where one is at fault)."""


class KitchenClosedError(InvalidInputError):
    """The simulated kitchen was used after ``close()``.

    A ``ValueError``, as Python's operations on a closed file are; not a
    :class:`SimulationError`, which callers catch to count a failed probe and go on.
    """


class NotFittedError(BeliefplanError, AttributeError):
    """A model was used before ``fit``."""


class SimulationError(BeliefplanError, RuntimeError):
    """The physics went wrong: a tool tunnelled, a state exploded, IK failed.

    Parameters
    ----------
    message : str
        What went wrong.
    action : str, optional
        The action that was running.
    step : int, optional
        The physics step at which it was detected.
    """

    def __init__(self, message: str, action: str | None = None, step: int | None = None):
        self.action, self.step = action, step
        where = []
        if action is not None:
            where.append(f"action {action!r}")
        if step is not None:
            where.append(f"step {step}")
        prefix = f"{' at '.join(where)}: " if where else ""
        self.message = message
        super().__init__(prefix + message)

    def __reduce__(self):
        return (type(self), (self.message, self.action, self.step))


class CacheError(BeliefplanError, OSError):
    """A cached artefact could not be read or written."""


class CheckpointError(BeliefplanError, ValueError):
    """A saved model does not match the model it is loaded into (or is not one)."""


class OutOfDistributionWarning(UserWarning):
    """An input lies far outside what a model was trained on; its output is a guess.

    Filter it like any warning, e.g.
    ``warnings.simplefilter("ignore", OutOfDistributionWarning)``.
    """
