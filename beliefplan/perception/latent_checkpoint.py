"""Checkpoints of the latent perceivers: a fitted model as state dicts, its parameters and
the package version, read back with the same checks from a file or a pickle.

The latent perceivers inherit :class:`LatentCheckpoints` (their ``save`` and ``load`` write
and read the file); apart from them, so that the checkpoint format is in one place.
"""

from __future__ import annotations

import numbers
import warnings

import numpy as np
import torch

from beliefplan import __version__
from beliefplan.errors import CheckpointError, InvalidInputError
from beliefplan.perception.base import check_is_fitted
from beliefplan.perception.heads import PropertyHead
from beliefplan.perception.nets import seeded
from beliefplan.perception.signals import SignalShaper
from beliefplan.properties import PropertySpace, as_space

CHECKPOINT_FORMAT = 2  # 2: spread_mean_ (the covariance widening)

#: The latent perceivers by the backend a checkpoint names: filled by
#: :mod:`beliefplan.perception.latent`, which defines them (``LatentPerceiver.load`` reads
#: any of them).
_BACKENDS: dict = {}


def _plain(params: dict) -> dict:
    """Parameters as built-in Python values (a checkpoint loads with ``weights_only``)."""
    out = {}
    for k, v in params.items():
        if isinstance(v, PropertySpace):  # weights_only loads plain values only
            v = v.to_dict()
        elif isinstance(v, bool | np.bool_):
            v = bool(v)
        elif isinstance(v, numbers.Integral):
            v = int(v)
        elif isinstance(v, numbers.Real):
            v = float(v)
        out[k] = v
    return out


