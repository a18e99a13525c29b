"""Cost of the latent perceivers: training time per epoch and inference time per probe.

Trains the Sequential Group VAE and the Latent Filter at their default sizes (the
supplement's layers, 256 samples per probe, all 102 channels) for a few epochs on the
latent backends' default data set (355 instances, four probes each) and times each epoch;
on a GPU as well when torch sees one. Then times ``observe`` for one probe (the planner's
call) on the CPU, median and 90th percentile, with and without a context.

    python benchmarks/bench_latent.py [--epochs 2] [--repeats 200] [--threads N] [--full]
        [--json]

``--full`` also trains one default model of each backend end to end (``fit``, all its
epochs and its property head), which takes minutes on the CPU. ``--json`` prints one object:
``{"fit_s": {backend: seconds for one default model}, "fit_measured": bool, "epoch_s":
{backend: {device: median}}, "observe_ms": {backend: {"first probe", "with context"}}}``;
without ``--full``, ``fit_s`` is the default epochs times the median epoch (the head's fit
left out) and ``fit_measured`` is false. ``"floor_fit_s": {backend: seconds}`` is the
default epochs times one epoch's convolution arithmetic alone (forward and backward, summed
by torch's profiler over a real epoch): no implementation of the same training (Algorithm 1
at the supplement's sizes, in float32) on this CPU trains faster, however its elementwise
work and bookkeeping are fused.

Targets: inference for one probe at most 5 ms on the CPU; one default model in at most
3 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import json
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


def conv_seconds(proto, x, a, present, groups, acts) -> tuple[float, float]:
    """Seconds of one CPU epoch spent in convolutions (self time of every ``conv`` op,
    forward and backward, as torch's profiler records it), and the epoch's wall time."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        (wall,) = epoch_seconds(proto, x, a, present, groups, acts, 1, "cpu")
    conv_us = sum(e.self_cpu_time_total for e in prof.key_averages() if "conv" in e.key)
    return conv_us / 1e6, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    ap.add_argument("--full", action="store_true", help="also fit one default model each")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    say = (lambda *a, **k: None) if args.json else print
    if args.threads:
        torch.set_num_threads(args.threads)
    ds = load_or_generate(default_dataset("group-vae").resolved(), progress=False)
    train = ds.subset(ds.train)
    sh = SignalShaper(256).fit(train.recordings)
    x, a = sh.signals(train.recordings), sh.action_codes(train.recordings)
    present = sh.present(train.recordings)
    acts = np.array([r.action for r in train.recordings])
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    out = {"threads": torch.get_num_threads(), "train_probes": len(x), "epoch_s": {},
           "observe_ms": {}, "fit_s": {}, "fit_measured": bool(args.full), "floor_fit_s": {},
           "conv_share": {}}
    say(f"training on {len(x)} probes of {len(np.unique(train.groups))} objects, "
        f"input {x.shape[1]} x {x.shape[2]}, torch threads {torch.get_num_threads()}")
    # the paper's y objective as the baseline of the default's extra terms, in the same run
    models = {"group-vae": GroupVAEPerceiver(), "latent-filter": LatentFilterPerceiver(),
              "  y_evidence=current": LatentFilterPerceiver(y_evidence="current")}
    for dev in devices:
        per = {}
        for label, proto in models.items():
            t = epoch_seconds(proto, x, a, present, train.groups, acts, args.epochs, dev)
            per[label] = float(np.median(t))
            out["epoch_s"].setdefault(label.strip(), {})[dev] = per[label]
            say(f"  {label:<21} {dev:<5} s/epoch: " + ", ".join(f"{v:.2f}" for v in t))
        base, lf = per["  y_evidence=current"], per["latent-filter"]
        say(f"  latent-filter / y_evidence=current {dev}: {lf / base:.2f}x")
    for backend in ("group-vae", "latent-filter"):
        out["fit_s"][backend] = models[backend].epochs * out["epoch_s"][backend]["cpu"]
        conv, wall = conv_seconds(models[backend], x, a, present, train.groups, acts)
        out["floor_fit_s"][backend] = models[backend].epochs * conv
        out["conv_share"][backend] = conv / wall
        say(f"  {backend:<21} convolutions {conv:.1f} s of a {wall:.1f} s profiled epoch: "
            f"floor {out['floor_fit_s'][backend]:.0f} s for {models[backend].epochs} epochs")
    if args.full:
        for backend, cls in (("group-vae", GroupVAEPerceiver),
                             ("latent-filter", LatentFilterPerceiver)):
            t0 = time.perf_counter()
            cls().fit(train.recordings, train.y, train.groups)
            out["fit_s"][backend] = time.perf_counter() - t0
            say(f"  {backend:<21} one default model: {out['fit_s'][backend]:.0f} s "
                "(target 180 s)")
    # inference: a model with one epoch is as fast as a trained one
    small = ds.subset(np.isin(ds.groups, np.unique(ds.groups)[:40]))
    say(f"inference per probe on the CPU ({args.repeats} calls):")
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
            out["observe_ms"].setdefault(cls.backend, {})[label] = 1e3 * float(np.median(ts))
            say(f"  {cls.backend:<14} {label:<13} median {1e3 * np.median(ts):.2f} ms, "
                f"p90 {1e3 * np.percentile(ts, 90):.2f} ms (target 5 ms)")
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
