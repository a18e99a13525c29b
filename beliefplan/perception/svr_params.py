"""The parameters of :class:`~beliefplan.perception.svr.SVRPerceiver`: their checks and
what each action tries.

The kernels, the default grids, and per action the kernels, feature families and feature
sets the fit chooses among. The estimator inherits :class:`SVRParams`; apart from it, so
that svr.py holds the estimator itself (fit, predict, observe).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from beliefplan.errors import InvalidInputError, ParameterRangeError, UnknownNameError
from beliefplan.perception.families import FAMILIES, parse_families
from beliefplan.perception.features import FEATURE_SETS, is_pattern_sets
from beliefplan.perception.search import RIDGE_KERNEL
from beliefplan.perception.uncertainty import UNCERTAINTIES
from beliefplan.validation import check_scalar

#: The kernels of :class:`SVRPerceiver` (Table II's).
KERNELS = ("rbf", "linear")
#: What ``SVRPerceiver(kernel=)`` accepts: a kernel, the search's squared-loss linear
#: model (:data:`~beliefplan.perception.search.RIDGE_KERNEL`), or ``"auto"``.
KERNEL_CHOICES = ("auto", *KERNELS, RIDGE_KERNEL)
#: The candidates of ``kernel="auto"`` for recordings that are not the kitchen's, simplest
#: first (the order breaks ties of the one-standard-error rule).
AUTO_KERNELS = ("linear", "rbf", RIDGE_KERNEL)
#: Grids used when ``nu_grid`` / ``C_grid`` are None, per kernel.
_DEFAULT_GRIDS = {
    "linear": {"nu": (0.25, 0.5, 0.75), "C": (0.001, 0.01, 0.1)},
    "rbf": {"nu": (0.5,), "C": (1.0, 3.0, 10.0)},
}


class SVRParams:
    """The parameter checks and candidate lists of
    :class:`~beliefplan.perception.svr.SVRPerceiver`, which inherits them; they read its
    parameters."""

    # -- parameter checks ---------------------------------------------------------------

    def _grid(self, name: str, kernel: str | None = None) -> tuple[float, ...]:
        given = getattr(self, f"{name}_grid")
        kernel = self.kernel if kernel is None else kernel
        return tuple(_DEFAULT_GRIDS[kernel][name] if given is None else given)

    def _search_plan(self, table_i: bool) -> tuple[tuple, tuple, bool]:
        """Kernels, families and whether the families are searched, for one action."""
        kernels = ((("rbf",) if table_i else AUTO_KERNELS) if self.kernel == "auto"
                   else (self.kernel,))
        fam = self.feature_family
        if isinstance(fam, str) and fam == "auto":
            if table_i:
                return kernels, ("spectra",), False
            return kernels, FAMILIES, True  # "cross" is dropped per set, by its channels
        if isinstance(fam, str):
            return kernels, parse_families(fam), False
        return kernels, parse_families(fam), len(parse_families(fam)) > 1

    def _check_params(self) -> None:
        if self.kernel not in KERNEL_CHOICES:
            raise UnknownNameError("kernel", self.kernel, KERNEL_CHOICES)
        if not (isinstance(self.feature_family, str) and self.feature_family == "auto"):
            if not isinstance(self.feature_family, (str, Sequence)):
                raise InvalidInputError(
                    f"feature_family must be 'auto', a family such as 'time+cross', or a "
                    f"list of families to choose among; got {type(self.feature_family).__name__}")
            parse_families(self.feature_family)
        if self.uncertainty not in UNCERTAINTIES:
            raise UnknownNameError("uncertainty", self.uncertainty, UNCERTAINTIES)
        for name, low in (("cv", 2), ("cv_oof", 2), ("n_trees", 1), ("random_state", 0)):
            check_scalar(getattr(self, name), name, low=low)
        if self.kernel == RIDGE_KERNEL:
            # its penalty is chosen by leave-one-object-out; a grid would be ignored
            for name in ("C_grid", "nu_grid"):
                if getattr(self, name) is not None:
                    raise InvalidInputError(
                        f"{name} is a nu-SVR's; kernel='ridge' chooses its penalty by "
                        f"leave-one-object-out (give {name}=None)")
        # "auto" checks given grids as the RBF's (the kitchen's kernel)
        kernel = self.kernel if self.kernel in _DEFAULT_GRIDS else "rbf"
        for name, grid, low, high in (
            ("nu_grid", self._grid("nu", kernel), 0.0, 1.0),
            ("C_grid", self._grid("C", kernel), 0.0, np.inf),
        ):
            values = list(grid)
            if not values:
                raise InvalidInputError(f"{name} is empty; give at least one value")
            for v in values:
                try:
                    ok = bool(np.isfinite(float(v)) and low < float(v) <= high)
                except (TypeError, ValueError):
                    ok = False
                if not ok:
                    raise ParameterRangeError(name, v, low, high, "SVRPerceiver")
        ks = list(self.n_features_grid)
        if not ks or not all(isinstance(k, (int, np.integer)) and not isinstance(k, bool)
                             and k >= 1 for k in ks):
            raise InvalidInputError(f"n_features_grid must hold integers >= 1; got "
                                    f"{self.n_features_grid!r}")

    def _candidates(self, action: str, table_i: bool = True,
                    kernel: str = "rbf") -> tuple[tuple, bool]:
        """Feature sets to try for ``action`` and whether the user fixed the set.

        A candidate is a set name, or ``(name, patterns)`` for a set of channel patterns.
        ``table_i``: whether every channel of the action's recordings is a Table I input;
        ``kernel``: the one the action's model uses (the linear one searches the sets).
        """
        fs = self.feature_sets
        if isinstance(fs, str):
            if fs == "auto":
                fs = ("C+E+D" if kernel == "rbf" else "best") if table_i else "all"
            if fs == "best":
                return FEATURE_SETS, False
            if fs != "all" and fs not in FEATURE_SETS:
                raise UnknownNameError("feature set", fs, ("auto", "best", "all", *FEATURE_SETS))
            return (fs,), True
        if is_pattern_sets(fs):
            sets = tuple((str(name), tuple(pats)) for name, pats in fs.items())
            return sets, len(sets) == 1
        if isinstance(fs, Mapping):
            if action not in fs:
                raise InvalidInputError(
                    f"feature_sets has no entry for action {action!r}; "
                    f"it names: {', '.join(map(str, fs))}"
                )
            if fs[action] != "all" and fs[action] not in FEATURE_SETS:
                raise UnknownNameError("feature set", fs[action], ("all", *FEATURE_SETS))
            return (fs[action],), True
        raise InvalidInputError(
            f"feature_sets must be 'auto', 'best', 'all', a feature set name, a mapping action "
            f"-> set or a mapping set name -> channel patterns; got {type(fs).__name__}"
        )
