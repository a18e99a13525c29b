"""Regenerate the figure tables of the README and docs/ from stored run outputs.

Each table a page publishes sits between ``<!-- figures: BLOCK -->`` and
``<!-- /figures -->`` and is rendered here from ``docs/results/RESULT.json``: what
``beliefplan run ... --json`` printed for the command :data:`RESULTS` names. So a figure on
a page is never typed by hand: rerun the command, store its output, rerun this script.

    beliefplan run food --seeds 1-10 --json > docs/results/food-expert.json
    python benchmarks/figures.py            # rewrite the blocks
    python benchmarks/figures.py --check    # exit 1 when a page differs (the tests run it)
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS_DIR = ROOT / "docs" / "results"
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: The command whose ``--json`` output each stored result is.
RESULTS = {
    "salad-expert": "beliefplan run salad --seeds 1-10 --json",
    "salad-learned": "beliefplan learn-rewards --out learned.json && "
                     "beliefplan run salad --seeds 1-10 --rewards learned.json --json",
    "food-expert": "beliefplan run food --seeds 1-10 --json",
    "salad-tree": "beliefplan run salad --seeds 1-5 --strategies greedy,mc,pouct "
                  "--no-oracle --json",
    "perception": "beliefplan perception --json",
    "outcomes": "beliefplan learn-rewards --out learned.json && "
                "python benchmarks/bench_outcomes.py --tables expert,learned.json --json",
    "unseen": "python benchmarks/bench_unseen.py --seeds 1-3 --reps 3 --json",
}
NAMES = {"greedy": "greedy", "svr-nn": "SVR-NN", "random": "Random", "mc": "mc",
         "pouct": "pouct"}
BLOCK = re.compile(r"(<!-- figures: (?P<name>[\w./-]+) -->\n)(?P<body>.*?)(<!-- /figures -->)",
                   re.S)


def load(name: str) -> dict:
    path = RESULTS_DIR / f"{name}.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SystemExit(f"figures: {path} cannot be read ({exc.strerror}); store the "
                         f"output of: {RESULTS[name]}") from None


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _ci(pair) -> str:
    return f"[{100 * pair[0]:.1f}, {100 * pair[1]:.1f}]"


def _p(p: float) -> str:
    return f"{p:.2f}" if p >= 0.01 else f"{p:.1e}"


def _count(k: int, n: int) -> str:
    return f"{k}/{n} ({100 * k / n:.1f} %)" if n else "0/0"


def _step3(g: dict) -> str:
    steps = g["steps"]
    return _pct(steps[min(2, len(steps) - 1)]["best"])


def strategies(d: dict) -> str:
    """Success, its interval, regret, successes a probe made, best action by step 3."""
    n = d["trials"]
    rows = ["| strategy | success | 95 % CI | regret | successes a probe made | "
            "best action by step 3 |", "|---|---|---|---|---|---|"]
    for s, g in d["strategies"].items():
        regret = f"{100 * g['regret']:.1f} points" if "regret" in g else "—"
        rows.append(f"| {NAMES.get(s, s)} | {_count(g['successes'], n)} | "
                    f"{_ci(g['ci95_success'])} | {regret} | {g['successes_by_probe']} | "
                    f"{_step3(g)} |")
    o = d.get("oracle")
    if o:
        rows.append(f"| oracle: the true category's best action | "
                    f"{_count(round(o['best_action_rate'] * n), n)} | | | | |")
        rows.append(f"| oracle: some task action | "
                    f"{_count(round(o['any_action_rate'] * n), n)} | | | | |")
    return "\n".join(rows)


def outcomes(d: dict) -> str:
    """Success, failure (with its interval) and undecided: the food task's table."""
    rows = ["| strategy | success | failure | 95 % CI of failure | undecided | "
            "best task action by step 3 |", "|---|---|---|---|---|---|"]
    for s, g in d["strategies"].items():
        rows.append(f"| {NAMES.get(s, s)} | {g['successes']} ({_pct(g['success_rate'])}) | "
                    f"{g['failures']} ({_pct(g['failure_rate'])}) | {_ci(g['ci95_failure'])} | "
                    f"{g['undecided']} ({_pct(g['undecided_rate'])}) | {_step3(g)} |")
    o = d.get("oracle")
    if o:
        rows.append(f"| oracle | some task action works on {_pct(o['any_action_rate'])}, the "
                    f"true category's best on {_pct(o['best_action_rate'])} | | | | |")
    return "\n".join(rows)


def paired(d: dict) -> str:
    """Every pair's discordant trials and exact McNemar p, also counting only the
    successes the task action made."""
    rows = ["| pair | succeed only under the first / only under the second | "
            "exact McNemar p |", "|---|---|---|"]
    for key, note in (("paired", ""), ("paired_by_task_action",
                                       ", successes the task action made")):
        for p in d.get(key, []):
            rows.append(f"| {NAMES.get(p['a'], p['a'])} vs {NAMES.get(p['b'], p['b'])}{note} "
                        f"| {p['a_only']} / {p['b_only']} | {_p(p['p_value'])} |")
    return "\n".join(rows)


