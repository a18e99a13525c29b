"""The latent perceivers' out-of-distribution distance on the kitchen, per action.

What :meth:`~beliefplan.perception.latent_base.LatentPerceiver.observe` flags depends on the
signals alone (each channel's level and swing, :func:`~beliefplan.perception.feature_spread.
signal_summary`), not on the trained network, so no model is trained here. The training
split of the latent backends' default data set gives the spread
(:func:`~beliefplan.perception.feature_spread.action_spreads`, as the fit makes it). The
held-out test probes, an all-zero recording and white noise at three scales are then
measured against the limit.

    python benchmarks/bench_latent_ood.py [--json] [--length 256] [--workers 2]

The data set is cached (``BELIEFPLAN_CACHE``); probing it the first time takes minutes.
"""

from __future__ import annotations

import argparse
import inspect
import json

import numpy as np

from beliefplan.data.dataset import load_or_generate
from beliefplan.experiment.perceivers import default_dataset
from beliefplan.perception.feature_spread import (
    OOD_MARGIN,
    action_spreads,
    signal_summary,
    spread_distance,
)
from beliefplan.perception.latent_base import LatentPerceiver
from beliefplan.perception.signals import SignalShaper
from beliefplan.recording import HapticRecording

NOISE_SCALES = (0.01, 1.0, 100.0)


def measure(length: int, workers: int) -> dict:
    ds = load_or_generate(default_dataset("latent-filter"), workers=workers, progress=False)
    train, test = ds.subset(ds.train), ds.subset(~ds.train)
    shaper = SignalShaper(length).fit(train.recordings)
    x_train = signal_summary(shaper.signals(train.recordings))
    a_train = np.array([r.action for r in train.recordings])
    x_test = signal_summary(shaper.signals(test.recordings))
    a_test = np.array([r.action for r in test.recordings])
    cv = inspect.signature(LatentPerceiver).parameters["cv"].default  # the fit's folds
    spreads = action_spreads(x_train, train.y, train.groups, a_train, cv)
    rng = np.random.default_rng(0)
    out = {}
    for action in shaper.actions_:
        spread = spreads[action]
        held = spread_distance(x_test[a_test == action], spread)
        first = next(r for r in test.recordings if r.action == action)
        unlike = [HapticRecording(np.zeros_like(first.data), first.channels, first.rate,
                                  action, first.params)]
        unlike += [HapticRecording(rng.normal(0.0, s, first.data.shape), first.channels,
                                   first.rate, action, first.params) for s in NOISE_SCALES]
        far = spread_distance(signal_summary(shaper.signals(unlike)), spread)
        out[action] = {"held_out_probes": int(len(held)),
                       "held_out_max": float(held.max()),
                       "held_out_flagged": int((held > OOD_MARGIN).sum()),
                       "all_zero": float(far[0]),
                       "white_noise": dict(zip(map(str, NOISE_SCALES), map(float, far[1:]),
                                               strict=True))}
    return {"limit": OOD_MARGIN, "length": length, "actions": out}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--length", type=int, default=256, help="the perceivers' signal length")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    res = measure(args.length, args.workers)
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"limit {res['limit']} (1: the farthest held-out training probe)")
    for action, r in res["actions"].items():
        noise = ", ".join(f"{v:.3g}" for v in r["white_noise"].values())
        print(f"{action:7s} held-out max {r['held_out_max']:.2f} ({r['held_out_flagged']} of "
              f"{r['held_out_probes']} flagged); all-zero {r['all_zero']:.3g}; white noise "
              f"{noise}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
