"""Cost of the latent perceivers: training time per epoch and inference time per probe.

Trains the Sequential Group VAE and the Latent Filter at their default sizes (the
supplement's layers, 256 samples per probe, all 102 channels) for a few epochs on the
latent backends' default data set (355 instances, four probes each) and times each epoch;
on a GPU as well when torch sees one. Then times ``observe`` for one probe (the planner's
call) on the CPU, median and 90th percentile, with and without a context.

    python benchmarks/bench_latent.py [--epochs 2] [--repeats 200] [--threads N]

Target: inference for one probe at most 5 ms on the CPU.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from beliefplan.data.dataset import load_or_generate
from beliefplan.experiment.models import default_dataset
from beliefplan.perception.latent import GroupVAEPerceiver, LatentFilterPerceiver
from beliefplan.perception.nets import seeded
from beliefplan.perception.signals import SignalShaper
from beliefplan.perception.training import train_sequences


def epoch_seconds(proto, x, a, present, groups, acts, epochs: int, device: str) -> list:
    with seeded(0):
        model = proto._make_model(x.shape[2], x.shape[1], a.shape[1], 11).to(device)
    times = []
    for e in range(epochs):
        t0 = time.perf_counter()
        train_sequences(model, x, a, groups, acts, epochs=1, batch_size=32, lr=1e-3, seed=e,
                        present=present, device=device)
        if device != "cpu":
            torch.cuda.synchronize()
        times.append(time.perf_counter() - t0)
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    ds = load_or_generate(default_dataset("group-vae").resolved(), progress=False)
    train = ds.subset(ds.train)
    sh = SignalShaper(256).fit(train.recordings)
    x, a = sh.signals(train.recordings), sh.action_codes(train.recordings)
    present = sh.present(train.recordings)
    acts = np.array([r.action for r in train.recordings])
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    print(f"training on {len(x)} probes of {len(np.unique(train.groups))} objects, "
          f"input {x.shape[1]} x {x.shape[2]}, torch threads {torch.get_num_threads()}")
    # the paper's y objective as the baseline of the default's extra terms, in the same run
    models = {"group-vae": GroupVAEPerceiver(), "latent-filter": LatentFilterPerceiver(),
              "  y_evidence=current": LatentFilterPerceiver(y_evidence="current")}
    for dev in devices:
        per = {}
        for label, proto in models.items():
            t = epoch_seconds(proto, x, a, present, train.groups, acts, args.epochs, dev)
            per[label] = np.median(t)
            print(f"  {label:<21} {dev:<5} s/epoch: " + ", ".join(f"{v:.2f}" for v in t))
        base, lf = per["  y_evidence=current"], per["latent-filter"]
        print(f"  latent-filter / y_evidence=current {dev}: {lf / base:.2f}x")
    # inference: a model with one epoch is as fast as a trained one
    small = ds.subset(np.isin(ds.groups, np.unique(ds.groups)[:40]))
    print(f"inference per probe on the CPU ({args.repeats} calls):")
    for cls in (GroupVAEPerceiver, LatentFilterPerceiver):
        p = cls(epochs=1, progress=False).fit(small.recordings, small.y, small.groups)
        rec = small.recordings[0]
        ctx = p.observe(small.recordings[1])
        for label, kw in (("first probe", {}), ("with context", {"context": ctx})):
            p.observe(rec, **kw)
            ts = np.empty(args.repeats)
            for i in range(args.repeats):
                t0 = time.perf_counter()
                p.observe(rec, **kw)
                ts[i] = time.perf_counter() - t0
            print(f"  {cls.backend:<14} {label:<13} median {1e3 * np.median(ts):.2f} ms, "
                  f"p90 {1e3 * np.percentile(ts, 90):.2f} ms (target 5 ms)")


if __name__ == "__main__":
    main()