def headline(d: dict) -> str:
    """The README's short table: success and interval, and the oracle's bound."""
    n = d["trials"]
    rows = ["| strategy | salad success | 95 % CI |", "|---|---|---|"]
    for s, g in d["strategies"].items():
        name = "greedy (the paper's planner)" if s == "greedy" else NAMES.get(s, s)
        rows.append(f"| {name} | {_count(g['successes'], n)} | {_ci(g['ci95_success'])} |")
    o = d.get("oracle")
    if o:
        from beliefplan.experiment.results import wilson_interval

        k = round(o["any_action_rate"] * n)
        rows.append(f"| oracle (some task action works) | {_count(k, n)} | "
                    f"{_ci(wilson_interval(k, n))} |")
    return "\n".join(rows)


def tables_compared(a: dict, b: dict) -> str:
    """Success with the expert table and with the learned one, side by side."""
    n = a["trials"]
    rows = ["| strategy | expert table | learned table | 95 % CI (learned) | "
            "regret (learned) |", "|---|---|---|---|---|"]
    for s, g in b["strategies"].items():
        e = a["strategies"][s]
        regret = f"{100 * g['regret']:.1f} points" if "regret" in g else "—"
        rows.append(f"| {NAMES.get(s, s)} | {_count(e['successes'], n)} | "
                    f"{_count(g['successes'], n)} | {_ci(g['ci95_success'])} | {regret} |")
    for key, label in (("best_action_rate", "best action of the table"),
                       ("any_action_rate", "some task action")):
        if a.get("oracle") and b.get("oracle"):
            rows.append(f"| oracle: {label} | {_count(round(a['oracle'][key] * n), n)} | "
                        f"{_count(round(b['oracle'][key] * n), n)} | | |")
    return "\n".join(rows)


def table_ii(d: dict, default: str = "rbf C+E+D") -> str:
    """Table II: test NRMSE per action and row, pooled ellipsoid coverage, the mean
    predictor; the default row in bold."""
    actions = sorted(d["mean_predictor"])
    rows_of = list(dict.fromkeys(r for a in actions for r in d["actions"][a]))
    out = [f"| row | {' | '.join(actions)} | coverage 50 / 90 |",
           "|---|" + "---|" * (len(actions) + 1)]

    def num(x: float) -> str:
        return f"{x:.3f}".lstrip("0")

    for row in rows_of:
        cov = d.get("coverage", {}).get(row, {}).get("pooled")
        c = (f"{cov['0.5']:.2f} / {cov['0.9']:.2f}".replace("0.", ".") if cov else "")
        cells = [num(d["actions"][a][row]) for a in actions]
        if row == default:
            out.append(f"| **{row}** (default) | " + " | ".join(f"**{x}**" for x in cells)
                       + f" | **{c}** |")
        else:
            out.append(f"| {row} | " + " | ".join(cells) + f" | {c} |")
    out.append("| mean predictor | " + " | ".join(num(d["mean_predictor"][a]) for a in actions)
               + " | |")
    return "\n".join(out)


def _food(c: str) -> str:
    return c.replace("_", " ")


def outcome_matrix(d: dict) -> str:
    """Success (%) of every task action on every training category's instances."""
    m = d["matrix"]
    actions = list(next(iter(m.values())))
    rows = [f"| category | {' | '.join(a.replace('_', ' ') for a in actions)} |",
            "|---|" + "---|" * len(actions)]
    for c, row in m.items():
        rows.append(f"| {_food(c)} | "
                    + " | ".join(f"{100 * row[a]['success_rate']:.0f}" for a in actions) + " |")
    return "\n".join(rows)


def outcome_summary(d: dict) -> str:
    """A blind pick's success, each table's best action's, and where the best one fails."""
    rows = ["| pick | succeeds on (mean over categories and subgoals) | "
            "best action below 75 % |", "|---|---|---|"]
    rows.append(f"| blind: any of the subgoal's task actions | {_pct(d['blind_success_mean'])} "
                "| |")
    for name, t in d["tables"].items():
        weak = ", ".join(f"{_food(c)} {sg} ({a.replace('_', ' ')}: {100 * r:.0f} %)"
                         for c, sg, a, r in t["weak"]) or "none"
        rows.append(f"| the {name} table's best action for the prototype | "
                    f"{_pct(t['mean'])} | {weak} |")
    return "\n".join(rows)


def outcome_failures(d: dict, below: float = 0.75) -> str:
    """The physical reasons behind every category and action that succeeds on fewer than
    75 % of the instances, one row per reason (its commonest failure there)."""
    by_reason: dict[str, list[str]] = {}
    for c, row in d["matrix"].items():
        for a, cell in row.items():
            if cell["success_rate"] < below:
                # the kitchen's reason ends with its masked figure, "(saw tear ratio #)"
                reason = re.sub(r"\s*\([^()]*#\)$", "", cell["commonest_failure"])
                by_reason.setdefault(reason, []).append(
                    f"{_food(c)} {a.replace('_', ' ')} {100 * cell['success_rate']:.0f} %")
    rows = ["| commonest failure | where (category, task action, success) |", "|---|---|"]
    for reason, where in sorted(by_reason.items(), key=lambda kv: -len(kv[1])):
        rows.append(f"| {reason} | {', '.join(where)} |")
    return "\n".join(rows)


