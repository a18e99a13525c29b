"""Outcome models read at the instance: task rewards from an object's own properties.

A learned table (:mod:`beliefplan.rewards.learned`) evaluates each task action's outcome
model at the category prototypes and interpolates between them, so every bread gets the
bread's reward, however stale this loaf is. :class:`InstanceOutcomes` keeps the models
themselves (scikit-learn's ``GaussianProcessClassifier``, as the learned table fits them)
and a table that carries them (``RewardTable(outcomes=...)``, ``learn-rewards
--instance``) rewards a task action at a belief sample ``y`` with ``2 p(y) - 1``, its
predicted success probability there. With a perceiver trained on each instance's own
properties (``perception={"labels": "instance"}``) the belief's samples sit near the
instance, not its category, so the planners see the ripeness that decides an outcome.

Models fitted with ``extent`` also read what the robot's camera measured of the object
(:func:`beliefplan.sim.vision.look`: its widths and height), which no property holds and
which decides whether a grasp fits: :meth:`InstanceOutcomes.seeing` fixes one object's
extent, and a table carrying the result (:meth:`~beliefplan.rewards.RewardTable.seeing`)
rewards that object's task actions as the models predict for its size.

The models travel as their training data and fitted kernel hyperparameters (the table's
``instance_outcomes`` section): rebuilding one refits the Laplace approximation with the
kernel fixed (no optimizer), which is deterministic and takes milliseconds.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping

import numpy as np

from beliefplan.errors import InvalidInputError

__all__ = ["InstanceOutcomes", "SeenOutcomes"]

#: The largest extent accepted, m (a food on a cutting board; catches millimetres).
MAX_EXTENT_M = 2.0
#: The kernel's bounds and start, as :func:`beliefplan.rewards.learned.outcome_probabilities`.
_CONSTANT_BOUNDS = (1e-2, 1e2)
_SCALE_BOUNDS = (0.03, 10.0)
_SCALE_START = 0.3


def _kernel(d: int, constant: float = 1.0, scales=None, fixed: bool = False):
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel

    scales = np.full(d, _SCALE_START) if scales is None else np.asarray(scales, float)
    if fixed:
        return ConstantKernel(constant, "fixed") * RBF(scales, "fixed")
    return ConstantKernel(constant, _CONSTANT_BOUNDS) * RBF(scales, _SCALE_BOUNDS)


class InstanceOutcomes:
    """Each task action's success probability over (normalized) property space.

    Parameters
    ----------
    X : array_like, shape (n, d)
        Normalized true properties ``(y - low) / (high - low)`` of the instances the
        actions were executed on.
    success : mapping of str to array_like of bool, shape (n,)
        Per task action, whether it succeeded on each instance.
    kernels : mapping, optional
        Per action ``{"constant": c, "length_scales": [d numbers]}``, the fitted kernel of
        an earlier fit (:meth:`to_dict`): refitted with it fixed. Absent: fitted by maximum
        marginal likelihood (two optimizer restarts, seeded by ``random_state``). An action
        that always (or never) succeeded has no kernel: its probability is its
        Laplace-smoothed rate everywhere.
    random_state : int
    extent : array_like, shape (n, c), optional
        What the camera measured of each instance (:func:`beliefplan.sim.vision.look`, m):
        the models then read it beside the properties, scaled to [0, 1] over its training
        range, and every kernel has ``d + c`` length scales. None (default): properties
        only.

    Attributes
    ----------
    actions : tuple of str
    kernels : dict
        As the parameter, after the fit.
    extent : numpy.ndarray of shape (n, c), or None
    """

    def __init__(self, X, success: Mapping, kernels: Mapping | None = None,
                 random_state: int = 0, extent=None):
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessClassifier

        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[0] == 0 or not np.all(np.isfinite(X)):
            raise InvalidInputError(f"instance outcomes: X must be a finite (n, d) array with "
                                    f"n >= 1; got shape {X.shape}")
        if not isinstance(success, Mapping) or not success:
            raise InvalidInputError("instance outcomes: success must map task actions to "
                                    "their outcomes")
        self.X = X
        self.extent = None
        Z = X
        if extent is not None:
            try:
                extent = np.asarray(extent, dtype=float)
            except (TypeError, ValueError):
                raise InvalidInputError("instance outcomes: extent must be an (n, c) array "
                                        "of lengths in metres") from None
            if (extent.ndim != 2 or extent.shape[0] != len(X) or extent.shape[1] == 0
                    or not np.all(np.isfinite(extent))):
                raise InvalidInputError(f"instance outcomes: extent must be a finite (n, c) "
                                        f"array with n = {len(X)} (one row per instance); "
                                        f"got shape {extent.shape}")
            self.extent = extent
            self._low = extent.min(axis=0)
            self._span = np.maximum(extent.max(axis=0) - self._low, 1e-6)
            Z = np.hstack([X, self._scale(extent)])
        self.actions = tuple(str(a) for a in success)
        self.success = {}
        self.kernels = {}
        self._models = {}
        self._rates = {}
        given = {} if kernels is None else dict(kernels)
        for a in self.actions:
            y = np.asarray(success[a])
            if y.shape != (len(X),) or y.dtype != bool:
                raise InvalidInputError(f"instance outcomes: success[{a!r}] must be {len(X)} "
                                        f"booleans, one per instance; got {y.dtype} {y.shape}")
            self.success[a] = y
            if y.all() or not y.any():  # one class: Laplace's rule of succession
                self._rates[a] = (y.sum() + 1.0) / (len(y) + 2.0)
                continue
            spec = given.get(a)
            if spec is None:
                gpc = GaussianProcessClassifier(_kernel(Z.shape[1]), n_restarts_optimizer=2,
                                                random_state=random_state)
            else:
                gpc = GaussianProcessClassifier(
                    _kernel(Z.shape[1], spec["constant"], spec["length_scales"], fixed=True),
                    optimizer=None)
            with warnings.catch_warnings():
                # a length scale at its bound means "this property does not matter here"
                warnings.simplefilter("ignore", ConvergenceWarning)
                gpc.fit(Z, y)
            self._models[a] = gpc
            k = gpc.kernel_
            self.kernels[a] = {"constant": float(k.k1.constant_value),
                               "length_scales": [float(v) for v in
                                                 np.atleast_1d(k.k2.length_scale)]}

    @property
    def dim(self) -> int:
        """The property space's dimension d (the extent is not part of it)."""
        return self.X.shape[1]

    @property
    def reads_extent(self) -> bool:
        """Whether the models need an object's measured extent (:meth:`seeing`)."""
        return self.extent is not None

    def _scale(self, extent) -> np.ndarray:
        return (np.asarray(extent, dtype=float) - self._low) / self._span

    def seeing(self, extent) -> SeenOutcomes:
        """The models read at one object's measured extent.

        Parameters
        ----------
        extent : array_like, shape (c,)
            As :func:`beliefplan.sim.vision.look` returns it, m.

        Raises
        ------
        InvalidInputError
            For models fitted without an extent, or an extent of another shape or not
            finite.
        """
        if self.extent is None:
            raise InvalidInputError("instance outcomes: these models were fitted without an "
                                    "extent; they read the properties only")
        c = self.extent.shape[1]
        try:
            e = np.asarray(extent, dtype=float)
        except (TypeError, ValueError):
            e = None
        if e is None or e.shape != (c,) or not np.all(np.isfinite(e)) or np.any(e <= 0) \
                or np.any(e > MAX_EXTENT_M):
            raise InvalidInputError(f"instance outcomes: the object's extent must be {c} "
                                    f"lengths in metres, in (0, {MAX_EXTENT_M:g}]; got "
                                    f"{extent!r}")
        return SeenOutcomes(self, e)

    def probabilities(self, u, extent=None) -> np.ndarray:
        """Success probabilities of every action at normalized points.

        Parameters
        ----------
        u : numpy.ndarray, shape (m, d)
        extent : numpy.ndarray, shape (c,), optional
            The object's measured extent: required by models fitted with one, ignored
            otherwise.

        Returns
        -------
        numpy.ndarray, shape (m, len(actions))

        Raises
        ------
        InvalidInputError
            For models that read an extent, called without one.
        """
        u = np.asarray(u, dtype=float)
        if self.extent is not None:
            if extent is None:
                raise InvalidInputError(
                    "instance outcomes: these models read the object's measured extent; "
                    "read them through table.seeing(look(obj, rng))")
            u = np.hstack([u, np.broadcast_to(self._scale(extent), (len(u), len(extent)))])
        out = np.empty((len(u), len(self.actions)))
        for j, a in enumerate(self.actions):
            gpc = self._models.get(a)
            if gpc is None:
                out[:, j] = self._rates[a]
            else:
                out[:, j] = gpc.predict_proba(u)[:, list(gpc.classes_).index(True)]
        return out

    def columns(self, table) -> tuple[int, ...]:
        """The rows of ``table.actions`` these models replace, checked against ``table``.

        Raises
        ------
        InvalidInputError
            For models over another dimension, or of an action that is not one of the
            table's task actions.
        """
        if self.dim != table.properties.dim:
            raise InvalidInputError(f"reward table {table.label}: the outcome models are over "
                                    f"d = {self.dim} properties, the table over "
                                    f"d = {table.properties.dim}")
        cols = []
        for a in self.actions:
            if a not in table.task_actions:
                raise InvalidInputError(f"reward table {table.label}: outcome model of {a!r}, "
                                        f"which is not one of its task actions "
                                        f"({', '.join(table.task_actions)})")
            cols.append(table.action_index(a))
        return tuple(cols)

    def to_dict(self) -> dict:
        """Plain JSON: ``{"X", "success", "kernels"}`` and, for models that read one,
        ``"extent"`` (round-trips through :meth:`from_dict`)."""
        out = {"X": self.X.tolist(),
               "success": {a: self.success[a].tolist() for a in self.actions},
               "kernels": {a: dict(self.kernels[a]) for a in self.actions
                           if a in self.kernels}}
        if self.extent is not None:
            out["extent"] = self.extent.tolist()
        return out

    @classmethod
    def from_dict(cls, data, where: str = "instance_outcomes") -> InstanceOutcomes:
        """Rebuild from :meth:`to_dict`'s structure, naming ``where`` in errors.

        Raises
        ------
        InvalidInputError
            For a missing or malformed field, named by its dotted path.
        """
        def fail(field, why):
            raise InvalidInputError(f"{where}.{field}: {why}")

        if not isinstance(data, Mapping):
            raise InvalidInputError(f"{where}: expected an object, got {json.dumps(data)[:60]}")
        for key in data:
            if (key not in ("X", "success", "kernels", "extent")
                    and not str(key).startswith("_")):
                fail(key, "unknown key; expected X, success, kernels and extent")
        for key in ("X", "success"):
            if key not in data:
                fail(key, "missing")
        try:
            X = np.array(data["X"], dtype=float)
        except (TypeError, ValueError):
            fail("X", "expected a list of equal-length lists of numbers")
        if X.ndim != 2 or not np.all(np.isfinite(X)):
            fail("X", f"expected a list of equal-length lists of finite numbers; got an array "
                      f"of shape {X.shape}")
        extent = None
        if "extent" in data:
            try:
                extent = np.array(data["extent"], dtype=float)
            except (TypeError, ValueError):
                fail("extent", "expected a list of equal-length lists of numbers")
            if (extent.ndim != 2 or len(extent) != len(X) or extent.shape[1] == 0
                    or not np.all(np.isfinite(extent))):
                fail("extent", f"expected {len(X)} equal-length lists of finite numbers (one "
                               f"per row of X); got an array of shape {extent.shape}")
        n_scales = X.shape[1] + (0 if extent is None else extent.shape[1])
        succ = data["success"]
        if not isinstance(succ, Mapping) or not succ:
            fail("success", "expected an object mapping task actions to lists of booleans")
        outcomes = {}
        for a, v in succ.items():
            if not isinstance(v, list) or len(v) != len(X) or not all(
                    isinstance(b, bool) for b in v):
                fail(f"success.{a}", f"expected {len(X)} booleans (one per row of X)")
            outcomes[a] = np.array(v, dtype=bool)
        kernels = data.get("kernels", {})
        if not isinstance(kernels, Mapping):
            fail("kernels", "expected an object")
        for a, spec in kernels.items():
            if a not in outcomes:
                fail(f"kernels.{a}", "an action without outcomes")
            if (not isinstance(spec, Mapping) or set(spec) != {"constant", "length_scales"}
                    or not isinstance(spec["length_scales"], list)
                    or len(spec["length_scales"]) != n_scales):
                fail(f"kernels.{a}", f"expected {{\"constant\": c, \"length_scales\": "
                                     f"[{n_scales} numbers]}}")
            values = [spec["constant"], *spec["length_scales"]]
            if not all(isinstance(v, int | float) and not isinstance(v, bool)
                       and np.isfinite(v) and v > 0 for v in values):
                fail(f"kernels.{a}", "expected positive finite numbers")
        missing = [a for a, y in outcomes.items()
                   if y.any() and not y.all() and a not in kernels]
        if missing:
            fail("kernels", f"missing the fitted kernel of {', '.join(missing)}")
        return cls(X, outcomes, kernels, extent=extent)


class SeenOutcomes:
    """:class:`InstanceOutcomes` read at one object's measured extent
    (:meth:`InstanceOutcomes.seeing`): the same actions, dimension and columns, and
    :meth:`probabilities` over the properties alone."""

    def __init__(self, models: InstanceOutcomes, extent: np.ndarray):
        self.models, self.seen_extent = models, extent
        self.actions = models.actions

    @property
    def dim(self) -> int:
        return self.models.dim

    reads_extent = False  # already read: the table needs nothing more

    def probabilities(self, u) -> np.ndarray:
        """As :meth:`InstanceOutcomes.probabilities` at this object's extent."""
        return self.models.probabilities(u, self.seen_extent)

    def columns(self, table) -> tuple[int, ...]:
        return self.models.columns(table)

    def to_dict(self) -> dict:
        """The models' (the extent of one object is not part of a table's file; a pickled
        table keeps it)."""
        return self.models.to_dict()