class LatentCheckpoints:
    """The checkpoint logic of :class:`~beliefplan.perception.latent_base.LatentPerceiver`,
    which inherits it; it reads the perceiver's parameters and fitted attributes."""

    # ------------------------------------------------------------------ checkpoints
    def _checkpoint(self) -> dict:
        check_is_fitted(self, ["head_"])
        t = lambda v: torch.as_tensor(np.asarray(v, dtype=float))  # noqa: E731
        return {
            "format": CHECKPOINT_FORMAT, "package": "beliefplan", "version": __version__,
            "backend": self.backend, "params": _plain(self.get_params()),
            "properties": self._space().to_dict(),
            "dims": list(self.dims_),
            "model": self.model_.state_dict(), "head": self.head_.state(),
            "shaper": self.shaper_.state(), "loss_history": list(self.loss_history_),
            "arrays": {"resid_cov": t(self.resid_cov_), "spread_mean": t(self.spread_mean_),
                       "cov_scale": t(self.cov_scale_), "prototypes": t(self.prototypes_),
                       "eps": t(self.eps_),
                       "cov": {k: t(v) for k, v in self.cov_.items()},
                       "oof": {k: t(v) for k, v in self.oof_.items()},
                       "cv_nrmse_per_property": {k: t(v) for k, v in
                                                 self.cv_nrmse_per_property_.items()},
                       "oof_index": {k: torch.as_tensor(v) for k, v in self.oof_index_.items()}},
            "feature_spread": {act: {k: (v if k == "limit" else t(v)) for k, v in sp.items()}
                               for act, sp in getattr(self, "feature_spread_", {}).items()},
        }

    def _restore(self, ck: dict, source: str) -> None:
        try:
            self._check_params()
            self._restore_arrays(ck, source)
        except CheckpointError:
            raise
        except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as exc:
            raise CheckpointError(f"checkpoint {source} is incomplete or damaged: "
                                  f"{type(exc).__name__}: {exc}") from None

    def _restore_arrays(self, ck: dict, source: str) -> None:
        self.dims_ = tuple(int(v) for v in ck["dims"])
        self.properties_ = (PropertySpace.from_dict(ck["properties"]) if "properties" in ck
                            else as_space(None))
        with seeded(self.seed):
            self.model_ = self._make_model(*self.dims_)
        try:
            self.model_.load_state_dict(ck["model"])
        except RuntimeError as exc:
            first = str(exc).strip().splitlines()
            raise CheckpointError(f"checkpoint {source} does not match the {self.backend} "
                                  f"model built from its parameters: "
                                  f"{' '.join(s.strip() for s in first[:3])}") from None
        self.model_.eval()
        self.head_ = PropertyHead.from_state(ck["head"])
        self.shaper_ = SignalShaper.from_state(ck["shaper"])
        self.actions_ = self.shaper_.actions_
        self.loss_history_ = list(ck["loss_history"])
        arr = ck["arrays"]
        self.resid_cov_ = arr["resid_cov"].numpy()
        self.spread_mean_ = arr["spread_mean"].numpy()
        if self.spread_mean_.shape != self.resid_cov_.shape[:1]:
            raise CheckpointError(f"checkpoint {source}: spread_mean has shape "
                                  f"{self.spread_mean_.shape}; expected "
                                  f"{self.resid_cov_.shape[:1]}")
        self.eps_ = arr["eps"].numpy()
        if "cov_scale" in arr:
            self.cov_scale_ = arr["cov_scale"].numpy()
            self.prototypes_ = arr["prototypes"].numpy()
            if self.cov_scale_.shape != (len(self.resid_cov_), 2):
                raise CheckpointError(f"checkpoint {source}: cov_scale has shape "
                                      f"{self.cov_scale_.shape}; expected "
                                      f"{(len(self.resid_cov_), 2)}")
        elif self.uncertainty == "calibrated":
            raise CheckpointError(f"checkpoint {source} has no calibrated covariance; load "
                                  f"it with uncertainty='residual'")
        self.cov_ = {k: v.numpy() for k, v in arr["cov"].items()}
        self.oof_ = {k: v.numpy() for k, v in arr["oof"].items()}
        if "cv_nrmse_per_property" in arr:  # absent from checkpoints written before it
            self.cv_nrmse_per_property_ = {k: v.numpy() for k, v in
                                           arr["cv_nrmse_per_property"].items()}
            self.cv_rmse_ = {k: v * self.properties_.span
                             for k, v in self.cv_nrmse_per_property_.items()}
        self.oof_index_ = {k: v.numpy() for k, v in arr["oof_index"].items()}
        # absent from checkpoints written before it: such a model flags nothing
        self.feature_spread_ = {act: {k: (float(v) if k == "limit" else v.numpy())
                                      for k, v in sp.items()}
                                for act, sp in ck.get("feature_spread", {}).items()}

    @classmethod
    def _from_checkpoint(cls, ck, source: str) -> LatentCheckpoints:
        if not isinstance(ck, dict) or ck.get("package") != "beliefplan":
            raise CheckpointError(f"checkpoint {source} is not a beliefplan checkpoint")
        if ck.get("format") != CHECKPOINT_FORMAT:
            raise CheckpointError(f"checkpoint {source} has format {ck.get('format')!r}; "
                                  f"this version reads format {CHECKPOINT_FORMAT}")
        backend = ck.get("backend")
        target = cls if cls.backend else _BACKENDS.get(backend)
        if target is None or target.backend != backend:
            raise CheckpointError(f"checkpoint {source} holds a {backend!r} model; expected "
                                  f"{cls.backend or 'a latent backend'!r}")
        if ck.get("version") != __version__:
            warnings.warn(f"checkpoint {source} was written by beliefplan {ck.get('version')}"
                          f"; this is {__version__}", stacklevel=3)
        try:
            params = {**target.added_params, **ck["params"]}
            if isinstance(params.get("properties"), dict):
                params["properties"] = PropertySpace.from_dict(params["properties"])
            obj = target(**params)
        except (TypeError, InvalidInputError) as exc:
            raise CheckpointError(f"checkpoint {source} has parameters this "
                                  f"{backend} model does not take: {exc}") from None
        obj._restore(ck, source)
        return obj

    # pickling (model caches, worker processes) goes through the checkpoint
    def __getstate__(self):
        if not hasattr(self, "head_"):
            return {"params": self.get_params()}
        return {"checkpoint": self._checkpoint()}

    def __setstate__(self, state):
        if "checkpoint" not in state:
            self.__init__(**{**self.added_params, **state["params"]})
            return
        # the same checks as a checkpoint file
        other = type(self)._from_checkpoint(state["checkpoint"], "(pickled)")
        self.__dict__.update(other.__dict__)