def _training(d: dict) -> dict:
    return {c: r for c, r in d["categories"].items() if "in_training" in r}


def unseen_table(d: dict) -> str:
    """Leave one category out: successes held out, in training, and the oracle's bound."""
    strategies = [s for s in NAMES if s in next(iter(d["categories"].values()))["held_out"]]
    n = next(iter(d["categories"].values()))["held_out"][strategies[0]]["trials"]
    trained = [s for s in strategies if s != "random"]
    rows = [f"| held-out category (successes of {n}) | "
            + " | ".join(NAMES[s] for s in strategies) + " | "
            + " | ".join(f"{NAMES[s]}, in training" for s in trained)
            + " | oracle (some action) |", "|---|" + "---|" * (len(strategies)
                                                              + len(trained) + 1)]
    for c, r in d["categories"].items():
        h, i = r["held_out"], r.get("in_training")
        name = _food(c) if i else f"**{_food(c)}** (never in training)"
        rows.append(f"| {name} | " + " | ".join(str(h[s]["success"]) for s in strategies)
                    + " | " + " | ".join(str(i[s]["success"]) if i else "—" for s in trained)
                    + f" | {100 * h['oracle_any']:.0f} % |")
    return "\n".join(rows)


def unseen_totals(d: dict) -> str:
    """Pooled over the held-out training categories: held out against in training."""
    rows = ["| strategy | held out | 95 % CI | in training | 95 % CI |", "|---|---|---|---|---|"]
    cats = _training(d)
    from beliefplan.experiment.results import wilson_interval

    for s in next(iter(cats.values()))["held_out"]:
        if s not in NAMES:
            continue
        cells = []
        for where in ("held_out", "in_training"):
            k = sum(r[where][s]["success"] for r in cats.values())
            n = sum(r[where][s]["trials"] for r in cats.values())
            cells += [_count(k, n), _ci(wilson_interval(k, n))]
        rows.append(f"| {NAMES[s]} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def unseen_paired(d: dict) -> str:
    """Held out: greedy against each baseline, per category (discordant trials, McNemar p)."""
    first = next(iter(d["categories"].values()))["held_out"]["paired"]
    rows = ["| held-out category | " + " | ".join(f"greedy vs {NAMES.get(p['b'], p['b'])}"
                                                 for p in first) + " |",
            "|---|" + "---|" * len(first)]
    for c, r in d["categories"].items():
        rows.append(f"| {_food(c)} | " + " | ".join(
            f"{p['a_only']} / {p['b_only']}, p = {_p(p['p_value'])}"
            for p in r["held_out"]["paired"]) + " |")
    return "\n".join(rows)


#: Block name -> how to render it.
RENDER = {
    "salad-expert/headline": lambda: headline(load("salad-expert")),
    "salad-expert/strategies": lambda: strategies(load("salad-expert")),
    "salad-expert/paired": lambda: paired(load("salad-expert")),
    "salad-learned/compared": lambda: tables_compared(load("salad-expert"),
                                                      load("salad-learned")),
    "salad-learned/paired": lambda: paired(load("salad-learned")),
    "food-expert/outcomes": lambda: outcomes(load("food-expert")),
    "food-expert/paired": lambda: paired(load("food-expert")),
    "salad-tree/strategies": lambda: strategies(load("salad-tree")),
    "salad-tree/paired": lambda: paired(load("salad-tree")),
    "perception/table-ii": lambda: table_ii(load("perception")),
    "outcomes/matrix": lambda: outcome_matrix(load("outcomes")),
    "outcomes/summary": lambda: outcome_summary(load("outcomes")),
    "outcomes/failures": lambda: outcome_failures(load("outcomes")),
    "unseen/held-out": lambda: unseen_table(load("unseen")),
    "unseen/totals": lambda: unseen_totals(load("unseen")),
    "unseen/paired": lambda: unseen_paired(load("unseen")),
}


def render_page(text: str, where: str) -> str:
    def block(m: re.Match) -> str:
        name = m["name"]
        if name not in RENDER:
            raise SystemExit(f"figures: {where}: unknown block {name!r}; known: "
                             f"{', '.join(RENDER)}")
        return f"{m.group(1)}{RENDER[name]()}\n{m.group(4)}"

    return BLOCK.sub(block, text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="only compare: exit 1 when a page differs from its results")
    args = ap.parse_args(argv)
    stale = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        new = render_page(text, str(page.relative_to(ROOT)))
        if new != text:
            stale.append(str(page.relative_to(ROOT)))
            if not args.check:
                page.write_text(new, encoding="utf-8")
    if args.check and stale:
        print(f"figures: out of date with docs/results: {', '.join(stale)}; run "
              "python benchmarks/figures.py", file=sys.stderr)
        return 1
    print(("rewrote " if stale else "up to date: ") + (", ".join(stale) or "every page"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
