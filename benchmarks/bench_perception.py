"""Quality of single-probe perception on the full data set (the paper's Table II and Fig. 6).

Prints Table II (test NRMSE per action and feature set, the mean predictor) and, for each
action's best set, how often a single probe's estimate lies nearest to the label of the
right category, and how often alike categories (bread / soft bun, banana / peeled banana)
are taken for each other.

    python benchmarks/bench_perception.py [--workers 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from beliefplan.dataset import DatasetConfig, load_or_generate
from beliefplan.perception import SVRPerceiver
from beliefplan.perception.evaluate import format_table, perception_table
from beliefplan.sim.food.catalog import category_names, label_matrix

ALIKE = (("bread", "soft_bun"), ("banana", "peeled_banana"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    t0 = time.perf_counter()
    ds = load_or_generate(DatasetConfig(), workers=args.workers, progress=False)
    train, test = ds.subset(ds.train), ds.subset(~ds.train)
    table = perception_table(train.recordings, train.y, train.groups, test.recordings, test.y,
                             n_jobs=args.workers)
    print(format_table(table))
    names = category_names(include_unseen=False)
    labels = label_matrix(names)
    for action, best in table["best_set"].items():
        tr = train.subset([r.action == action for r in train.recordings])
        te = test.subset([r.action == action for r in test.recordings])
        model = SVRPerceiver(feature_sets=best, n_jobs=args.workers).fit(
            tr.recordings, tr.y, tr.groups)
        est = model.predict(te.recordings)
        nearest = np.array(names)[np.argmin(
            ((est[:, None, :] - labels[None]) ** 2).sum(-1), axis=1)]
        acc = np.mean(nearest == te.categories)
        line = f"{action:7s} {best:6s} nearest-label accuracy {acc:.2f}"
        for a, b in ALIKE:
            pair = np.isin(te.categories, (a, b))
            swapped = np.mean(nearest[pair] == np.where(te.categories[pair] == a, b, a))
            line += f"; {a}<->{b} swapped {swapped:.2f}"
        print(line)
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
